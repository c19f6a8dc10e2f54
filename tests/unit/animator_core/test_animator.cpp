#include <gtest/gtest.h>

#include <cstring>

#include "animator/follower.hpp"
#include "animator/score_player.hpp"
#include "common/midi.hpp"
#include "midi_builder.hpp"
#include "packets.hpp"

using namespace animator;
using protocol::v1::Position;
using protocol::v1::TrackerState;

namespace {
using duet::test::packet;

struct RecordingSink : EventSink {
  std::vector<duet::midi::Event> events;
  int allOff = 0;
  void send(const duet::midi::Event& e) noexcept override { events.push_back(e); }
  void allNotesOff() noexcept override { ++allOff; }
  int notesOn() const {
    int n = 0;
    for (const auto& e : events) n += e.kind == duet::midi::EventKind::kNoteOn;
    return n;
  }
};
}  // namespace

TEST(LiveClock, UsesTheFastestPacketsAndResetsOnNewSession) {
  LiveClock c;
  EXPECT_TRUE(c.observe(packet(0, 1.0, 0, 1), 101.005));
  EXPECT_FALSE(c.observe(packet(1, 1.02, 0, 1), 101.021));  // 4 ms faster: one packet alone does not set it
  EXPECT_NEAR(c.liveAt(102.001), 1.996, 1e-9);
  EXPECT_FALSE(c.observe(packet(2, 1.04, 0, 1), 101.041));  // a second as fast: it does
  EXPECT_NEAR(c.liveAt(102.001), 2.0, 1e-9);
  EXPECT_TRUE(c.observe(packet(0, 0.02, 0, 1, TrackerState::kTracking, "00000000000000bb"), 200.0));
  EXPECT_NEAR(c.liveAt(200.98), 1.0, 1e-9);
}

TEST(LiveClock, OnePacketClaimingALiveTimeAheadDoesNotMoveIt) {
  LiveClock c;
  for (int i = 0; i < 50; ++i) c.observe(packet(i, 1.0 + 0.02 * i, 0, 1), 101.001 + 0.02 * i);
  const double before = c.offset();
  c.observe(packet(50, 2.0 + 0.049, 0, 1), 102.001);  // 49 ms ahead: within the gate's tolerance
  EXPECT_DOUBLE_EQ(c.offset(), before);
  c.observe(packet(51, 2.02, 0, 1), 102.021);
  EXPECT_DOUBLE_EQ(c.offset(), before);
  // A rebase (the receiver followed a confirmed change) starts afresh.
  EXPECT_TRUE(c.observe(packet(52, 5.04, 0, 1), 102.041, true));
  EXPECT_NEAR(c.offset(), 102.041 - 5.04, 1e-12);
}

TEST(LiveClock, CountsTheSendersLatencyButNotAnAbsurdOne) {
  LiveClock c;
  auto withLatency = [](std::uint64_t seq, double live, double latency) {
    auto p = packet(seq, live, 0, 1);
    p.latencyS = latency;
    return p;
  };
  // The tracker heard live time 1.0 12 ms before it sent the packet, which took 1 ms.
  c.observe(withLatency(0, 1.0, 0.012), 50.013);
  c.observe(withLatency(1, 1.02, 0.012), 50.033);
  EXPECT_NEAR(c.liveAt(50.033), 1.032, 1e-9);
  // One packet claiming 5 s of latency does not move the clock.
  c.observe(withLatency(2, 1.04, 5.0), 50.053);
  EXPECT_NEAR(c.liveAt(50.053), 1.052, 1e-9);
}

TEST(PositionFollower, DeadReckonsBetweenPackets) {
  PositionFollower f(FollowerConfig{});
  f.onPacket(packet(0, 10.0, 5.0, 1.2));
  auto o = f.at(10.0);
  EXPECT_TRUE(o.playing);
  EXPECT_NEAR(o.refS, 5.0, 1e-9);
  o = f.at(10.5);  // no packet for 0.5 s: 5 + 1.2 * 0.5
  EXPECT_NEAR(o.refS, 5.6, 1e-9);
}

TEST(PositionFollower, SmallErrorsAreMadeUpSmoothlyWithoutGoingBack) {
  FollowerConfig cfg;
  PositionFollower f(cfg);
  double last = 0;
  // Packets every 20 ms; from live 1.0 s on the tracker says we are 0.1 s behind where dead
  // reckoning put us (no outage: no re-lock, a smooth correction).
  for (int i = 0; i <= 150; ++i) {
    const double t = i * 0.02;
    f.onPacket(packet(static_cast<std::uint64_t>(i), t, t >= 1.0 ? t - 0.1 : t, 1.0));
    const auto o = f.at(t);
    ASSERT_GE(o.refS, last) << "went backwards at " << t;
    ASSERT_TRUE(i == 0 || !o.jumped) << t;
    last = o.refS;
  }
  // After 2 s (4 time constants) the output agrees with the target 3.0 - 0.1.
  EXPECT_NEAR(last, 2.9, 0.01);
  EXPECT_EQ(f.relocks(), 0u);
}

TEST(PositionFollower, AfterAnOutageTheFirstPacketReLocksAtOnce) {
  PositionFollower f(FollowerConfig{});
  for (int i = 0; i <= 50; ++i) {
    f.onPacket(packet(static_cast<std::uint64_t>(i), i * 0.02, i * 0.02, 1.0));
    f.at(i * 0.02);
  }
  // 0.5 s without packets (dead reckoning at tempo 1), then the piano turns out 60 ms further.
  for (double t = 1.02; t < 1.5; t += 0.02) f.at(t);
  f.onPacket(packet(76, 1.52, 1.58, 1.0));
  const auto o = f.at(1.52);
  EXPECT_NEAR(o.refS, 1.58, 1e-9);
  EXPECT_FALSE(o.jumped);  // behind: moved on, the player plays through (no seek)
  EXPECT_EQ(f.relocks(), 1u);
  // Ahead after an outage: a seek back.
  for (double t = 1.54; t < 2.19; t += 0.02) f.at(t);  // dead reckoning reaches ~2.26
  f.onPacket(packet(110, 2.2, 2.2, 1.0));
  const auto back = f.at(2.2);
  EXPECT_NEAR(back.refS, 2.2, 1e-9);
  EXPECT_TRUE(back.jumped);
  EXPECT_EQ(f.relocks(), 2u);
  EXPECT_EQ(f.resyncs(), 0u);
}

TEST(PositionFollower, OneLostPacketIsNotAnOutageButBeingLostIs) {
  PositionFollower f(FollowerConfig{});
  std::uint64_t seq = 0;
  auto feed = [&](double live, double ref, TrackerState s) {
    f.onPacket(packet(seq++, live, ref, 1.0, s));
    return f.at(live);
  };
  for (int i = 0; i <= 50; ++i) feed(i * 0.02, i * 0.02, TrackerState::kTracking);
  // One lost packet (a flicker, or a forged one), then tracking 15 ms off: made up smoothly.
  feed(1.02, 1.02, TrackerState::kLost);
  feed(1.04, 1.055, TrackerState::kTracking);
  EXPECT_EQ(f.relocks(), 0u);
  // Lost for 0.3 s, then tracking 30 ms off: a re-lock.
  for (int i = 0; i < 15; ++i) feed(1.06 + 0.02 * i, 1.075 + 0.02 * i, TrackerState::kLost);
  feed(1.38, 1.42, TrackerState::kTracking);
  EXPECT_EQ(f.relocks(), 1u);
}

TEST(PositionFollower, LostBeforeEverTrackingHolds) {
  PositionFollower f(FollowerConfig{});
  f.onPacket(packet(0, 0.02, 0.0, 1.0, TrackerState::kWaiting));
  EXPECT_FALSE(f.at(0.02).playing);
  f.onPacket(packet(1, 0.04, 0.0, 1.0, TrackerState::kLost));  // no tracker says this: hold
  EXPECT_FALSE(f.at(0.04).playing);
  f.onPacket(packet(2, 0.06, 0.0, 1.0, TrackerState::kTracking));
  EXPECT_TRUE(f.at(0.06).playing);
  f.onPacket(packet(3, 0.08, 0.02, 1.0, TrackerState::kLost));  // lost after tracking: carries on
  EXPECT_TRUE(f.at(0.08).playing);
}

TEST(PositionFollower, LargeErrorsResync) {
  PositionFollower f(FollowerConfig{});
  f.onPacket(packet(0, 0.0, 0.0, 1.0));
  f.at(0.0);
  f.onPacket(packet(1, 1.0, 20.0, 1.0));  // the pianist skipped ahead
  const auto o = f.at(1.0);
  EXPECT_TRUE(o.jumped);
  EXPECT_NEAR(o.refS, 20.0, 1e-9);
  EXPECT_EQ(f.resyncs(), 1u);
}

TEST(PositionFollower, HoldsWhileWaitingAndStopsAfterHoldWhenLost) {
  FollowerConfig cfg;
  cfg.holdSeconds = 2.0;
  PositionFollower f(cfg);
  f.onPacket(packet(0, 0.0, 0.0, 1.0, TrackerState::kWaiting));
  EXPECT_FALSE(f.at(1.0).playing);
  f.onPacket(packet(1, 1.0, 0.0, 1.0));
  EXPECT_TRUE(f.at(1.0).playing);
  f.onPacket(packet(2, 1.5, 0.5, 1.0, TrackerState::kLost));
  EXPECT_TRUE(f.at(2.5).playing);  // 1.5 s after the last tracking packet: carry on
  EXPECT_NEAR(f.at(2.9).refS, 1.9, 0.02);
  EXPECT_FALSE(f.at(3.1).playing);  // beyond holdSeconds: stop
  // Stale packets (older seq) are ignored.
  f.onPacket(packet(1, 1.0, 0.0, 1.0));
  EXPECT_FALSE(f.at(3.2).playing);
}

TEST(ScorePlayer, PlaysInOrderAndReleasesOnSeek) {
  const auto file = duet::midi::parse(duet::test::smallDuet(4, 120));
  ScorePlayer player(ScorePlayerConfig{}, ScorePlayer::eventsOf(file, {1}));
  RecordingSink sink;
  player.advance(0.0, sink);  // first position: program change and the note at 0
  for (double t = 0.0; t <= 2.1; t += 0.01) player.advance(t, sink);
  EXPECT_EQ(sink.notesOn(), 3);  // half notes at 0, 1, 2 s
  EXPECT_EQ(player.notesStarted(), 3u);
  bool sawProgram = false;
  for (const auto& e : sink.events) sawProgram |= e.kind == duet::midi::EventKind::kProgramChange && e.a == 40;
  EXPECT_TRUE(sawProgram);
  const int offsBefore = sink.allOff;
  player.advance(1.0, sink);  // backwards: a seek
  EXPECT_EQ(sink.allOff, offsBefore + 1);
  EXPECT_EQ(player.sounding(), 0);
  player.advance(6.0, sink);  // 5 s forward: also a seek, nothing in between played
  EXPECT_EQ(sink.notesOn(), 3);
  player.stop(sink);
  EXPECT_EQ(player.sounding(), 0);
}

// A tracker whose tempo lags its own positions (a regression over seconds in an accelerando
// says 0.93 while the positions advance at 1.0): the proportional correction alone leaves
// (1.0 - 0.93) * correctionSeconds of constant lag (17.5 ms at 0.25 s), every note late; the
// learnt bias removes it.
TEST(PositionFollower, ATempoThatLagsThePositionsLeavesNoConstantLag) {
  auto lagAfter = [](double integralSeconds) {
    FollowerConfig cfg;
    cfg.integralSeconds = integralSeconds;
    PositionFollower f(cfg);
    double lag = 0;
    for (int i = 0; i <= 1000; ++i) {  // 20 s of packets every 20 ms
      const double t = i * 0.02;
      f.onPacket(packet(static_cast<std::uint64_t>(i), t, t, 0.93));
      for (int k = 0; k < 4; ++k) {  // audio blocks of 5 ms between packets
        const double at = t + 0.005 * k;
        lag = at - f.at(at).refS;
      }
    }
    return lag;
  };
  EXPECT_NEAR(lagAfter(0), 0.07 * FollowerConfig{}.correctionSeconds, 0.003);  // the old behaviour, for the record
  EXPECT_LT(std::abs(lagAfter(FollowerConfig{}.integralSeconds)), 0.003);
}
