// The audio callbacks' bodies, run for many buffers with everything that happens on stage
// (packets, a seek, a wait, a lost tracker, a stop), must not allocate, free or lock: shown
// with the process-wide interposer in interpose.cpp.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <mutex>
#include <vector>

#include "animator/synth/engine.hpp"
#include "common/device/device.hpp"
#include "interpose.hpp"
#include "packets.hpp"
#include "score_events.hpp"

using namespace animator;
using namespace animator::synth;

namespace {
double g_now = 0;
double fakeNow() { return g_now; }

protocol::v1::Position packet(std::uint64_t seq, double live, double ref, protocol::v1::TrackerState s) {
  return duet::test::packet(seq, live, ref, 1.0, s);
}
}  // namespace

TEST(Realtime, TheInterposerSeesAllocationsAndLocksInEveryLibrary) {
  ASSERT_TRUE(duet::rt::interposed());
  duet::rt::beginAudioSection();
  void* volatile p = std::malloc(100);
  std::free(p);
  int* volatile q = new int[10];
  q[0] = 1;
  delete[] q;
  std::mutex m;
  m.lock();
  m.unlock();
  const auto c = duet::rt::endAudioSection();
  EXPECT_GE(c.allocations, 2u);
  EXPECT_GE(c.frees, 2u);
  EXPECT_GE(c.locks, 1u);
  // Inside a shared library too: creating a FluidSynth synthesizer allocates in libfluidsynth.
  duet::rt::beginAudioSection();
  {
    SynthConfig sc;
    Synth s(sc, defaultSoundfont());
  }
  EXPECT_GT(duet::rt::endAudioSection().allocations, 10u);
}

TEST(Realtime, TheAudioEngineNeverAllocatesFreesOrLocks) {
  const auto sf = defaultSoundfont();
  ASSERT_FALSE(sf.empty()) << "install fluid-soundfont-gm";
  SynthConfig sc;
  sc.sampleRate = 48000;
  Synth synth(sc, sf);
  // A dense part: a note every 100 ms with controllers and bends, so voices start and end.
  using duet::midi::EventKind;
  std::vector<ScoreEvent> ev;
  for (int i = 0; i < 400; ++i) {
    const double t = 0.1 * i;
    duet::test::addNote(ev, t, 60 + i % 24, 90, 0.15);
    ev.push_back({t, duet::test::channelEvent(EventKind::kControlChange, 11, i % 128, t)});
    auto bend = duet::test::channelEvent(EventKind::kPitchBend, 0, 0, t + 0.02);
    bend.value = (i % 5 - 2) * 500;
    ev.push_back({t + 0.02, bend});
  }
  Performer perf(FollowerConfig{}, ScorePlayerConfig{}, std::move(ev), synth);
  duet::SpscRing<SoundedNote> notes(1 << 12);
  perf.setNoteLog(&notes);
  duet::SpscRing<OutputChunk> chunks(1 << 12);
  duet::TripleBuffer<Arrival> latest;
  AudioEngine engine(EngineConfig{}, perf, synth, 48000, latest, &chunks);
  engine.setClock(&fakeNow);
  std::vector<float> buf(256 * 2);
  OutputChunk drained;
  SoundedNote n;
  std::uint64_t seq = 0;
  auto runFor = [&](double from, double to, double refOffset, protocol::v1::TrackerState st, bool sendPackets) {
    double nextPacket = from;
    for (double t = from; t < to; t += 256.0 / 48000) {
      g_now = t;
      if (sendPackets && t >= nextPacket) {
        latest.write(Arrival{packet(seq++, t, t + refOffset, st), 0.0, 0});
        nextPacket += 0.02;
      }
      engine.renderAudio(buf.data(), 256, 2, 0.01);
      while (chunks.pop(&drained, 1) == 1) {
      }
      while (notes.pop(&n, 1) == 1) {
      }
    }
  };
  using S = protocol::v1::TrackerState;
  runFor(0, 1.0, 0, S::kTracking, true);  // warm-up: FluidSynth's voices, the first seek
  const auto startedBefore = perf.player().notesStarted();
  duet::rt::beginAudioSection();
  runFor(1.0, 8.0, 0, S::kTracking, true);       // playing along
  runFor(8.0, 9.0, 10.0, S::kTracking, true);    // the pianist skipped ahead: a seek
  runFor(9.0, 10.0, 10.0, S::kWaiting, true);    // the tracker waits: everything released
  runFor(10.0, 14.0, 10.0, S::kTracking, true);  // and resumes
  runFor(14.0, 19.0, 10.0, S::kTracking, false); // packets stop: dead reckoning, then hold
  runFor(19.0, 22.0, 0.0, S::kLost, true);       // lost, and a jump back
  engine.requestStop();
  runFor(22.0, 23.0, 0.0, S::kTracking, true);   // tails after the stop
  const auto c = duet::rt::endAudioSection();
  EXPECT_GT(perf.player().notesStarted(), startedBefore + 100);
  EXPECT_GE(perf.player().seeks(), 2u);
  EXPECT_EQ(perf.player().sounding(), 0);
  EXPECT_EQ(c.allocations, 0u);
  EXPECT_EQ(c.frees, 0u);
  EXPECT_EQ(c.locks, 0u);
}

TEST(Realtime, TheOperatorsCommandsAreAppliedWithoutAllocatingFreeingOrLocking) {
  const auto sf = defaultSoundfont();
  ASSERT_FALSE(sf.empty()) << "install fluid-soundfont-gm";
  SynthConfig sc;
  sc.sampleRate = 48000;
  Synth synth(sc, sf);
  std::vector<ScoreEvent> ev;
  for (int i = 0; i < 300; ++i) duet::test::addNote(ev, 0.1 * i, 60 + i % 24, 90, 0.15);
  Performer perf(FollowerConfig{}, ScorePlayerConfig{}, std::move(ev), synth);
  duet::SpscRing<OutputChunk> chunks(1 << 12);
  duet::TripleBuffer<Arrival> latest;
  ControlQueue controls;
  AudioEngine engine(EngineConfig{}, perf, synth, 48000, latest, &chunks);
  engine.setClock(&fakeNow);
  engine.setControls(&controls);
  std::vector<float> buf(256 * 2);
  OutputChunk drained;
  std::uint64_t seq = 0;
  double t = 0, nextPacket = 0;
  // Renders until `to` inside an audio section and adds up what the audio thread did; the
  // commands are pushed between sections (their producer takes a mutex: not the audio thread's).
  duet::rt::Counts total;
  auto runTo = [&](double to, bool counted = true) {
    if (counted) duet::rt::beginAudioSection();
    for (; t < to; t += 256.0 / 48000) {
      g_now = t;
      if (t >= nextPacket) {
        latest.write(Arrival{packet(seq++, t, t, protocol::v1::TrackerState::kTracking), 0.0, 0});
        nextPacket += 0.02;
      }
      engine.renderAudio(buf.data(), 256, 2, 0.01);
      while (chunks.pop(&drained, 1) == 1) {
      }
    }
    if (!counted) return;
    const auto c = duet::rt::endAudioSection();
    total.allocations += c.allocations;
    total.frees += c.frees;
    total.locks += c.locks;
  };
  runTo(1.0, false);  // warm-up
  runTo(2.0);
  for (const Control& c : {Control{ControlKind::kHold, 0}, Control{ControlKind::kResume, 0}, Control{ControlKind::kMute, 0},
                           Control{ControlKind::kVolume, 0.5}, Control{ControlKind::kUnmute, 0}, Control{ControlKind::kLead, 0.01},
                           Control{ControlKind::kJump, 20.0}, Control{ControlKind::kJump, 4.0}, Control{ControlKind::kPanic, 0},
                           Control{ControlKind::kResume, 0}}) {
    ASSERT_TRUE(controls.push(c));
    runTo(t + 0.5);
  }
  ControlState state;
  ASSERT_TRUE(engine.controls(state));
  EXPECT_EQ(state.applied[static_cast<std::size_t>(ControlKind::kJump)], 2u);
  EXPECT_DOUBLE_EQ(state.volume, 0.5);
  EXPECT_EQ(total.allocations, 0u);
  EXPECT_EQ(total.frees, 0u);
  EXPECT_EQ(total.locks, 0u);
}

TEST(Realtime, TheCaptureCallbackNeverAllocatesFreesOrLocks) {
  // DeviceInput::capture is the input callback's whole body; it needs an open stream to exist,
  // so this runs when a device is there (the integration test starts JACK) and is skipped
  // otherwise.
  try {
    duet::device::PortAudioSession pa("duet-rt-test");
    duet::device::DeviceInput in(pa, "default", 22050);
    std::vector<float> block(2 * 256, 0.25f);
    duet::rt::beginAudioSection();
    for (int i = 0; i < 1000; ++i) in.capture(block.data(), 256);
    const auto c = duet::rt::endAudioSection();
    EXPECT_EQ(c.allocations + c.frees + c.locks, 0u);
  } catch (const std::exception& e) {
    GTEST_SKIP() << "no input device here: " << e.what();
  }
}
