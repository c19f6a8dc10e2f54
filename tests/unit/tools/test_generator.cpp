// The score-driven motion generator: strokes (one per note, or per slur group), bow
// distribution, lifts in rests, string crossings, left-hand shifts, and the right wrist turning
// exactly at the strokes' onsets; and `duet prepare` using it when there is no pose file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "animator/motion/generator.hpp"
#include "animator/synth/synth.hpp"
#include "common/bundle.hpp"
#include "duet/eval_motion.hpp"
#include "duet/prepare.hpp"
#include "midi_builder.hpp"

using namespace animator::motion;
namespace fs = std::filesystem;

namespace {
BowNote note(double start, double end, int key = 69, int velocity = 80, bool slurred = false) {
  return {start, end, key, velocity, slurred};
}
std::vector<double> wristX(const GeneratedMotion& g) {
  std::vector<double> x;
  for (const auto& f : g.poses.frames) x.push_back(f[kRWrist].x());
  return x;
}
std::size_t frameAt(double t) { return static_cast<std::size_t>(std::lround(t * 30)); }
}  // namespace

TEST(Generator, OneStrokePerNoteOrSlurGroupAlternatingAndNeverOffTheBow) {
  std::vector<BowNote> notes = {note(0.0, 0.5), note(0.5, 1.0),
                                // four fast legato notes: one slurred stroke
                                note(1.0, 1.15), note(1.15, 1.3), note(1.3, 1.45), note(1.45, 1.6),
                                // long notes marked slurred (CC 68): one stroke
                                note(2.0, 2.6), note(2.6, 3.2, 71, 80, true),
                                // fast but detached (staccato): separate strokes
                                note(3.5, 3.6), note(3.7, 3.8)};
  const auto strokes = planStrokes(notes, {});
  ASSERT_EQ(strokes.size(), 6u);
  EXPECT_EQ(strokes[2].firstNote, 2u);
  EXPECT_EQ(strokes[2].lastNote, 5u);
  EXPECT_EQ(strokes[3].firstNote, 6u);
  EXPECT_EQ(strokes[3].lastNote, 7u);
  for (std::size_t i = 0; i < strokes.size(); ++i) {
    EXPECT_EQ(strokes[i].down(), i % 2 == 0) << i;  // down, up, down, ...
    EXPECT_GE(std::min(strokes[i].from, strokes[i].to), -1.0);
    EXPECT_LE(std::max(strokes[i].from, strokes[i].to), 1.0);
    if (i > 0) {
      EXPECT_DOUBLE_EQ(strokes[i].from, strokes[i - 1].to);  // no jumps along the bow
    }
  }
  // Many long loud notes: the bow would run out; it never does.
  std::vector<BowNote> longNotes;
  for (int i = 0; i < 20; ++i) longNotes.push_back(note(2.0 * i, 2.0 * i + 1.99, 60, 127));
  for (const auto& s : planStrokes(longNotes, {})) {
    EXPECT_GE(std::min(s.from, s.to), -1.0 - 1e-12);
    EXPECT_LE(std::max(s.from, s.to), 1.0 + 1e-12);
  }
}

TEST(Generator, LouderAndLongerNotesUseMoreBow) {
  const auto soft = planStrokes({note(0, 0.5, 69, 30)}, {});
  const auto loud = planStrokes({note(0, 0.5, 69, 120)}, {});
  const auto longer = planStrokes({note(0, 1.0, 69, 30)}, {});
  EXPECT_GT(loud[0].to - loud[0].from, soft[0].to - soft[0].from);
  EXPECT_GT(longer[0].to - longer[0].from, soft[0].to - soft[0].from);
}

TEST(Generator, TheRightWristTurnsExactlyAtTheStrokes) {
  std::vector<BowNote> notes;
  double t = 0.3;
  for (int i = 0; i < 60; ++i) {
    const double len = (i % 5 == 0) ? 0.12 : (i % 3 == 0 ? 0.9 : 0.4);
    notes.push_back(note(t, t + len * 0.97, 55 + (i * 7) % 36, 50 + (i * 13) % 70));
    t += len + (i % 11 == 10 ? 0.8 : 0.0);  // a rest now and then
  }
  const auto g = generateMotion(notes, BeatGrid::regular(0.5, 4, 60));
  std::vector<int> onsets;
  for (std::size_t i = 1; i < g.strokes.size(); ++i) onsets.push_back(static_cast<int>(std::lround(g.strokes[i].start * 30)));
  const auto attacks = duet::tools::attackFrames(wristX(g));
  const auto score = duet::tools::scoreAttacks(onsets, attacks, 1);
  EXPECT_EQ(score.f1, 1.0) << score.hits << " of " << onsets.size() << ", " << attacks.size() << " turns";
  std::vector<int> beats;
  for (double b = 0; b < t; b += 0.5) beats.push_back(static_cast<int>(std::lround(b * 30)));
  EXPECT_LT(duet::tools::scoreAttacks(onsets, beats, 1).f1, 0.5);  // the beat baseline is far below
}

TEST(Generator, TheBowLiftsInRestsAndTheArmFollowsTheStringAndTheHandTheNeck) {
  // A note on the G string, a rest, a high note on the E string, then a higher one.
  const auto g = generateMotion({note(0.2, 1.0, 57), note(2.0, 3.0, 77), note(3.0, 4.0, 88)}, BeatGrid::regular(0.5, 4, 5));
  const auto endFirst = frameAt(1.0), midRest = frameAt(1.5);
  EXPECT_GT(g.poses.frames[midRest][kRWrist].y(), g.poses.frames[endFirst][kRWrist].y() + 0.03);  // lifted
  EXPECT_NEAR(g.poses.frames[midRest][kRWrist].x(), g.poses.frames[endFirst][kRWrist].x(), 1e-9);  // not along the bow
  EXPECT_EQ(g.strings[frameAt(0.5)], 0);
  EXPECT_EQ(g.strings[frameAt(2.5)], 3);
  // The bow arm is higher for the G string than for the E string, at the same bow position.
  const double gY = g.poses.frames[frameAt(0.9)][kRWrist].y() - playingPose(g.bow[frameAt(0.9)])[kRWrist].y();
  const double eY = g.poses.frames[frameAt(2.9)][kRWrist].y() - playingPose(g.bow[frameAt(2.9)])[kRWrist].y();
  EXPECT_GT(gY, eY + 0.05);
  // The left hand shifts toward the body for the higher note on the same string.
  const Eigen::Vector3d chin(0.10, 1.42, 0.08);
  EXPECT_LT((g.poses.frames[frameAt(3.9)][kLWrist] - chin).norm(), (g.poses.frames[frameAt(2.9)][kLWrist] - chin).norm() - 0.05);
}

TEST(Generator, ItBreathesTheHeadLiftsInLongRestsAndTheWeightShifts) {
  // Playing 0-4 s, an 8 s rest, playing 12-16 s (the same beat grid throughout).
  std::vector<BowNote> notes;
  for (double t = 0; t < 4; t += 0.5) notes.push_back(note(t, t + 0.45));
  for (double t = 12; t < 16; t += 0.5) notes.push_back(note(t, t + 0.45));
  GeneratorConfig cfg;
  const auto g = generateMotion(notes, BeatGrid::regular(0.5, 4, 17), cfg);
  auto range = [&](double from, double to, int joint, int axis) {
    double lo = 1e9, hi = -1e9;
    for (std::size_t k = frameAt(from); k <= frameAt(to); ++k) {
      const double v = g.poses.frames[k][static_cast<std::size_t>(joint)][axis];
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    return std::pair{lo, hi};
  };
  auto mean = [&](double from, double to, int joint, int axis) {
    double sum = 0;
    std::size_t n = 0;
    for (std::size_t k = frameAt(from); k <= frameAt(to); ++k, ++n) sum += g.poses.frames[k][static_cast<std::size_t>(joint)][axis];
    return sum / double(n);
  };
  // The head is on the chin rest while playing (lower, toward the violin at +x) and lifts off it
  // in the rest: by most of the tilt, both ways.
  EXPECT_GT(mean(6, 10, kHead, 1) - mean(1, 3, kHead, 1), 0.5 * 0.5 * cfg.headTiltMetres);
  EXPECT_GT(mean(1, 3, kHead, 0) - mean(6, 10, kHead, 0), 0.5 * 0.85 * cfg.headTiltMetres);
  EXPECT_GT(mean(6, 10, kHead, 1) - mean(13, 15, kHead, 1), 0.5 * 0.5 * cfg.headTiltMetres) << "back on the chin rest";
  // The weight shifts in the rest (the hips sway across), not while playing.
  const auto [restLo, restHi] = range(5, 11, kHips, 0);
  const auto [playLo, playHi] = range(1, 3, kHips, 0);
  EXPECT_GT(restHi - restLo, cfg.weightShiftMetres);
  EXPECT_LT(playHi - playLo, 1e-3);
  // It breathes: the chest rises and falls in the rest by the breath, and while playing by less.
  const auto [chestLo, chestHi] = range(6, 10, kThorax, 1);
  EXPECT_NEAR(chestHi - chestLo, cfg.breathMetres, 0.25 * cfg.breathMetres);
  // Eased: no joint jumps more than 1 cm between frames anywhere.
  for (std::size_t k = 1; k < g.poses.frames.size(); ++k)
    for (int j : {kHead, kHips, kThorax})
      ASSERT_LT((g.poses.frames[k][static_cast<std::size_t>(j)] - g.poses.frames[k - 1][static_cast<std::size_t>(j)]).norm(), 0.01)
          << "joint " << kJointNames[static_cast<std::size_t>(j)] << " at frame " << k;
}

TEST(Generator, ReadsSlurMarksAndChordsFromMidi) {
  using duet::test::TrackBuilder;
  TrackBuilder t0, t1;
  t0.tempo(0, 500000).end();
  // Violin: a double stop (two notes at once), then two notes under CC 68 (legato), released.
  t1.program(0, 0, 40).on(0, 0, 67, 90).on(0, 0, 74, 90).off(480, 0, 67).off(0, 0, 74)
    .cc(0, 0, 68, 127).on(0, 0, 69, 80).off(480, 0, 69).on(0, 0, 71, 80).off(480, 0, 71).cc(0, 0, 68, 0)
    .on(0, 0, 72, 80).off(480, 0, 72).end();
  const auto f = duet::midi::parse(duet::test::buildSmf(1, 480, {t0, t1}));
  const auto notes = bowNotes(f, 1);
  ASSERT_EQ(notes.size(), 4u);
  EXPECT_EQ(notes[0].key, 74);  // the chord's top note
  EXPECT_FALSE(notes[1].slurred);
  EXPECT_TRUE(notes[2].slurred);
  EXPECT_FALSE(notes[3].slurred);
  const auto strokes = planStrokes(notes, {});
  ASSERT_EQ(strokes.size(), 3u);  // the chord, the slurred pair, the last note
  EXPECT_EQ(strokes[1].lastNote, 2u);
}

TEST(Generator, PrepareGeneratesTheMotionWhenThereIsNoPoseFile) {
  namespace tools = duet::tools;
  const fs::path dir = fs::temp_directory_path() / ("duet-genprep-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto bytes = duet::test::smallDuet(4, 100);
  std::ofstream(dir / "score.mid", std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  tools::PrepareOptions po;
  po.midi = dir / "score.mid";
  po.out = dir / "bundle";
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto rep = tools::prepare(po, {});
  const auto b = duet::bundle::Bundle::open(dir / "bundle");
  ASSERT_EQ(b.manifest().motion, "motion.csv");
  EXPECT_NE(b.manifest().motionSource.find("generated"), std::string::npos);
  const auto seq = readPoseCsv(b.file("motion.csv"));
  EXPECT_EQ(seq.size(), rep.motionFrames);
  EXPECT_GT(seq.times.back(), 9.0);  // 4 bars at 100 bpm and a second after
  fs::remove_all(dir);
}
