// Offline alignment (tracker/alignment.hpp): the frames it aligns are unit vectors made of the
// tracking features and basic-pitch's onsets; `duet prepare` aligns a rehearsal on another piano,
// in a room, to the score's synthesized reference close to the rehearsal's exact timing, and
// records how; a bad config or an impossible rate is refused by name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/error.hpp"
#include "common/midi.hpp"
#include "duet/prepare.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "temp_dir.hpp"
#include "tracker/alignment.hpp"

namespace fs = std::filesystem;
using namespace duet;

namespace {
// The first 16 bars of the demo piece (about 13 s), piano tracks.
const midi::File& excerpt() {
  static const midi::File f = [] {
    const auto full = midi::read(DUET_SOURCE_DIR "/pieces/kreutzer-presto/score.mid");
    return midi::excerpt(full, 0, full.beatsAtBar(17));
  }();
  return f;
}

tools::RenderResult renderPiano(const std::string& soundfont, const std::string& curve) {
  tools::RenderOptions ro;
  ro.tracks = {2, 3};
  ro.soundfont = animator::synth::resolveSoundfont(soundfont);
  if (!curve.empty()) ro.curve = TempoCurve::parse(curve, "test");
  ro.tailSeconds = 1.0;
  return tools::renderMidi(excerpt(), ro);
}

std::vector<float> mono(const audio::Buffer& b) { return audio::resample(audio::mixToMono(b), b.sampleRate, 22050); }

double norm(const float* x, int n) {
  double e = 0;
  for (int k = 0; k < n; ++k) e += double(x[k]) * x[k];
  return std::sqrt(e);
}
}  // namespace

TEST(Alignment, FramesAreUnitVectorsOfTheFeaturesAndTheOnsets) {
  const auto x = mono(renderPiano("fluid", "").audio);
  tracker::FeatureConfig fc;
  tracker::FeatureExtractor fx(fc);
  std::size_t rows = 0;
  const auto features = fx.computeAll(x, &rows);

  tracker::AlignmentConfig plain;
  plain.transcriptionWeight = 0;
  const auto f0 = tracker::alignmentFrames(x, fc, plain);
  ASSERT_EQ(f0.rows, rows);
  ASSERT_EQ(f0.dims, fx.dimensions());
  EXPECT_EQ(f0.data, features);  // the features alone, untouched

  tracker::AlignmentConfig mixed;
  mixed.transcriptionWeight = 0.75;
  const auto f = tracker::alignmentFrames(x, fc, mixed);
  ASSERT_EQ(f.rows, rows);
  ASSERT_EQ(f.dims, fx.dimensions() + 89);
  tracker::AlignmentConfig alone;
  alone.transcriptionWeight = 1;
  const auto f1 = tracker::alignmentFrames(x, fc, alone);
  ASSERT_EQ(f1.dims, 89);
  std::size_t withOnsets = 0;
  for (std::size_t i = 0; i < rows; ++i) {
    const float* r = &f.data[i * std::size_t(f.dims)];
    ASSERT_NEAR(norm(r, f.dims), 1.0, 1e-4) << "row " << i;
    EXPECT_NEAR(norm(r, fx.dimensions()), std::sqrt(0.25), 1e-4) << "row " << i;
    EXPECT_NEAR(norm(r + fx.dimensions(), 89), std::sqrt(0.75), 1e-4) << "row " << i;
    ASSERT_NEAR(norm(&f1.data[i * 89], 89), 1.0, 1e-4) << "row " << i;
    // The onset part of f and f1 is the same direction.
    for (int k = 0; k < 89; ++k) ASSERT_NEAR(r[fx.dimensions() + k] / std::sqrt(0.75), f1.data[i * 89 + std::size_t(k)], 1e-5);
    // The part keeps the activations' proportions: a key at 0.5 is 10 floors (0.05).
    const float* o = &f1.data[i * 89];
    withOnsets += *std::max_element(o, o + 88) > 10 * o[88];
  }
  // The excerpt is busy: a good share of its frames are near an onset, and the rest are not.
  EXPECT_GT(withOnsets, rows / 10);
  EXPECT_LT(withOnsets, rows * 9 / 10);
}

// `duet prepare` with a rehearsal on another piano (TimGM6mb), with rubato, in a room with noise:
// the bundle's alignment puts every rehearsal moment where the render's exact timing says,
// and the manifest says how it was aligned.
TEST(Alignment, PrepareAlignsARehearsalOnAnotherPianoToTheScore) {
  test::TempDir dir("duet-alignment");
  midi::write(dir.path / "score.mid", excerpt());
  auto reh = renderPiano("timgm", "beat,ratio\n0,0.85\n16,1.0\n32,0.9\n48,1.1\n");
  tools::RoomOptions room;
  room.rt60Seconds = 0.8;
  room.noiseDb = -50;
  tools::applyRoom(reh.audio, room);
  audio::write(dir.path / "rehearsal.wav", reh.audio);
  tools::PrepareOptions po;
  po.midi = dir.path / "score.mid";
  po.rehearsal = dir.path / "rehearsal.wav";
  po.out = dir.path / "bundle";
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  tools::prepare(po, {});
  const auto b = bundle::Bundle::open(po.out);
  ASSERT_TRUE(b.manifest().alignmentConfig.is_object());
  EXPECT_EQ(b.manifest().alignmentConfig.at("transcriptionWeight").get<double>(), po.alignment.transcriptionWeight);
  const MonotoneMap& map = b.rehearsalToReference();
  std::vector<double> err;
  const double end = reh.liveToReference.inverse(excerpt().durationSeconds) - 0.5;
  for (double t = reh.liveToReference.inverse(0.0); t < end; t += 0.02)
    err.push_back(std::abs(map(t) - reh.liveToReference(t)) * 1000);
  ASSERT_GT(err.size(), 400u);
  std::sort(err.begin(), err.end());
  EXPECT_LT(err[err.size() / 2], 20);
  EXPECT_LT(err[err.size() * 9 / 10], 50);
}

TEST(Alignment, ABadConfigOrRateIsRefusedByName) {
  auto errorsOf = [](const nlohmann::json& j) {
    config::Errors errors;
    config::Reader r(&j, "alignment", errors.sink());
    tracker::AlignmentConfig c;
    tracker::readConfig(r, c);
    std::string all;
    for (const auto& e : errors.list()) all += e + "\n";
    return all;
  };
  EXPECT_NE(errorsOf({{"transcriptionWeight", 1.5}}).find("alignment.transcriptionWeight"), std::string::npos);
  EXPECT_NE(errorsOf({{"transcriptionWieght", 0.5}}).find("transcriptionWieght"), std::string::npos);
  EXPECT_NE(errorsOf({{"transcription", ""}}).find("must name a model"), std::string::npos);
  EXPECT_EQ(errorsOf(tracker::toJson(tracker::AlignmentConfig{})), "");
  EXPECT_EQ(errorsOf(nlohmann::json::object()), "");

  tracker::FeatureConfig fc;
  fc.sampleRate = 44100;
  fc.maxHz = 10500;
  const std::vector<float> x(44100, 0.f);
  try {
    tracker::alignmentFrames(x, fc, tracker::AlignmentConfig{});
    ADD_FAILURE() << "a 44.1 kHz signal went to the 22050 Hz model";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("22050"), std::string::npos) << e.what();
  }
  tracker::AlignmentConfig missing;
  missing.transcription = "/nonexistent/model";
  try {
    tracker::alignmentFrames(std::vector<float>(22050, 0.f), tracker::FeatureConfig{}, missing);
    ADD_FAILURE() << "a missing model folder was accepted";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model"), std::string::npos) << e.what();
  }
  EXPECT_THROW(tracker::alignRecordings(std::vector<float>(300, 0.f), std::vector<float>(22050, 0.f), tracker::FeatureConfig{},
                                        tracker::AlignmentConfig{}),
               duet::Error);
}

namespace {
// A path is valid when it runs from (0, 0) to its end in unit steps that never go back.
void expectValidPath(const tracker::DtwPath& p, std::pair<int, int> end) {
  ASSERT_FALSE(p.points.empty());
  EXPECT_EQ(p.points.front(), std::make_pair(0, 0));
  EXPECT_EQ(p.points.back(), end);
  for (std::size_t k = 1; k < p.points.size(); ++k) {
    const int di = p.points[k].first - p.points[k - 1].first, dj = p.points[k].second - p.points[k - 1].second;
    ASSERT_TRUE((di == 0 || di == 1) && (dj == 0 || dj == 1) && di + dj > 0) << "step " << k;
  }
}
tracker::DtwPath pathOf(const std::string& steps) {  // D diagonal, H along a, V along b
  tracker::DtwPath p;
  p.points.emplace_back(0, 0);
  for (char c : steps) {
    auto q = p.points.back();
    q.first += c != 'V';
    q.second += c != 'H';
    p.points.push_back(q);
  }
  return p;
}
}  // namespace

// A staircase (one side lingers, then the other catches up) becomes the straight line between
// its ends; diagonal runs and short stairs stay as they are.
TEST(Alignment, StraightenTurnsLongStaircasesIntoLines) {
  const auto p = pathOf("DDDD" + std::string(20, 'H') + std::string(10, 'V') + "DDDD" + "HV" + "DD");
  const auto s = tracker::straighten(p, 10);
  expectValidPath(s, p.points.back());
  // The stair from (4, 4) to (24, 14) is now the line: at row 14 the column is 9.
  for (const auto& [i, j] : s.points)
    if (i == 14) {
      EXPECT_EQ(j, 9);
    }
  // Before it, the diagonal is kept; the 2-step stair after it as well.
  EXPECT_EQ(std::vector(s.points.begin(), s.points.begin() + 5), std::vector(p.points.begin(), p.points.begin() + 5));
  EXPECT_EQ(std::vector(s.points.end() - 9, s.points.end()), std::vector(p.points.end() - 9, p.points.end()));
  EXPECT_EQ(tracker::straighten(p, 0).points, p.points);
  EXPECT_EQ(tracker::straighten(p, 31).points, p.points);  // the stair is 30 steps
}

// The onset anchors: the path goes through the pairs of onsets it brings together and is the
// straight line between them; an onset the other side has not near the path is no anchor.
TEST(Alignment, OnsetAnchorsPairOnsetsAndDrawLinesBetween) {
  // a: 100 frames with onsets at 10, 40, 70; b: 80 frames with onsets at 8, 32, 56 (b is 0.8x
  // as long). The DTW path wanders: a staircase to (60, 40), then on to the end.
  const auto p = pathOf(std::string(10, 'D') + std::string(30, 'H') + std::string(20, 'V') + std::string(10, 'D') +
                        std::string(29, 'H') + std::string(19, 'V') + std::string(20, 'D'));
  ASSERT_EQ(p.points.back(), std::make_pair(99, 79));
  std::vector<float> a(100, 0.f), b(80, 0.f);
  for (int i : {10, 40, 70}) a[std::size_t(i)] = 0.9f;
  for (int j : {8, 32, 56}) b[std::size_t(j)] = 0.8f;
  a[90] = 0.95f;  // an onset b has nowhere near: no anchor
  // p puts a's onsets at b's 10 (b's onset 8 is within 3 frames), 20 (the mean of a vertical
  // run; none near), 40 and 70 (none near): one anchor.
  const auto q = tracker::anchorAtOnsets(p, a, b, 0.5, 3);
  expectValidPath(q, p.points.back());
  auto colAt = [&](int i) {
    double s = 0, n = 0;
    for (const auto& [x, y] : q.points)
      if (x == i) s += y, n += 1;
    return s / n;
  };
  EXPECT_NEAR(colAt(10), 8, 0.5);  // anchored: 10 with 8
  // Between the anchor (10, 8) and the end (99, 79) the path is one line (40 and 70 had no
  // onset of b within 3 frames of where the wandering path put them).
  EXPECT_NEAR(colAt(50), 8 + (50 - 10) * 71.0 / 89, 1.0);
  // With a path that pairs them right, every onset is an anchor.
  const auto good = pathOf(std::string(8, 'D') + "HH" + std::string(24, 'D') + "HHHHHH" + std::string(24, 'D') + "HHHHHH" +
                           std::string(23, 'D') + "HHHHHH");
  ASSERT_EQ(good.points.back(), std::make_pair(99, 79));
  const auto r = tracker::anchorAtOnsets(good, a, b, 0.5, 3);
  expectValidPath(r, good.points.back());
  for (const auto& [i, j] : std::vector<std::pair<int, int>>{{10, 8}, {40, 32}, {70, 56}})
    EXPECT_NE(std::find(r.points.begin(), r.points.end(), std::make_pair(i, j)), r.points.end()) << i << " with " << j;
  // Below the threshold nothing is an anchor: the line from start to end.
  const auto none = tracker::anchorAtOnsets(good, a, b, 0.99, 3);
  expectValidPath(none, good.points.back());
  EXPECT_EQ(none.points.size(), 100u);
}

// A path pairs what two frames hold, and a frame holds what sounded half a window before its
// stamp. A rehearsal at 0.7x the score's tempo, aligned to the score's render: its map read at
// frame ends is about (1 - 0.7) x 46 ms ahead everywhere (18 ms); read at the frames' centres
// (pathToPoints' centreSeconds) 4 ms are left, which the window does not explain.
TEST(Alignment, APathsTimesAreItsFramesCentresSoATempoGivesNoBias) {
  const auto reh = renderPiano("fluid", "beat,ratio\n0,0.7\n");
  const auto ref = renderPiano("fluid", "");
  const tracker::FeatureConfig fc;
  tracker::AlignmentConfig ac;
  const auto path = tracker::alignRecordings(mono(reh.audio), mono(ref.audio), fc, ac);
  auto signedMedianMs = [&](double centre) {
    const MonotoneMap map(tracker::pathToPoints(path, fc.hopSeconds(), centre));
    std::vector<double> err;
    const double end = reh.liveToReference.inverse(excerpt().durationSeconds) - 0.5;
    for (double t = reh.liveToReference.inverse(0.0) + 0.5; t < end; t += 0.02)
      err.push_back((map(t) - ref.liveToReference.inverse(reh.liveToReference(t))) * 1000);
    EXPECT_GT(err.size(), 400u);
    std::nth_element(err.begin(), err.begin() + long(err.size() / 2), err.end());
    return err[err.size() / 2];
  };
  const double ends = signedMedianMs(0.0), centres = signedMedianMs(fc.centreSeconds());
  std::cout << "a rehearsal at 0.7x: the map's median signed error " << ends << " ms at frame ends, " << centres
            << " ms at their centres\n";
  EXPECT_GT(ends, 10.0);
  EXPECT_LT(std::abs(centres), 0.4 * ends);
}
