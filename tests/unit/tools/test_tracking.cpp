// The tracker on a rendered performance whose timing is known exactly: the demo piece's piano
// part, rehearsal with one soundfont, live with another soundfont, another tempo curve and a
// simulated room. Error bounds are asserted in live milliseconds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "alloc_counter.hpp"
#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/config.hpp"
#include "common/error.hpp"
#include "duet/eval.hpp"
#include "duet/prepare.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "tracker/tracker.hpp"
#include "midi_builder.hpp"

namespace fs = std::filesystem;
using namespace duet;

namespace {
tools::TrackingScore trackAndScore(const fs::path& bundleDir, const std::vector<float>& live, const MonotoneMap& truth,
                                   const tracker::TrackerConfig& cfg = {}) {
  const auto b = bundle::Bundle::open(bundleDir);
  const auto piece = tracker::Piece::load(b);
  tracker::Tracker trk(cfg, piece);
  std::vector<tools::TrackedFrame> frames;
  const auto hop = static_cast<std::size_t>(trk.hopSamples());
  for (std::size_t pos = 0; pos + hop <= live.size(); pos += hop) {
    const auto& e = trk.process(&live[pos]);
    frames.push_back({e.liveS, e.refS, e.state == tracker::State::kWaiting});
  }
  return tools::scoreTracking(frames, truth);
}
}  // namespace

class Tracking : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir = fs::temp_directory_path() / ("duet-tracking-" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    // The first 24 bars of the demo piece (about 20 s).
    const auto full = midi::read(DUET_SOURCE_DIR "/pieces/kreutzer-presto/score.mid");
    score = midi::excerpt(full, 0, full.beatsAtBar(25));
    midi::write(dir / "score.mid", score);
    tools::RenderOptions reh;
    reh.tracks = {2, 3};
    reh.soundfont = animator::synth::resolveSoundfont("fluid");
    reh.curve = TempoCurve::parse("beat,ratio\n0,0.9\n96,0.9\n", "rehearsal");
    auto rehearsal = tools::renderMidi(score, reh);
    audio::write(dir / "rehearsal.wav", rehearsal.audio);
    tools::PrepareOptions po;
    po.midi = dir / "score.mid";
    po.rehearsal = dir / "rehearsal.wav";
    po.out = dir / "bundle";
    po.soundfont = reh.soundfont;
    tools::prepare(po, {});
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(dir, ec);  // a later process with the same pid must not find this one's files
  }
  static std::vector<float> renderLive(const std::string& curve, const std::string& soundfont, double rt60,
                                       MonotoneMap* truth) {
    tools::RenderOptions lo;
    lo.tracks = {2, 3};
    lo.soundfont = animator::synth::resolveSoundfont(soundfont);
    lo.curve = TempoCurve::parse(curve, "live");
    lo.leadInSeconds = 1.5;
    auto live = tools::renderMidi(score, lo);
    tools::RoomOptions room;
    room.rt60Seconds = rt60;
    room.noiseDb = -60;
    tools::applyRoom(live.audio, room);
    *truth = live.liveToReference;
    return audio::resample(audio::mixToMono(live.audio), live.audio.sampleRate, 22050);
  }
  static inline fs::path dir;
  static inline midi::File score;
};

TEST_F(Tracking, FollowsAnAccelerandoWithAnotherPianoInARoom) {
  MonotoneMap truth;
  const auto live = renderLive("beat,ratio\n0,0.75\n96,1.05\n", "timgm", 0.7, &truth);
  const auto s = trackAndScore(dir / "bundle", live, truth);
  RecordProperty("mean_ms", std::to_string(s.meanMs));
  std::cout << "accelerando: mean " << s.meanMs << " ms, median " << s.medianMs << " ms, within 100 ms "
            << 100 * s.within100 << "%\n";
  // Measured (offline, deterministic): mean 19.1 ms, median 12.3 ms, 97.6% within 100 ms; the
  // bounds leave 1.5x (another CPU's vector paths round differently).
  EXPECT_LT(s.meanMs, 30.0);
  EXPECT_LT(s.medianMs, 19.0);
  EXPECT_GT(s.within100, 0.94);
}

TEST_F(Tracking, FollowsTheRehearsalItself) {
  MonotoneMap truth;
  const auto live = renderLive("beat,ratio\n0,0.9\n96,0.9\n", "fluid", 0.0, &truth);
  const auto s = trackAndScore(dir / "bundle", live, truth);
  std::cout << "same performance: mean " << s.meanMs << " ms, median " << s.medianMs << " ms\n";
  EXPECT_LT(s.meanMs, 40.0);
  EXPECT_LT(s.medianMs, 25.0);
}

TEST_F(Tracking, ProcessDoesNotAllocateAndOfflineEqualsItself) {
  MonotoneMap truth;
  const auto live = renderLive("beat,ratio\n0,1.0\n", "timgm", 0.3, &truth);
  const auto b = bundle::Bundle::open(dir / "bundle");
  const auto piece = tracker::Piece::load(b);
  tracker::Tracker a(tracker::TrackerConfig{}, piece), c(tracker::TrackerConfig{}, piece);
  const auto hop = static_cast<std::size_t>(a.hopSamples());
  a.process(live.data());
  c.process(live.data());
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t pos = hop; pos + hop <= live.size(); pos += hop) {
    const auto ea = a.process(&live[pos]);
    const auto ec = c.process(&live[pos]);
    ASSERT_EQ(ea.refS, ec.refS);  // deterministic
  }
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

// A bundle prepared before the onset memory existed has no onsetDecaySeconds in its manifest:
// its rehearsal features were made without it, so the live side must not use it either.
TEST_F(Tracking, OlderBundleKeepsTheFeaturesItWasMadeWith) {
  const fs::path old = dir / "bundle-old";
  fs::remove_all(old);
  fs::copy(dir / "bundle", old, fs::copy_options::recursive);
  auto j = config::loadJsonFile(old / "manifest.json");
  ASSERT_TRUE(j.at("features").at("config").contains("onsetDecaySeconds"));
  j["features"]["config"].erase("onsetDecaySeconds");
  std::ofstream(old / "manifest.json") << j.dump(2);
  EXPECT_EQ(tracker::Piece::load(bundle::Bundle::open(old)).features.onsetDecaySeconds, 0.0);
  EXPECT_GT(tracker::Piece::load(bundle::Bundle::open(dir / "bundle")).features.onsetDecaySeconds, 0.0);

  // Before the embedding, a manifest had no embeddingWeight: it reads as 0 (not today's 0.5), and
  // features made with an embedding under such a manifest are refused by their size.
  auto k = config::loadJsonFile(dir / "bundle" / "manifest.json");
  ASSERT_GT(k.at("features").at("config").at("embeddingWeight").get<double>(), 0.0);
  k["features"]["config"].erase("embeddingWeight");
  k["features"]["config"].erase("embedding");
  std::ofstream(old / "manifest.json") << k.dump(2);
  try {
    tracker::Piece::load(bundle::Bundle::open(old));
    ADD_FAILURE() << "features with an embedding were accepted under a manifest without one";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("dimensions but the manifest's feature config gives"), std::string::npos) << e.what();
  }
}

// With the transcription part the features come out 200 ms late (the network looks ahead): the
// tracker carries what it finds forward by that delay at the tempo, so a take slower than the
// rehearsal is not reported behind the pianist; the manifest records the part, and a live frame
// still costs no allocation.
TEST_F(Tracking, TheTranscriptionPartIsCarriedForwardByItsDelay) {
  const fs::path withT = dir / "bundle-transcription";
  tools::PrepareOptions po;
  po.midi = dir / "score.mid";
  po.rehearsal = dir / "rehearsal.wav";
  po.out = withT;
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  po.features.embeddingWeight = 0.35;
  po.features.onsetWeight = 0.2;
  po.features.chromaWeight = 0.1;
  po.features.transcriptionWeight = 0.3;
  tools::prepare(po, {});
  const auto piece = tracker::Piece::load(bundle::Bundle::open(withT));
  EXPECT_EQ(piece.features.transcriptionWeight, 0.3);
  // The pianist at 0.7 of the score's tempo (the rehearsal was at 0.9), another piano, a room.
  MonotoneMap truth;
  const auto live = renderLive("beat,ratio\n0,0.7\n96,0.7\n", "timgm", 0.5, &truth);
  auto signedMedian = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  // The same bundle on a take at the rehearsal's own tempo, where carrying forward changes
  // nothing: its signed error is the reference.
  std::vector<double> sameTempo;
  {
    MonotoneMap t1;
    const auto at1 = renderLive("beat,ratio\n0,0.9\n96,0.9\n", "timgm", 0.5, &t1);
    tracker::Tracker t0(tracker::TrackerConfig{}, piece);
    for (std::size_t pos = 0; pos + t0.hopSamples() <= at1.size(); pos += static_cast<std::size_t>(t0.hopSamples())) {
      const auto& e = t0.process(&at1[pos]);
      if (e.state == tracker::State::kTracking && e.liveS > 4.0) sameTempo.push_back(e.refS - t1(e.liveS));
    }
  }
  ASSERT_GT(sameTempo.size(), 200u);
  tracker::Tracker trk(tracker::TrackerConfig{}, piece);
  ASSERT_EQ(trk.features().delayFrames(), 10);
  const auto hop = static_cast<std::size_t>(trk.hopSamples());
  std::vector<tools::TrackedFrame> frames;
  frames.reserve(live.size() / hop + 1);
  std::vector<double> signedS;
  signedS.reserve(live.size() / hop + 1);
  trk.process(live.data());
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t pos = hop; pos + hop <= live.size(); pos += hop) {
    const auto& e = trk.process(&live[pos]);
    frames.push_back({e.liveS, e.refS, e.state == tracker::State::kWaiting});
    if (e.state == tracker::State::kTracking && e.liveS > 4.0) signedS.push_back(e.refS - truth(e.liveS));
  }
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
  const auto s = tools::scoreTracking(frames, truth);
  std::cout << "transcription part, slow take: mean " << s.meanMs << " ms, median " << s.medianMs << " ms, within 100 ms "
            << 100 * s.within100 << "%\n";
  EXPECT_LT(s.meanMs, 90.0);
  EXPECT_LT(s.medianMs, 70.0);
  EXPECT_GT(s.within100, 0.9);
  // Not carried forward, the 200 ms delay would put the slow take (1 - 0.7 / 0.9) * 200 = 44 ms
  // of the rehearsal (40 ms of the score) further ahead than the take at the rehearsal's tempo.
  ASSERT_GT(signedS.size(), 200u);
  const double same = signedMedian(sameTempo), slow = signedMedian(signedS);
  std::cout << "signed median (score s): at the rehearsal's tempo " << same << ", slower " << slow << "\n";
  EXPECT_NEAR(slow, same, 0.025);
}

// The violin in the room: the bundle also holds the rehearsal with the violin part mixed in at
// the rehearsal's timing, and the tracker costs each cell by the cheaper of the two references.
TEST_F(Tracking, TheBundleHoldsTheRehearsalWithTheViolinInIt) {
  const auto b = bundle::Bundle::open(dir / "bundle");
  ASSERT_EQ(b.manifest().violinFeatures, "rehearsal-violin.features");
  EXPECT_EQ(b.manifest().violinLevelDb, 6.0);
  const auto piece = tracker::Piece::load(b);
  ASSERT_EQ(piece.withViolin.rows, piece.rehearsal.rows);
  // Where the violin plays, the frames differ; before its first note (in rehearsal time) they
  // are the same frames.
  const double firstViolin = piece.violin.front().onSeconds;
  const double firstViolinRehearsal = piece.rehearsalToReference.inverse(firstViolin);
  double before = 0, during = 0;
  std::size_t nBefore = 0, nDuring = 0;
  for (std::size_t j = 0; j < piece.rehearsal.rows; ++j) {
    const double t = (double(j) + 1) * piece.features.hopSeconds();
    const double d = tracker::frameCost(piece.rehearsal.row(j), piece.withViolin.row(j), static_cast<int>(piece.rehearsal.cols));
    if (t < firstViolinRehearsal - 0.2) before += d, ++nBefore;
    else if (t > firstViolinRehearsal + 0.5) during += d, ++nDuring;
  }
  ASSERT_GT(nDuring, 100u);
  if (nBefore > 0) {
    EXPECT_LT(before / nBefore, 1e-4);
  }
  EXPECT_GT(during / nDuring, 0.02);

  // `duet prepare --violin-reference off` makes none (and removes a stale one).
  tools::PrepareOptions po;
  po.midi = dir / "score.mid";
  po.rehearsal = dir / "rehearsal.wav";
  po.out = dir / "bundle-noviolin";
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  tools::prepare(po, {});
  ASSERT_TRUE(fs::exists(po.out / "rehearsal-violin.features"));
  po.violinReferenceDb = std::nan("");
  tools::prepare(po, {});
  EXPECT_FALSE(fs::exists(po.out / "rehearsal-violin.features"));
  EXPECT_TRUE(bundle::Bundle::open(po.out).manifest().violinFeatures.empty());
  EXPECT_EQ(tracker::Piece::load(bundle::Bundle::open(po.out)).withViolin.rows, 0u);
}

TEST_F(Tracking, TheViolinFromTheLoudspeakersDoesNotLeadItAstray) {
  // The live piano on another soundfont in a room, with the violin part at the live timing
  // mixed in 6 dB under it (the animator following well), and without it.
  tools::RenderOptions lo;
  lo.tracks = {2, 3};
  lo.soundfont = animator::synth::resolveSoundfont("timgm");
  lo.curve = TempoCurve::parse("beat,ratio\n0,1.0\n48,1.1\n96,0.95\n", "live");
  lo.leadInSeconds = 1.5;
  auto piano = tools::renderMidi(score, lo);
  tools::RenderOptions vo = lo;
  vo.tracks = {1};
  vo.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto violin = tools::renderMidi(score, vo);
  auto leak = piano;
  tools::mixUnder(leak.audio.samples, violin.audio.samples, 6.0);
  auto mono = [](tools::RenderResult r) {
    tools::RoomOptions room;
    room.rt60Seconds = 0.8;
    room.noiseDb = -55;
    tools::applyRoom(r.audio, room);
    return audio::resample(audio::mixToMono(r.audio), r.audio.sampleRate, 22050);
  };
  const auto withLeak = mono(leak), withoutLeak = mono(piano);
  tracker::TrackerConfig on, off;
  off.violinReference = false;
  const auto leakOn = trackAndScore(dir / "bundle", withLeak, piano.liveToReference, on);
  const auto leakOff = trackAndScore(dir / "bundle", withLeak, piano.liveToReference, off);
  const auto cleanOn = trackAndScore(dir / "bundle", withoutLeak, piano.liveToReference, on);
  const auto cleanOff = trackAndScore(dir / "bundle", withoutLeak, piano.liveToReference, off);
  std::cout << "violin leak -6 dB: mean " << leakOff.meanMs << " -> " << leakOn.meanMs << " ms, within 100 ms "
            << 100 * leakOff.within100 << " -> " << 100 * leakOn.within100 << "%; no leak: mean " << cleanOff.meanMs << " -> "
            << cleanOn.meanMs << " ms, within 100 ms " << 100 * cleanOff.within100 << " -> " << 100 * cleanOn.within100 << "%\n";
  // With the leak the two references track at least as well as the plain one, and within the
  // bounds of a clean take; without it, the second reference costs nothing that matters.
  EXPECT_GE(leakOn.within100, leakOff.within100 - 0.01);
  EXPECT_LT(leakOn.medianMs, 35.0);
  EXPECT_GT(leakOn.within100, 0.85);
  EXPECT_GE(cleanOn.within100, cleanOff.within100 - 0.03);
  EXPECT_LT(cleanOn.meanMs, cleanOff.meanMs + 15.0);
}

// A score-only bundle of a small duet, its violin line over piano chords, and a microphone near
// the loudspeaker: the violin 6 dB louder than the piano, in a room. The plain reference is misled
// by it; the one with the violin in it explains it.
TEST(TrackingViolin, ALoudViolinInTheMicrophoneIsExplainedByTheSecondReference) {
  const fs::path d = fs::temp_directory_path() / ("duet-violin-ref-" + std::to_string(::getpid()));
  fs::create_directories(d);
  const auto bytes = test::smallDuet(24, 96);
  const auto score = midi::parse(bytes);
  midi::write(d / "score.mid", score);
  tools::PrepareOptions po;
  po.midi = d / "score.mid";
  po.out = d / "bundle";
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  tools::prepare(po, {});
  tools::RenderOptions lo;
  lo.tracks = {2};
  lo.soundfont = animator::synth::resolveSoundfont("timgm");
  lo.curve = TempoCurve::parse("beat,ratio\n0,0.9\n48,1.1\n96,1.0\n", "live");
  lo.leadInSeconds = 1.5;
  auto live = tools::renderMidi(score, lo);
  tools::RenderOptions vo = lo;
  vo.tracks = {1};
  vo.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto violin = tools::renderMidi(score, vo);
  tools::mixUnder(live.audio.samples, violin.audio.samples, -6.0);  // 6 dB over the piano
  tools::RoomOptions room;
  room.rt60Seconds = 1.2;
  room.noiseDb = -50;
  tools::applyRoom(live.audio, room);
  const auto mono = audio::resample(audio::mixToMono(live.audio), live.audio.sampleRate, 22050);
  tracker::TrackerConfig on, off;
  off.violinReference = false;
  const auto a = trackAndScore(d / "bundle", mono, live.liveToReference, off);
  const auto b = trackAndScore(d / "bundle", mono, live.liveToReference, on);
  std::cout << "small duet, the violin 6 dB over the piano: within 100 ms " << 100 * a.within100 << " -> " << 100 * b.within100
            << "%, mean " << a.meanMs << " -> " << b.meanMs << " ms\n";
  fs::remove_all(d);
  EXPECT_GT(b.within100, 0.95);
  EXPECT_LT(b.meanMs, 40.0);
  EXPECT_GT(b.within100, a.within100 + 0.02);  // measured: 95.4% -> 99.2%
  EXPECT_LT(b.meanMs, 0.5 * a.meanMs);         // measured: 41 -> 13 ms
}

namespace {
// The tempo model's weight of each frame of a take, its reference's background as `expected`
// frame by frame (the take is in the reference's timing).
std::vector<double> onsetWeights(const tracker::TempoModelConfig& tc, const tools::RenderResult& take,
                                 const tools::RenderResult* reference) {
  const tracker::FeatureConfig fc;
  auto features = [&](const tools::RenderResult& r, std::size_t* frames) {
    tracker::FeatureExtractor fx(fc);
    return fx.computeAll(audio::resample(audio::mixToMono(r.audio), r.audio.sampleRate, 22050), frames);
  };
  const tracker::FeatureExtractor fx(fc);
  const auto dims = static_cast<std::size_t>(fx.dimensions());
  const auto offset = static_cast<std::size_t>(fx.bins()) + 1;
  std::size_t frames = 0, refFrames = 0;
  const auto live = features(take, &frames);
  std::vector<float> expected;
  if (reference) {
    const auto ref = features(*reference, &refFrames);
    expected = tracker::OnsetWeight::backgrounds(tc, fc.hopSeconds(), ref.data(), refFrames, dims, offset, fx.bins(), fc.onsetFloor);
  }
  tracker::OnsetWeight ow(tc, fc.hopSeconds());
  std::vector<double> w(frames);
  for (std::size_t i = 0; i < frames; ++i)
    w[i] = ow.update(&live[i * dims + offset], fx.bins(), fc.onsetFloor, expected.empty() ? 0.0 : expected[std::min(i, expected.size() - 1)]);
  return w;
}
// A piano chord at 0.5 s, then nothing but its tail until a soft single note at 2.5 s, rendered
// with FluidSynth (FluidR3): dry, and in a 1.8 s hall with noise.
struct ChordTailSoftNote {
  tools::RenderResult dry, hall;
};
ChordTailSoftNote chordTailSoftNote() {
  duet::test::TrackBuilder t;
  t.tempo(0, 500000).program(0, 0, 0);
  t.on(480, 0, 48, 100).on(0, 0, 60, 100).on(0, 0, 64, 100).on(0, 0, 67, 100);  // 0.5 s
  t.off(384, 0, 48).off(0, 0, 60).off(0, 0, 64).off(0, 0, 67);                  // 0.9 s
  t.on(1536, 0, 72, 40).off(480, 0, 72).end(480);                               // 2.5 s, pp
  const auto file = midi::parse(duet::test::buildSmf(0, 480, {t}));
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont("fluid");
  ChordTailSoftNote c{tools::renderMidi(file, ro), {}};
  c.hall = c.dry;
  tools::RoomOptions room;
  room.rt60Seconds = 1.8;
  room.wetDb = -3;
  room.noiseDb = -60;
  tools::applyRoom(c.hall.audio, room);
  return c;
}

// 16 notes of broken chords, one every 0.25 s from 0.5 s, the pedal down throughout.
midi::File pedalledBrokenChords() {
  duet::test::TrackBuilder p;
  p.tempo(0, 500000).program(0, 0, 0).delta(0).raw({0xB0, 64, 127});
  const int pitches[] = {36, 43, 52, 60, 64, 67, 72, 76, 41, 48, 57, 65, 69, 72, 77, 81};
  for (int k = 0; k < 16; ++k) p.on(k == 0 ? 480 : 120, 0, pitches[k], 70).off(120, 0, pitches[k]);
  p.delta(120).raw({0xB0, 64, 0}).end(960);
  return midi::parse(duet::test::buildSmf(0, 480, {p}));
}

// The largest and the mean of the weights of the frames ending in [from, to) seconds.
struct Span {
  double most = 0, mean = 0;
};
Span span(const std::vector<double>& w, double from, double to) {
  const double hop = tracker::FeatureConfig{}.hopSeconds();
  Span s;
  int n = 0;
  for (std::size_t i = 0; i < w.size(); ++i) {
    const double end = double(i + 1) * hop;
    if (end < from || end >= to) continue;
    s.most = std::max(s.most, w[i]);
    s.mean += w[i];
    ++n;
  }
  s.mean /= std::max(1, n);
  return s;
}
}  // namespace

TEST(TempoWeight, AHallsTailIsNotAnOnsetButASoftNoteIs) {
  // A piano chord at 0.5 s, then nothing but the hall's tail until a soft single note at 2.5 s,
  // rendered with FluidSynth, dry and in a 1.8 s hall with noise. The tempo model's weight must
  // be high at both onsets and low in the tail. The plain share of the onset part (the weight
  // before) is fooled by the tail: in the benchmark's concert cases the tail's frames pulled the
  // position back in the piano's rests (tracker/README.md, fourteenth session).
  const auto take = chordTailSoftNote();
  const tracker::FeatureConfig fc;
  // The defaults with no reference to explain the background (a rest in the reference, as
  // here) weigh the tail against its level; the fourteenth session's weight did not.
  const tracker::TempoModelConfig now;  // the defaults
  tracker::TempoModelConfig plain = now;
  plain.onsetEnergy = 1.0;
  plain.onsetBackground = 0;
  tracker::TempoModelConfig before = plain;
  before.onsetThreshold = 0;
  before.onsetEnergy = fc.onsetFloor * fc.onsetFloor;
  const tools::RenderResult* takes[] = {&take.dry, &take.hall};
  for (const tools::RenderResult* r : takes) {
    auto weight = [&](const tracker::TempoModelConfig& tc, double from, double to) {
      return span(onsetWeights(tc, *r, nullptr), from, to);
    };
    const bool inHall = r == &take.hall;
    const Span tailBefore = weight(before, 1.2, 2.4);
    const tracker::TempoModelConfig* configs[] = {&now, &plain};
    for (const tracker::TempoModelConfig* tc : configs) {
      const Span chord = weight(*tc, 0.45, 0.6), soft = weight(*tc, 2.45, 2.6), tail = weight(*tc, 1.2, 2.4);
      std::cout << (inHall ? "hall" : "dry") << (tc == &now ? ", defaults" : ", the fourteenth session's") << ": chord " << chord.most
                << ", soft note " << soft.most << ", tail mean " << tail.mean << " max " << tail.most << " (before: mean "
                << tailBefore.mean << " max " << tailBefore.most << ")\n";
      EXPECT_GT(chord.most, 0.9);
      EXPECT_GT(soft.most, 0.35);
      EXPECT_LT(tail.most, 0.2);
      if (inHall) {
        EXPECT_LT(tail.mean, 0.5 * tailBefore.mean);
      }
    }
    if (inHall) {
      EXPECT_GT(tailBefore.most, 0.3);  // what the weight before saw in the tail
    }
  }
}

TEST(TempoWeight, APedalSustainInTheReferenceKeepsItsOnsetsAHallsTailDoesNot) {
  // The reverberant setting weighs an onset against the recent background, which keeps a hall's
  // tail from pulling, but a pedalled passage's notes rise little over their sustain as well and
  // lose their weight (the real pianists' pairs lost 3-6 points with it). The reference's own
  // background at the place tells the two apart: the sustain is in the reference, the hall's tail
  // is not.
  const auto pedalled = pedalledBrokenChords();
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto reference = tools::renderMidi(pedalled, ro);  // the rehearsal: another piano, dry
  ro.soundfont = animator::synth::resolveSoundfont("timgm");
  auto live = tools::renderMidi(pedalled, ro);
  tools::RoomOptions room;
  room.rt60Seconds = 0.9;
  room.noiseDb = -60;
  tools::applyRoom(live.audio, room);
  const tracker::TempoModelConfig explained;  // the defaults
  tracker::TempoModelConfig now = explained;     // the fourteenth session's weight
  now.onsetEnergy = 1.0;
  now.onsetBackground = 0;
  tracker::TempoModelConfig reverberant = explained;  // against the background alone
  reverberant.onsetReferenceBackground = 0;
  // Each later note's largest weight within 60 ms of its onset (the pedal's sustain has built up
  // from the fifth note on), averaged.
  auto notes = [&](const std::vector<double>& w) {
    double sum = 0;
    for (int k = 4; k < 16; ++k) {
      const double at = 0.5 + 0.25 * k;
      sum += span(w, at - 0.01, at + 0.06).most;
    }
    return sum / 12;
  };
  const double wNow = notes(onsetWeights(now, live, &reference));
  const double wReverberant = notes(onsetWeights(reverberant, live, &reference));
  const double wExplained = notes(onsetWeights(explained, live, &reference));
  std::cout << "pedalled notes' weight: the plain share " << wNow << ", against the background alone " << wReverberant
            << ", the defaults (the reference's background explains the sustain) " << wExplained << "\n";
  EXPECT_LT(wReverberant, 0.85 * wNow);      // what the pairs lost
  EXPECT_GT(wExplained, 0.95 * wNow);        // given back by the reference
  // A chord, a hall's tail, a pp note (as AHallsTailIsNotAnOnsetButASoftNoteIs), the reference dry:
  // the tail still does not pull.
  const auto take = chordTailSoftNote();
  const auto w = onsetWeights(explained, take.hall, &take.dry);
  const double tail = span(w, 1.2, 2.4).most, chord = span(w, 0.45, 0.6).most, soft = span(w, 2.45, 2.6).most;
  std::cout << "hall, the reference dry: chord " << chord << ", tail max " << tail << ", soft note " << soft << "\n";
  EXPECT_GT(chord, 0.9);
  EXPECT_LT(tail, 0.2);
  EXPECT_GT(soft, 0.35);
}

TEST(TempoWeight, AQuietNoteBetweenLoudChordsIsLittleNewsAPedalledPassagesNotesAre) {
  // Kreutzer b200 (tracker/README.md, seventeenth session): a ten-note fff chord, a single quiet
  // note under its sustain 0.63 s later, then the next chord. The chosen tracker lagged in the
  // sustain, and the live's quiet note (another piano) pulled the tempo model back to it
  // (-140 ms). The reference's own onset near the tracker's place scales a live onset's weight
  // (referenceOnsetFloor 0): there the reference's chords are onsets, its sustain and the quiet
  // note beside the chords are not, so the live's quiet note pulls little wherever the tracker
  // is between the chords. A pedalled passage's notes, each the loudest near it, keep theirs.
  duet::test::TrackBuilder t;
  t.tempo(0, 500000).program(0, 0, 0);
  const int chord[] = {36, 43, 48, 55, 60, 64, 67, 72, 76, 79};
  for (int k = 0; k < 10; ++k) t.on(k == 0 ? 480 : 0, 0, chord[k], 127);  // 0.5 s
  t.on(576, 0, 84, 60).off(192, 0, 84);                                    // 1.1 s, quiet, for 0.2 s
  for (int k = 0; k < 10; ++k) t.off(k == 0 ? 192 : 0, 0, chord[k]);       // 1.5 s
  for (int k = 0; k < 10; ++k) t.on(0, 0, chord[k] + 2, 127);              // 1.5 s, the next chord
  for (int k = 0; k < 10; ++k) t.off(k == 0 ? 480 : 0, 0, chord[k] + 2);
  t.end(480);
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto file = midi::parse(duet::test::buildSmf(0, 480, {t}));
  const auto reference = tools::renderMidi(file, ro);
  const auto pedalled = tools::renderMidi(pedalledBrokenChords(), ro);
  ro.soundfont = animator::synth::resolveSoundfont("timgm");
  const auto live = tools::renderMidi(file, ro);  // another piano
  const tracker::TempoModelConfig tc;             // the defaults
  auto referenceOnsets = [&](const tools::RenderResult& r) {
    const tracker::FeatureConfig fc;
    tracker::FeatureExtractor fx(fc);
    std::size_t frames = 0;
    const auto f = fx.computeAll(audio::resample(audio::mixToMono(r.audio), r.audio.sampleRate, 22050), &frames);
    const auto v = tracker::OnsetWeight::referenceOnsets(tc, fc.hopSeconds(), f.data(), frames,
                                                         static_cast<std::size_t>(fx.dimensions()),
                                                         static_cast<std::size_t>(fx.bins()) + 1, fx.bins(), fc.onsetFloor);
    EXPECT_EQ(v.size(), frames);
    return std::vector<double>(v.begin(), v.end());
  };
  const auto r = referenceOnsets(reference);
  const Span atChord = span(r, 0.5, 0.6), sustain = span(r, 0.8, 1.02), atQuiet = span(r, 1.1, 1.2), atNext = span(r, 1.5, 1.6);
  const Span liveQuiet = span(onsetWeights(tc, live, &reference), 1.1, 1.2);
  const auto rp = referenceOnsets(pedalled);
  double notes = 0;
  for (int k = 4; k < 16; ++k) notes += span(rp, 0.5 + 0.25 * k - 0.01, 0.5 + 0.25 * k + 0.06).most / 12;
  std::cout << "the reference's own onset: chord " << atChord.most << ", sustain max " << sustain.most << ", quiet note "
            << atQuiet.most << ", next chord " << atNext.most << "; the live's weight at the quiet note " << liveQuiet.most
            << "; the pedalled passage's later notes " << notes << "\n";
  EXPECT_EQ(tc.referenceOnsetFloor, 0.0);  // on by default, fully
  EXPECT_GT(atChord.most, 0.9);
  EXPECT_GT(atNext.most, 0.9);
  EXPECT_GT(liveQuiet.most, 0.5);  // measured 0.80: ungated, the quiet note pulls
  EXPECT_LT(sustain.most, 0.3);    // measured 0.20
  EXPECT_LT(atQuiet.most, 0.3);    // measured 0.11
  EXPECT_GT(notes, 0.8);
}

TEST(TempoWeight, APathThatTurnsBackIsNoNewsUntilItPassesWhereItWas) {
  // The demo's concert cases (tracker/README.md, sixteenth session): at a new chord the chosen
  // tracker turned back from 4.06 s to 3.92 s for 0.24 s, the chord's first frames matching the
  // last chord's better, and the tempo model followed it back.
  tracker::TempoModelConfig tc;
  tc.backwardSeconds = 0.3;  // 15 frames
  tracker::BackwardGuard g(tc, 0.02);
  for (int i = 0; i < 20; ++i) EXPECT_FALSE(g.update(0, 100 + i));  // moving on
  EXPECT_FALSE(g.update(0, 119));                                     // a frame's hesitation
  EXPECT_TRUE(g.update(0, 113));                                      // turned back
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(g.update(0, 113 + i));      // still behind 119
  EXPECT_FALSE(g.update(0, 119));                                     // where it was: news again
  EXPECT_FALSE(g.update(1, 50));                                      // another tracker chosen: afresh
  EXPECT_FALSE(g.update(1, 51));
  g.restart();                                                        // the chosen one started anew
  EXPECT_FALSE(g.update(1, 20));
  EXPECT_TRUE(g.update(1, 18));
  // Behind a furthest position older than backwardSeconds does not count.
  tracker::BackwardGuard h(tc, 0.02);
  EXPECT_FALSE(h.update(0, 200));
  for (int i = 0; i < 14; ++i) EXPECT_TRUE(h.update(0, 150));
  EXPECT_FALSE(h.update(0, 150));  // 200 has left the window
  tc.backwardSeconds = 0;
  tracker::BackwardGuard off(tc, 0.02);
  EXPECT_FALSE(off.update(0, 200));
  EXPECT_FALSE(off.update(0, 100));
}

TEST(TrackingScore, MeasuresErrorInLiveTime) {
  // Truth: 1 s lead-in, then the reference runs at half speed.
  const MonotoneMap truth({{0.0, 0.0}, {1.0, 0.0}, {21.0, 10.0}});
  std::vector<tools::TrackedFrame> exact, late;
  for (double t = 0.02; t < 21.0; t += 0.02) {
    exact.push_back({t, truth(t), t < 1.0});
    late.push_back({t, truth(t - 0.05), t < 1.0});  // reports where the music was 50 ms ago
  }
  const auto a = tools::scoreTracking(exact, truth);
  EXPECT_NEAR(a.meanMs, 0.0, 1e-6);
  EXPECT_NEAR(a.lockOnS, 1.0, 0.03);
  const auto b = tools::scoreTracking(late, truth);
  EXPECT_NEAR(b.medianMs, 50.0, 0.5);
  EXPECT_NEAR(b.within100, 1.0, 1e-9);
}

TEST_F(Tracking, RecoversWhenThePianistRestartsAPhrase) {
  // Bars 1-16, then back to bar 5 and on to the end (bar 24): a restart of 11 bars.
  tools::RenderOptions lo;
  lo.tracks = {2, 3};
  lo.soundfont = animator::synth::resolveSoundfont("timgm");
  lo.curve = TempoCurve::parse("beat,ratio\n0,0.9\n", "live");
  lo.tailSeconds = 0.0;
  const auto first = midi::excerpt(score, 0, score.beatsAtBar(17));
  const auto second = midi::excerpt(score, score.beatsAtBar(5), score.beatsAtBar(25));
  auto a = tools::renderMidi(first, lo);
  lo.leadInSeconds = 0.0;
  auto b = tools::renderMidi(second, lo);
  const double restartAt = a.audio.seconds();
  a.audio.samples.insert(a.audio.samples.end(), b.audio.samples.begin(), b.audio.samples.end());
  const auto live = audio::resample(audio::mixToMono(a.audio), a.audio.sampleRate, 22050);
  const auto bundle = bundle::Bundle::open(dir / "bundle");
  const auto piece = tracker::Piece::load(bundle);
  tracker::Tracker trk(tracker::TrackerConfig{}, piece);
  const double beat5 = score.tempo.beatsToSeconds(score.beatsAtBar(5));
  double recoveredAt = -1, goodSince = -1;
  for (std::size_t pos = 0; pos + 441 <= live.size(); pos += 441) {
    const auto& e = trk.process(&live[pos]);
    if (e.liveS < restartAt + 0.2 || e.liveS > live.size() / 22050.0 - 1.0) continue;
    // Truth after the restart: reference = beat 5's time + the excerpt's own reference time.
    const double trueRef = beat5 + b.liveToReference(e.liveS - restartAt);
    const double errRef = std::abs(e.refS - trueRef);  // seconds of reference time (tempo 0.9)
    if (std::getenv("DUET_TEST_DEBUG") && e.frame % 25 == 0) {
      std::printf("t=%.1f true=%.2f est=%.2f chosen=%d cost=%.3f |", e.liveS - restartAt, trueRef, e.refS, e.chosen, e.cost);
      for (int i = 0; i < trk.trackerCount(); ++i)
        if (trk.odtw(i).started()) std::printf(" [%d] %.2f c=%.3f", i, (trk.odtw(i).position() + 1) * 0.02, trk.odtw(i).recentCost());
      std::printf("\n");
    }
    if (errRef > 0.1) {
      goodSince = -1;
      continue;
    }
    if (goodSince < 0) goodSince = e.liveS;
    if (recoveredAt < 0 && e.liveS - goodSince >= 2.0) recoveredAt = goodSince - restartAt;
  }
  std::cout << "restart: locked again " << recoveredAt << " s after the restart\n";
  EXPECT_GE(recoveredAt, 0.0);  // it does come back ...
  EXPECT_LT(recoveredAt, 6.0);  // ... within a few seconds
}
