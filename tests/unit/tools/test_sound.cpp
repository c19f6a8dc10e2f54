// The violinist's sound: the audio engine's timing (notes sound when the pianist's timing puts
// them, ahead of the output latency), the block clock, the fault relay's plan, and the two
// assessments (note log against a known truth; the paper's latency from a duet recording).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "animator/synth/engine.hpp"
#include "duet/eval.hpp"
#include "duet/eval_tracking.hpp"
#include "duet/relay.hpp"
#include "duet/render.hpp"
#include "duet/roles.hpp"
#include "duet/room.hpp"
#include "common/tempo_curve.hpp"
#include "midi_builder.hpp"
#include "packets.hpp"
#include "score_events.hpp"

using namespace animator;
using namespace animator::synth;
using protocol::v1::Position;
using protocol::v1::TrackerState;

namespace {
double g_now = 0;
double fakeNow() { return g_now; }

using duet::test::packet;

std::vector<ScoreEvent> notesAt(const std::vector<double>& refs) {
  return duet::test::violinPart(refs, 0.2, [](std::size_t) { return 69; });
}

// Runs the engine as a device would: `rate` Hz, buffers of `frames`, a buffer heard `dac`
// seconds after its callback; the tracker's packets (tempo `tempo`, ref = tempo * live) arrive
// every 20 ms, `netDelay` after their live instant. Returns (note, local time it was rendered).
struct Rendered {
  SoundedNote note;
  double renderedAt;
};
std::vector<Rendered> runEngine(double dac, double netDelay, double tempo, double seconds, bool stopAtEnd = false,
                                int* soundingAtEnd = nullptr) {
  const double rate = 48000;
  const int frames = 256;
  SynthConfig sc;
  sc.sampleRate = static_cast<int>(rate);
  Synth synth(sc, defaultSoundfont());
  Performer perf(FollowerConfig{}, ScorePlayerConfig{}, notesAt({1.0, 1.5, 2.0, 2.5, 3.0}), synth);
  duet::SpscRing<SoundedNote> ring(64);
  perf.setNoteLog(&ring);
  duet::TripleBuffer<Arrival> latest;
  AudioEngine engine(EngineConfig{}, perf, synth, rate, latest, nullptr);
  engine.setClock(&fakeNow);
  LiveClock clock;
  std::vector<float> buf(frames * 2);
  std::vector<Rendered> out;
  std::uint64_t seq = 0;
  double nextPacketLive = 0.02;
  const double localStart = 100.0;  // the animator's clock is not the tracker's
  for (double t = 0; t < seconds; t += frames / rate) {
    g_now = localStart + t;
    while (nextPacketLive + netDelay <= t) {
      auto p = packet(seq++, nextPacketLive, tempo * nextPacketLive, tempo);
      clock.observe(p, localStart + nextPacketLive + netDelay);
      latest.write(Arrival{p, clock.offset(), 0});
      nextPacketLive += 0.02;
    }
    engine.renderAudio(buf.data(), frames, 2, dac);
    SoundedNote n;
    while (ring.pop(&n, 1) == 1) out.push_back({n, g_now - localStart});
  }
  if (stopAtEnd) {
    engine.requestStop();
    engine.renderAudio(buf.data(), frames, 2, dac);
  }
  if (soundingAtEnd) *soundingAtEnd = perf.player().sounding();
  return out;
}
}  // namespace

TEST(BlockClock, FollowsTheSampleCountThroughJitterAndResyncsOnJumps) {
  BlockClock c(0.02, 0.02);
  const double buf = 256.0 / 48000;
  double prev = c.next(10.0, buf);
  for (int i = 1; i < 500; ++i) {
    const double jitter = ((i * 7919) % 7 - 3) * 0.001;  // +-3 ms wake-up jitter
    const double t = c.next(10.0 + i * buf + jitter, buf);
    EXPECT_NEAR(t - prev, buf, 0.0002) << i;  // steps stay the buffer length (+-0.2 ms)
    prev = t;
  }
  EXPECT_EQ(c.resyncs(), 0u);
  const double jumped = c.next(prev + buf + 0.5, buf);  // a stall of half a second
  EXPECT_NEAR(jumped, prev + buf + 0.5, 1e-9);
  EXPECT_EQ(c.resyncs(), 1u);
}

TEST(AudioEngine, NotesSoundOnTimeWhateverTheOutputLatency) {
  ASSERT_FALSE(defaultSoundfont().empty()) << "install fluid-soundfont-gm";
  for (double dac : {0.005, 0.05, 0.2}) {
    const auto notes = runEngine(dac, 0.001, 1.0, 3.4);
    ASSERT_EQ(notes.size(), 5u) << "dac " << dac;
    for (const auto& r : notes) {
      // Heard at the live time of its score place (tempo 1: live = ref), within a sub-block
      // plus the 1 ms network delay the clock cannot see ...
      EXPECT_NEAR(r.note.liveS, r.note.refS, 0.0035) << "dac " << dac;
      // ... because it was rendered one output latency ahead of that time.
      EXPECT_NEAR(r.renderedAt, r.note.refS - 0.001 - dac, 256.0 / 48000 + 0.002) << "dac " << dac;
    }
  }
}

TEST(AudioEngine, DeadReckonsAheadAtTheTrackedTempo) {
  ASSERT_FALSE(defaultSoundfont().empty());
  // The pianist plays at 1.25x: score place ref is reached at live ref / 1.25. Packets arrive
  // 30 ms late and the device adds 100 ms: the engine plays 130 ms beyond the newest packet.
  const auto notes = runEngine(0.1, 0.03, 1.25, 3.0);
  ASSERT_GE(notes.size(), 4u);
  for (const auto& r : notes) EXPECT_NEAR(r.note.liveS, r.note.refS / 1.25, 0.0035 + 0.0);
}

TEST(AudioEngine, AStopReleasesEveryNote) {
  ASSERT_FALSE(defaultSoundfont().empty());
  int sounding = -1;
  runEngine(0.01, 0.001, 1.0, 1.05, true, &sounding);  // stops while the 1.0 s note sounds
  EXPECT_EQ(sounding, 0);
}

TEST(FaultPlan, LossGapsBurstsJitterAndDuplicatesAsConfigured) {
  using duet::tools::FaultConfig;
  using duet::tools::FaultPlan;
  auto run = [](FaultConfig c, int n, std::vector<std::vector<double>>* fates = nullptr) {
    FaultPlan p(c);
    int passed = 0;
    for (int i = 0; i < n; ++i) {
      auto f = p.fate(i * 0.02);
      passed += !f.empty();
      if (fates) fates->push_back(f);
    }
    return passed;
  };
  FaultConfig loss;
  loss.loss = 0.2;
  EXPECT_NEAR(run(loss, 10000) / 10000.0, 0.8, 0.02);
  EXPECT_EQ(run(loss, 1000), run(loss, 1000));  // seeded: the same plan every run
  FaultConfig gap;
  gap.gapStart = 10;
  gap.gapSeconds = 1;
  std::vector<std::vector<double>> fates;
  EXPECT_EQ(run(gap, 1000, &fates), 1000 - 50);  // 1 s of 20 ms packets
  for (int i = 0; i < 1000; ++i) EXPECT_EQ(fates[i].empty(), i * 0.02 >= 10 - 1e-9 && i * 0.02 < 11 - 1e-9) << i;
  FaultConfig burst;
  burst.burstStart = 0.02;
  burst.burstLength = 10;
  fates.clear();
  const int passed = run(burst, 20000, &fates);
  int runs = 0, lost = 0;
  for (std::size_t i = 0; i < fates.size(); ++i)
    if (fates[i].empty()) {
      ++lost;
      if (i == 0 || !fates[i - 1].empty()) ++runs;
    }
  EXPECT_GT(double(lost) / runs, 6.0);  // losses come in runs, not alone
  EXPECT_LT(passed, 20000);
  FaultConfig jitter;
  jitter.delaySeconds = 0.05;
  jitter.jitterSeconds = 0.1;
  fates.clear();
  run(jitter, 1000, &fates);
  int reordered = 0;
  for (std::size_t i = 1; i < fates.size(); ++i) {
    EXPECT_GE(fates[i][0], i * 0.02 + 0.05 - 1e-9);
    EXPECT_LE(fates[i][0], i * 0.02 + 0.15 + 1e-9);
    reordered += fates[i][0] < fates[i - 1][0];
  }
  EXPECT_GT(reordered, 100);
  FaultConfig dup;
  dup.duplicate = 0.1;
  fates.clear();
  run(dup, 10000, &fates);
  int twice = 0;
  for (const auto& f : fates) twice += f.size() == 2;
  EXPECT_NEAR(twice / 10000.0, 0.1, 0.015);
}

TEST(EvalOnsets, LagIsMeasuredAgainstThePianistsTiming) {
  // The pianist at 0.8x after a 2 s lead-in: score second s sounds at 2 + s / 0.8.
  duet::MonotoneMap truth({{0.0, 0.0}, {2.0, 0.0}, {12.0, 8.0}});
  std::vector<duet::tools::SoundedNoteRow> notes;
  const double lags[] = {0.010, -0.020, 0.030, 0.080, 0.005};
  for (int i = 0; i < 5; ++i) notes.push_back({2.0 + (i + 1) / 0.8 + lags[i], double(i + 1), 69});
  const auto s = duet::tools::scoreOnsets(notes, truth, {1.0, 2.0, 3.0, 4.0, 5.0, 6.0});
  EXPECT_EQ(s.scored, 5u);
  EXPECT_EQ(s.missing, 1u);  // the note at 6 s never sounded
  EXPECT_NEAR(s.medianAbsMs, 20, 1e-6);
  EXPECT_NEAR(s.signedMedianMs, 10, 1e-6);
  EXPECT_NEAR(s.within50, 0.8, 1e-9);
  EXPECT_NEAR(s.meanAbsMs, 29, 1e-6);
}

namespace {
// Some tracks of a score through a soundfont at a constant tempo ratio after a lead-in.
duet::audio::Buffer renderPart(const duet::midi::File& score, std::vector<int> tracks, const std::string& soundfont,
                               double ratio, double leadIn) {
  duet::tools::RenderOptions ro;
  ro.tracks = std::move(tracks);
  ro.soundfont = resolveSoundfont(soundfont);
  ro.leadInSeconds = leadIn;
  ro.tailSeconds = 1.0;
  if (ratio != 1.0) ro.curve = duet::TempoCurve::parse("beat,ratio\n0," + std::to_string(ratio) + "\n", "test");
  return duet::tools::renderMidi(score, ro).audio;
}
std::vector<float> toMono(const duet::audio::Buffer& b, int rate) {
  return duet::audio::resample(duet::audio::mixToMono(b), b.sampleRate, rate);
}
}  // namespace

TEST(EvalTracking, RecoversAKnownViolinLatencyFromTheRecordingAlone) {
  ASSERT_FALSE(defaultSoundfont().empty());
  namespace fs = std::filesystem;
  const auto bytes = duet::test::smallDuet(12, 100);
  const fs::path mid = fs::temp_directory_path() / "duet-eval-tracking.mid";
  std::ofstream(mid, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  const auto score = duet::midi::read(mid);
  const auto roles = duet::tools::detectRoles(score, {}, nullptr);
  tracker::FeatureConfig fc;
  auto render = [&](std::vector<int> tracks, const std::string& sf, double ratio, double leadIn) {
    return toMono(renderPart(score, std::move(tracks), sf, ratio, leadIn), fc.sampleRate);
  };
  // The concert: the pianist at 0.9x on another piano after 1 s; the violin at the same tempo,
  // 60 ms late (its lead-in is 60 ms longer).
  duet::tools::DuetRecording rec;
  rec.livePiano = render(roles.pianoTracks, "timgm", 0.9, 1.0);
  rec.liveViolin = render({roles.violinTrack}, "fluid", 0.9, 1.06);
  rec.refPiano = render(roles.pianoTracks, "fluid", 1.0, 0.0);
  rec.refViolin = render({roles.violinTrack}, "fluid", 1.0, 0.0);
  const auto a = duet::tools::assessDuet(rec, score, roles.violinTrack, fc);
  ASSERT_GT(a.onsets.size(), 15u);
  EXPECT_NEAR(a.signedMeanMs, 60, 10);
  EXPECT_NEAR(a.medianAbsMs, 60, 10);
  // 60 ms at 90 bpm is 0.36 of a 16th.
  std::vector<double> s;
  for (const auto& p : a.onsets) s.push_back(p.sixteenths);
  std::sort(s.begin(), s.end());
  EXPECT_NEAR(s[s.size() / 2], 0.06 / (60.0 / 90 / 4), 0.06);
  std::vector<double> bpms;
  for (const auto& tb : a.tempo) bpms.push_back(tb.second);
  std::sort(bpms.begin(), bpms.end());
  ASSERT_GT(bpms.size(), 40u);
  EXPECT_NEAR(bpms[bpms.size() / 2], 90, 3);
  EXPECT_NEAR(bpms[bpms.size() / 10], 90, 12);
  EXPECT_NEAR(bpms[bpms.size() * 9 / 10], 90, 12);
  EXPECT_GE(a.bars.size(), 12u);
  fs::remove(mid);
}

// The assessment after a concert: the piano microphone hears the piano in a hall, with noise and
// the virtual violin from the loudspeakers at -6 dB under it; the reference piano is another
// soundfont, dry. The latency at the violin's onsets must still come out as the truth's (60 ms).
TEST(EvalTracking, RecoversTheLatencyFromAHallRecordingWithTheViolinLeakingIntoThePianoMicrophone) {
  ASSERT_FALSE(defaultSoundfont().empty());
  const auto bytes = duet::test::smallDuet(16, 100);
  const auto score = duet::midi::parse(bytes, "small duet");
  const auto roles = duet::tools::detectRoles(score, {}, nullptr);
  tracker::FeatureConfig fc;  // the defaults a bundle gets from `duet prepare`
  auto render = [&](std::vector<int> tracks, const std::string& sf, double ratio, double leadIn) {
    return renderPart(score, std::move(tracks), sf, ratio, leadIn);
  };
  auto mono = [&](const duet::audio::Buffer& b) { return toMono(b, fc.sampleRate); };
  // The pianist at 1.1x on TimGM6mb after 1 s, the violin 60 ms late on FluidR3.
  auto piano = render(roles.pianoTracks, "timgm", 1.1, 1.0);
  const auto violin = render({roles.violinTrack}, "fluid", 1.1, 1.06);
  duet::tools::mixUnder(piano.samples, violin.samples, 6.0);
  duet::tools::RoomOptions hall;
  hall.rt60Seconds = 1.6;
  hall.noiseDb = -50;
  duet::tools::applyRoom(piano, hall);
  duet::tools::DuetRecording rec;
  rec.livePiano = mono(piano);
  rec.liveViolin = mono(violin);
  rec.refPiano = mono(render(roles.pianoTracks, "fluid", 1.0, 0.0));
  rec.refViolin = mono(render({roles.violinTrack}, "fluid", 1.0, 0.0));
  const auto a = duet::tools::assessDuet(rec, score, roles.violinTrack, fc);
  ASSERT_GT(a.onsets.size(), 20u);
  EXPECT_NEAR(a.medianAbsMs, 60, 10);
  EXPECT_NEAR(a.signedMeanMs, 60, 15);
  EXPECT_LT(a.p95AbsMs, 120);
}
