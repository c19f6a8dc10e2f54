// The receiver's gate (protocol/v1/gate.hpp): sequence bookkeeping and plausibility, on
// simulated arrival times. Every attack is a packet that decodes and is in range.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "common/config.hpp"
#include "packets.hpp"
#include "protocol/v1/codec.hpp"
#include "protocol/v1/gate.hpp"

using namespace protocol::v1;
using Verdict = Gate::Verdict;

namespace {
constexpr const char* kA = "0123456789abcdef";
constexpr const char* kB = "fedcba9876543210";

Position packet(std::uint64_t seq, double live, double ref, double tempo = 1.0,
                TrackerState s = TrackerState::kTracking, const char* session = kA) {
  return duet::test::packet(seq, live, ref, tempo, s, session);
}

// A real tracker: a packet every 20 ms of its live time, arriving `transit` later on a receive
// clock that starts at 1000 s; its own clock may run fast or slow by `ppm`.
struct Tracker {
  const char* session = kA;
  std::uint64_t seq = 0;
  double live = 5.0, ref = 2.0, tempo = 1.0;
  double ppm = 0;
  double localAtLive0 = 995.0;
  Position next() {
    live += 0.02;
    ref += 0.02 * tempo;
    return packet(seq++, live, ref, tempo, TrackerState::kTracking, session);
  }
  double arrival(double transit = 0.001) const { return localAtLive0 + live * (1 + ppm * 1e-6) + transit; }
};

Gate::Judgement feed(Gate& g, Tracker& t, double transit = 0.001) {
  const Position p = t.next();
  return g.observe(p, t.arrival(transit));
}
}  // namespace

TEST(Gate, CountsLossStaleDuplicatesAndFollowsARestartedTracker) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  t.next();
  t.next();  // two lost
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  EXPECT_EQ(g.lost(), 2u);
  EXPECT_EQ(g.observe(packet(2, t.live - 0.06, t.ref - 0.06), t.arrival()).verdict, Verdict::kStale);
  EXPECT_EQ(g.observe(packet(5, t.live, t.ref), t.arrival()).verdict, Verdict::kDuplicate);
  // The tracker restarts: silence, then a new session whose live time starts at 0.
  const double restartAt = t.arrival() + 1.0;
  Tracker u;
  u.session = kB;
  u.live = 0;
  u.localAtLive0 = restartAt;
  const auto first = feed(g, u);
  EXPECT_EQ(first.verdict, Verdict::kAccept);
  EXPECT_TRUE(first.sessionChanged);
  EXPECT_EQ(g.sessionChanges(), 1u);
  EXPECT_EQ(feed(g, u).verdict, Verdict::kAccept);
  // A late (or replayed) packet of the session left behind does not switch back.
  EXPECT_EQ(g.observe(packet(2, 5.06, 2.06), u.arrival()).verdict, Verdict::kStale);
  EXPECT_EQ(feed(g, u).verdict, Verdict::kAccept);
  EXPECT_EQ(g.sessionChanges(), 1u);
  EXPECT_EQ(g.implausible(), 0u);
}

TEST(Gate, OneHugeLiveTimeIsImplausibleAndTheStreamGoesOn) {
  for (double forged : {1e12, 1e308, 50.0}) {
    Gate g;
    Tracker t;
    for (int i = 0; i < 50; ++i) ASSERT_EQ(feed(g, t).verdict, Verdict::kAccept);
    Position p = packet(t.seq, forged, t.ref + 0.02);  // the next seq, everything else normal
    const auto j = g.observe(p, t.arrival() + 0.01);
    EXPECT_EQ(j.verdict, Verdict::kImplausible) << forged;
    EXPECT_EQ(j.rule, forged > 1e9 ? Rule::kLiveAbsurd : Rule::kLiveAhead) << forged;
    for (int i = 0; i < 50; ++i) ASSERT_EQ(feed(g, t).verdict, Verdict::kAccept) << forged << " packet " << i;
    EXPECT_EQ(g.implausible(), 1u);
    EXPECT_EQ(g.jumpsFollowed(), 0u);
  }
}

TEST(Gate, ASequenceJumpIsNotBelievedFromOnePacket) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  const auto j = g.observe(packet(std::uint64_t{1} << 62, t.live + 0.02, t.ref + 0.02), t.arrival() + 0.005);
  EXPECT_EQ(j.verdict, Verdict::kImplausible);
  EXPECT_EQ(j.rule, Rule::kSeqJump);
  int accepted = 0;
  for (int i = 0; i < 400; ++i) accepted += feed(g, t).verdict == Verdict::kAccept;
  EXPECT_EQ(accepted, 400);
  EXPECT_EQ(g.lost(), 0u);
  // A gap that elapsed time explains is loss, not a jump: a 2 s outage.
  for (int i = 0; i < 100; ++i) t.next();
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  EXPECT_EQ(g.lost(), 100u);
}

TEST(Gate, AnAbsurdLiveTimeIsRejectedEvenAsTheFirstPacketOfASession) {
  Gate g;
  EXPECT_EQ(g.observe(packet(0, 1e12, 0), 10.0).rule, Rule::kLiveAbsurd);  // nothing to judge it by but its size
  EXPECT_EQ(g.observe(packet(0, 0.02, 0), 10.02).verdict, Verdict::kAccept);
  // After the tracker fell silent, a stranger's new session claiming 1e308 s is not followed.
  EXPECT_EQ(g.observe(packet(0, 1e308, 0, 1.0, TrackerState::kTracking, kB), 20.0).rule, Rule::kLiveAbsurd);
  EXPECT_EQ(g.sessionChanges(), 0u);
}

TEST(Gate, AForgedSessionIsNotFollowedWhileTheTrackerSends) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  // Forged packets of a new session, even several in a row, between the real ones.
  for (int round = 0; round < 50; ++round) {
    for (int k = 0; k < 5; ++k) {
      const auto j = g.observe(packet(round * 5 + k, 300 + round * 0.02, 200, 1.0, TrackerState::kTracking, kB),
                               t.arrival() + 0.001 * (k + 1));
      EXPECT_EQ(j.verdict, Verdict::kImplausible);
    }
    EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  }
  EXPECT_EQ(g.sessionChanges(), 0u);
  EXPECT_EQ(g.implausible(Rule::kSessionUnconfirmed), 250u);
}

TEST(Gate, AConsistentForgedStreamBetweenRealPacketsIsNeverConfirmed) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  // The attacker knows the session and sends 3 self-consistent packets far ahead per real one.
  std::uint64_t fseq = 1000;
  double fref = 400;
  for (int i = 0; i < 200; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(g.observe(packet(fseq++, t.live + 0.001, fref), t.arrival() + 0.002 + 0.001 * k).verdict,
                Verdict::kImplausible);
      fref += 0.001;
    }
    EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  }
  EXPECT_EQ(g.jumpsFollowed(), 0u);
}

TEST(Gate, ARealJumpIsFollowedAfterConfirmation) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  t.ref += 30;  // the tracker re-found the pianist 30 s on
  EXPECT_EQ(feed(g, t).rule, Rule::kPositionJump);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kImplausible);
  const auto j = feed(g, t);
  EXPECT_EQ(j.verdict, Verdict::kAccept);
  EXPECT_TRUE(j.jumpFollowed);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  EXPECT_EQ(g.jumpsFollowed(), 1u);
  // Back, and a tempo that doubles at once: the same.
  t.ref -= 20;
  for (int i = 0; i < 2; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kImplausible);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  t.tempo = 2.5;
  for (int i = 0; i < 2; ++i) EXPECT_EQ(feed(g, t).rule, Rule::kTempoJump);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  EXPECT_EQ(g.jumpsFollowed(), 3u);
}

TEST(Gate, ATrackerWhoseInputClockSlippedIsFollowedAfterConfirmation) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 50; ++i) feed(g, t);
  t.localAtLive0 += 3.0;  // its input stalled 3 s: every packet now arrives 3 s "late"
  EXPECT_EQ(feed(g, t).rule, Rule::kLiveBehind);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kImplausible);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  // A smaller slip (1 s) is within liveBehindSeconds: never rejected.
  t.localAtLive0 += 1.0;
  for (int i = 0; i < 50; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
}

TEST(Gate, ClockDriftAndNetworkJitterAreNeverImplausible) {
  // Two hours of packets from a tracker whose sound card runs 500 ppm fast or slow, over a
  // network with 0-40 ms of jitter and 5% loss: nothing is judged implausible.
  for (double ppm : {-500.0, 0.0, 500.0}) {
    Gate g;
    Tracker t;
    t.ppm = ppm;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(0.0, 0.04), u(0, 1);
    std::uint64_t judged = 0;
    for (int i = 0; i < 2 * 3600 * 50; ++i) {
      const Position p = t.next();
      if (u(rng) < 0.05) continue;
      const auto j = g.observe(p, t.arrival(0.001 + jitter(rng)));
      ASSERT_EQ(j.verdict, Verdict::kAccept) << "ppm " << ppm << " packet " << i << " " << toString(j.rule);
      ++judged;
    }
    EXPECT_GT(judged, 330000u);
  }
}

TEST(Gate, ContradictionsAreCountedByRule) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  // Each forged packet takes the next real packet's seq and arrives just before it.
  auto forged = [&](auto mutate) {
    Position p = packet(t.seq, t.live + 0.02, t.ref + 0.02);
    mutate(p);
    const Rule r = g.observe(p, t.arrival() + 0.015).rule;
    EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
    return r;
  };
  EXPECT_EQ(forged([](Position& p) { p.state = TrackerState::kWaiting; }), Rule::kStateOrder);
  EXPECT_EQ(forged([](Position& p) { p.tempoRatio = 0; }), Rule::kTempoJump);
  EXPECT_EQ(forged([](Position& p) { p.tempoRatio = 16; }), Rule::kTempoJump);
  EXPECT_EQ(forged([](Position& p) { p.liveS -= 1.0; }), Rule::kTimeBack);
  EXPECT_EQ(forged([](Position& p) { p.refS += 5; }), Rule::kPositionJump);
  EXPECT_EQ(forged([](Position& p) { p.liveS -= 30; }), Rule::kLiveBehind);
  // A latency that is believed (<= 0.5 s) claims the live instant 0.45 s before it was.
  EXPECT_EQ(forged([](Position& p) { p.latencyS = 0.45; }), Rule::kLiveAhead);
  EXPECT_EQ(g.implausible(), 7u);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
  // Lost before the tracker ever tracked is out of order.
  {
    Gate w;
    EXPECT_EQ(w.observe(packet(0, 0.02, 0, 1.0, TrackerState::kWaiting), 1.0).verdict, Verdict::kAccept);
    EXPECT_EQ(w.observe(packet(1, 0.04, 0, 1.0, TrackerState::kLost), 1.02).rule, Rule::kStateOrder);
    EXPECT_EQ(w.observe(packet(1, 0.04, 0, 1.0, TrackerState::kTracking), 1.021).verdict, Verdict::kAccept);
  }
  // The tracker's own lost state is not a contradiction, nor its return to tracking.
  Position lost = t.next();
  lost.state = TrackerState::kLost;
  EXPECT_EQ(g.observe(lost, t.arrival()).verdict, Verdict::kAccept);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
}

TEST(Gate, AForgedSessionDuringAnOutageDoesNotLockOutTheTracker) {
  // The tracker's packets stop for a second; a stranger's packet of a new session arrives and
  // is followed (the current session is silent). When the real tracker comes back, the
  // stranger's session is silent in turn, so the real one is followed again.
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  for (int i = 0; i < 50; ++i) t.next();  // 1 s outage
  EXPECT_TRUE(g.observe(packet(0, 1e6, 100, 1.0, TrackerState::kTracking, kB), t.arrival() - 0.5).sessionChanged);
  const auto back = feed(g, t);
  EXPECT_EQ(back.verdict, Verdict::kAccept);
  EXPECT_TRUE(back.sessionChanged);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
}

TEST(Gate, DuplicatesOfACandidateDoNotResetIt) {
  Gate g;
  Tracker t;
  for (int i = 0; i < 20; ++i) feed(g, t);
  t.ref += 30;
  const Position a = t.next();
  EXPECT_EQ(g.observe(a, t.arrival()).verdict, Verdict::kImplausible);
  EXPECT_EQ(g.observe(a, t.arrival() + 0.001).verdict, Verdict::kDuplicate);  // the network duplicated it
  EXPECT_EQ(feed(g, t).verdict, Verdict::kImplausible);
  EXPECT_EQ(feed(g, t).verdict, Verdict::kAccept);
}

TEST(Gate, ConfigIsValidatedAndRead) {
  EXPECT_TRUE(validate(GateConfig{}).empty());
  GateConfig bad;
  bad.confirmPackets = 0;
  bad.liveAheadSeconds = -1;
  EXPECT_EQ(validate(bad).size(), 2u);
  nlohmann::json j = {{"liveAheadSeconds", 0.2}, {"confirmPackets", 4}, {"bogus", 1}};
  std::vector<std::string> errors;
  duet::config::Reader r(&j, "animator.gate", &errors);
  GateConfig c;
  readConfig(r, c);
  EXPECT_DOUBLE_EQ(c.liveAheadSeconds, 0.2);
  EXPECT_EQ(c.confirmPackets, 4);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("bogus"), std::string::npos);
  EXPECT_EQ(toJson(GateConfig{})["confirmPackets"], 3);
}

TEST(FastestOffset, AFewLyingPacketsCannotMoveItButDriftDoes) {
  FastestOffset f;
  f.add(10.005);
  EXPECT_DOUBLE_EQ(f.value(), 10.005);
  f.add(10.001);
  EXPECT_DOUBLE_EQ(f.value(), 10.005);  // never the smallest: one packet cannot set it
  for (int i = 0; i < 500; ++i) f.add(10.0 + 0.001 * (i % 7));
  EXPECT_NEAR(f.value(), 10.0, 1e-12);
  for (int i = 0; i < 8; ++i) {  // 8 packets 40 ms ahead among 512
    f.add(9.96);
    for (int k = 0; k < 20; ++k) f.add(10.0 + 0.001 * (k % 7));
  }
  EXPECT_NEAR(f.value(), 10.0, 1e-12);
  for (int i = 0; i < 30; ++i) f.add(9.96);  // a stream of them: followed
  EXPECT_NEAR(f.value(), 9.96, 1e-12);
  // A sender's clock running 500 ppm slow: the offset grows 10 ms per 20 s, and follows.
  FastestOffset d;
  for (int i = 0; i < 3000; ++i) d.add(5.0 + 0.0005 * 0.02 * i);
  EXPECT_NEAR(d.value(), 5.0 + 0.0005 * 0.02 * 2999, 0.006);
}

// Golden streams (tests/data/protocol/v1/streams/*.jsonl, kept forever like the packets): each
// line is a datagram, its arrival time and the verdict expected ("implausible/<rule>").
TEST(Gate, GoldenStreams) {
  const std::filesystem::path dir = DUET_TEST_DATA "/protocol/v1/streams";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".jsonl") continue;
    ++files;
    std::ifstream in(e.path());
    std::string line;
    Gate g;
    int n = 0;
    while (std::getline(in, line)) {
      const auto j = nlohmann::json::parse(line);
      if (j.contains("comment")) continue;
      ++n;
      const auto d = decode(j["packet"].dump());
      ASSERT_TRUE(d.ok()) << e.path().filename() << " line " << n << ": " << d.message;
      const auto v = g.observe(d.position, j["at"].get<double>());
      std::string got = v.verdict == Verdict::kAccept      ? "accept"
                        : v.verdict == Verdict::kStale     ? "stale"
                        : v.verdict == Verdict::kDuplicate ? "duplicate"
                                                           : "implausible/" + std::string(toString(v.rule));
      EXPECT_EQ(got, j["expect"].get<std::string>()) << e.path().filename() << " line " << n;
    }
    EXPECT_GT(n, 5) << e.path();
  }
  EXPECT_GE(files, 6);
}
