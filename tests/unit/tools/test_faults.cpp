// The animator through a faulty network: the real receive path (Receiver::handleDatagram:
// decode, auth, sequence), the network thread's hand-over (ArrivalPublisher) and the audio
// engine with FluidSynth, on a simulated clock, with the fault relay's own plan (FaultPlan)
// deciding each datagram's fate. The pianist's tempo swings by +-12% so dead reckoning alone
// drifts; every test asserts where the violin is heard against where the piano is, not just
// that nothing broke.
#include <gtest/gtest.h>

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <cmath>
#include <functional>
#include <map>
#include <cstdio>
#include <numbers>

#include "animator/synth/engine.hpp"
#include "attacks.hpp"
#include "duet/relay.hpp"
#include "packets.hpp"
#include "score_events.hpp"
#include "protocol/udp/udp.hpp"
#include "protocol/v1/auth.hpp"
#include "protocol/v1/codec.hpp"

using namespace animator;
using namespace animator::synth;
using protocol::v1::Position;

namespace {
double g_now = 0;
double fakeNow() { return g_now; }
double g_arrival = 0;  // the receive clock: when the datagram being handled arrived
double fakeArrival() { return g_arrival; }

// The pianist: tempo 1 +- 12% over a 7 s period; ref(t) is its integral.
constexpr double kSwing = 0.12, kPeriod = 7.0;
double tempoAt(double t) { return 1.0 + kSwing * std::sin(2 * std::numbers::pi * t / kPeriod); }
double refAt(double t) {
  return t + kSwing * kPeriod / (2 * std::numbers::pi) * (1 - std::cos(2 * std::numbers::pi * t / kPeriod));
}

// A note every 250 ms, climbing two octaves and again.
std::vector<ScoreEvent> scale(double seconds) {
  std::vector<double> refs;
  for (double r = 0.5; r < seconds; r += 0.25) refs.push_back(r);
  return duet::test::violinPart(refs, 0.2, [](std::size_t i) { return 62 + static_cast<int>(i % 24); });
}

struct Sample {
  double localS;  // when the buffer was rendered (simulated local clock)
  double errMs;   // where the violin is heard minus where the piano is, in ms of live time
};

struct Scenario {
  duet::tools::FaultConfig faults;
  double seconds = 12;
  // A tracker restart: from this live time on, a new session whose live time starts at 0.
  double restartAt = -1;
  // The animator starts (a restart) this long after the tracker.
  double animatorStart = 0;
  const protocol::v1::Key* key = nullptr;
  bool garbage = false;  // a hostile datagram between every two packets
  // Forged packets that decode and are in range: at a tracker live time, a copy of that real
  // packet with the next seq, changed by `forge`, arriving 5 ms after it and before the next real
  // one (a stranger who reads the stream and is quicker than the tracker).
  struct Attack {
    double atLive;
    std::function<void(Position&)> forge;
  };
  std::vector<Attack> attacks;
  EngineConfig engine;
  FollowerConfig follower;
};

struct Result {
  std::vector<Sample> samples;
  std::vector<double> deliveries;  // local times packets were accepted
  protocol::udp::ReceiverCounters counters;
  std::uint64_t relocks = 0, resyncs = 0;
};

constexpr double kLocalStart = 1000.0;  // the animator's clock is not the tracker's
constexpr double kDac = 0.01;           // device output latency
constexpr double kTransit = 0.001;      // the network's own fastest transit

Result run(const Scenario& sc) {
  SynthConfig synthCfg;
  synthCfg.sampleRate = 48000;
  Synth synth(synthCfg, defaultSoundfont());
  Performer perf(sc.follower, ScorePlayerConfig{}, scale(refAt(sc.seconds) + 1), synth);
  duet::TripleBuffer<Arrival> latest;
  AudioEngine engine(sc.engine, perf, synth, 48000, latest, nullptr);
  engine.setClock(&fakeNow);
  ArrivalPublisher publisher(latest);
  Result res;
  boost::asio::io_context io;
  protocol::udp::Receiver receiver(io, protocol::udp::resolve(io, "127.0.0.1", 0),
                                   [&](const Position& p, const protocol::udp::Delivery& d) {
                                     publisher.publish(p, d.arrivalS, d.rebased);
                                     res.deliveries.push_back(d.arrivalS);
                                   });
  receiver.setClock(&fakeArrival);
  if (sc.key) receiver.setKey(*sc.key);

  // The tracker's packets, every 20 ms, each through the fault plan: (delivery time, datagram).
  duet::tools::FaultPlan plan(sc.faults);
  std::multimap<double, std::string> inFlight;
  std::vector<std::string> history;  // every real datagram, for replays
  std::uint64_t seq = 0;
  const char* session = "00000000000000aa";
  double sessionStart = 0;
  for (double live = 0.02; live < sc.seconds; live += 0.02) {
    if (sc.restartAt > 0 && live >= sc.restartAt && sessionStart == 0) {
      session = "00000000000000bb";
      sessionStart = live;  // the restarted tracker's live time 0 is this instant
      seq = 0;
    }
    auto p = duet::test::packet(seq++, live - sessionStart, refAt(live), tempoAt(live),
                                protocol::v1::TrackerState::kTracking, session);
    std::string datagram = protocol::v1::encode(p);
    if (sc.key) datagram = protocol::v1::sign(datagram, *sc.key);
    for (double at : plan.fate(kLocalStart + live)) inFlight.emplace(at + kTransit, datagram);
    history.push_back(datagram);
    for (const auto& a : sc.attacks)
      if (a.atLive >= live - 0.01 && a.atLive < live + 0.01) {
        Position f = p;
        ++f.seq;
        if (!a.forge) {  // a replay of the real packet of a second ago
          inFlight.emplace(kLocalStart + live + kTransit + 0.005, history[history.size() > 50 ? history.size() - 51 : 0]);
          continue;
        }
        a.forge(f);
        inFlight.emplace(kLocalStart + live + kTransit + 0.005, protocol::v1::encode(f));
      }
    if (sc.garbage) {
      static const char* kHostile[] = {"\x01\x02 not json", R"({"v":"duet/2","type":"position"})",
                                       R"({"v":"duet/1","type":"position","seq":1,"ref_s":NaN})",
                                       R"({"v":"duet/1","type":"position","seq":"x"})"};
      inFlight.emplace(kLocalStart + live + 0.01, kHostile[seq % 4]);
    }
  }

  std::vector<float> buf(256 * 2);
  const double bufferS = 256.0 / 48000;
  for (double t = 0; t < sc.seconds; t += bufferS) {
    g_now = kLocalStart + t;
    while (!inFlight.empty() && inFlight.begin()->first <= g_now) {
      g_arrival = inFlight.begin()->first;
      if (t >= sc.animatorStart) receiver.handleDatagram(inFlight.begin()->second.data(), inFlight.begin()->second.size());
      inFlight.erase(inFlight.begin());
    }
    if (t < sc.animatorStart) continue;
    engine.renderAudio(buf.data(), 256, 2, kDac);
    Heard h;
    if (!engine.heard(h) || !h.playing) continue;
    const double heardLive = t + kDac;  // the true live time this buffer is heard at
    res.samples.push_back({g_now, (h.refS - refAt(heardLive)) / tempoAt(heardLive) * 1000});
  }
  res.counters = receiver.counters();
  res.relocks = perf.follower().relocks();
  res.resyncs = perf.follower().resyncs();
  return res;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * (v.size() - 1))];
}
std::vector<double> absErrors(const Result& r, double fromLocal = kLocalStart + 1.0) {
  std::vector<double> e;
  for (const auto& s : r.samples)
    if (s.localS >= fromLocal) e.push_back(std::abs(s.errMs));
  return e;
}

// Outages: spans of more than `minGap` between accepted packets. For each, the largest error
// while it lasted and the largest error from 100 ms after packets came back to 1 s after.
struct Outage {
  double from, to, driftMs, afterMs;
};
std::vector<Outage> outages(const Result& r, double minGap) {
  std::vector<Outage> out;
  for (std::size_t i = 1; i < r.deliveries.size(); ++i) {
    const double a = r.deliveries[i - 1], b = r.deliveries[i];
    if (b - a <= minGap) continue;
    Outage o{a, b, 0, 0};
    for (const auto& s : r.samples) {
      if (s.localS > a && s.localS <= b) o.driftMs = std::max(o.driftMs, std::abs(s.errMs));
      if (s.localS >= b + 0.1 && s.localS <= b + 1.0) o.afterMs = std::max(o.afterMs, std::abs(s.errMs));
    }
    out.push_back(o);
  }
  return out;
}
}  // namespace

class Faults : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_FALSE(defaultSoundfont().empty()) << "install fluid-soundfont-gm"; }
};

TEST_F(Faults, ACleanNetworkIsTheBaseline) {
  const auto r = run(Scenario{});
  const auto e = absErrors(r);
  EXPECT_LT(percentile(e, 0.5), 3.0);
  EXPECT_LT(percentile(e, 1.0), 6.0);
  EXPECT_EQ(r.counters.lostBySeqGap, 0u);
  EXPECT_EQ(r.relocks + r.resyncs, 0u);
}

TEST_F(Faults, HalfThePacketsLostStillFollowsWithinAFewMilliseconds) {
  Scenario sc;
  sc.faults.loss = 0.5;
  sc.faults.seed = 3;
  const auto r = run(sc);
  const auto e = absErrors(r);
  EXPECT_GT(r.counters.lostBySeqGap, 200u);
  EXPECT_LT(percentile(e, 0.5), 4.0);
  EXPECT_LT(percentile(e, 1.0), 15.0);
}

TEST_F(Faults, AfterABurstOrAGapTheViolinIsBackWithin100Ms) {
  for (double gap : {0.3, 1.0, 2.0}) {
    Scenario sc;
    sc.faults.gapStart = 4.0;  // seconds after the first datagram: where the tempo changes fastest
    sc.faults.gapSeconds = gap;
    const auto r = run(sc);
    const auto o = outages(r, 0.2);
    ASSERT_EQ(o.size(), 1u) << gap;
    // Dead reckoning at the last tempo drifts while the piano changes tempo ...
    EXPECT_GT(o[0].driftMs, gap >= 1 ? 15.0 : 2.0) << gap;
    EXPECT_LT(o[0].driftMs, 150.0) << gap;  // ... but keeps playing (no hold, no stop)
    // ... and 100 ms after packets return the violin is with the piano again.
    EXPECT_LT(o[0].afterMs, 8.0) << gap;
    std::printf("gap %.1f s: drift %.1f ms while out, %.1f ms 100 ms after\n", gap, o[0].driftMs, o[0].afterMs);
    EXPECT_EQ(r.resyncs, 0u) << gap;
    if (gap == 2.0) {
      // Without the re-lock the same error would be made up over correctionSeconds.
      sc.follower.relockToleranceSeconds = 1.0;
      const auto slow = outages(run(sc), 0.2);
      ASSERT_EQ(slow.size(), 1u);
      EXPECT_GT(slow[0].afterMs, 30.0);
    }
  }
  Scenario bursts;
  bursts.faults.burstStart = 0.01;
  bursts.faults.burstLength = 15;  // ~300 ms outages
  bursts.faults.seed = 5;
  const auto r = run(bursts);
  const auto o = outages(r, 0.2);
  ASSERT_GE(o.size(), 2u);
  for (const auto& x : o) EXPECT_LT(x.afterMs, 8.0) << "burst at " << x.from - kLocalStart;
}

TEST_F(Faults, ReorderedAndDuplicatedPacketsAreOrderedBySequence) {
  Scenario sc;
  sc.faults.jitterSeconds = 0.2;  // up to 10 packet intervals: heavy reordering
  sc.faults.duplicate = 0.3;
  sc.faults.seed = 11;
  const auto r = run(sc);
  EXPECT_GT(r.counters.stale, 100u);
  EXPECT_GT(r.counters.duplicates, 20u);
  const auto e = absErrors(r);
  // The clock takes the fastest packet, and a late one still says when its position held.
  EXPECT_LT(percentile(e, 0.5), 4.0);
  EXPECT_LT(percentile(e, 0.99), 12.0);
}

TEST_F(Faults, AConstantNetworkDelayIsALagUntilDeclared) {
  // One-way packets cannot measure a constant transit: the violin is that much late, and
  // output.extraLeadSeconds (the delay, declared) takes it back.
  for (double lead : {0.0, 0.2}) {
    Scenario sc;
    sc.faults.delaySeconds = 0.2;
    sc.faults.jitterSeconds = 0.05;
    sc.engine.extraLeadSeconds = lead;
    const auto r = run(sc);
    std::vector<double> signedErr;
    for (const auto& s : r.samples)
      if (s.localS > kLocalStart + 1.5) signedErr.push_back(s.errMs);
    const double median = percentile(signedErr, 0.5);
    if (lead == 0) EXPECT_NEAR(median, -200.0, 8.0);
    else EXPECT_NEAR(median, 0.0, 5.0);
  }
}

TEST_F(Faults, EverythingAtOnceWithHostilePacketsAndAKey) {
  protocol::v1::Key key;
  key.bytes.assign(32, 7);
  Scenario sc;
  sc.faults.loss = 0.3;
  sc.faults.burstStart = 0.005;
  sc.faults.burstLength = 10;
  sc.faults.jitterSeconds = 0.1;
  sc.faults.duplicate = 0.1;
  sc.faults.seed = 17;
  sc.key = &key;
  sc.garbage = true;
  const auto r = run(sc);
  using protocol::v1::Reject;
  // With a key every hostile datagram is unauthenticated, whatever else is wrong with it.
  EXPECT_GT(r.counters.rejected[static_cast<std::size_t>(Reject::kUnauthenticated)], 400u);
  EXPECT_GT(r.counters.accepted, 200u);
  const auto e = absErrors(r);
  EXPECT_LT(percentile(e, 0.5), 5.0);
  for (const auto& x : outages(r, 0.2)) EXPECT_LT(x.afterMs, 8.0) << "outage at " << x.from - kLocalStart;
}

// One forged packet at a time, each well-formed and in range, between the real ones: the violin
// is where it would have been without them (issue 13's attacks on the accepted path).
TEST_F(Faults, NoSinglePacketMovesTheViolin) {
  Scenario sc;
  sc.seconds = 14;
  const auto baseline = run(sc);
  const char* other = "00000000000000ff";
  using S = protocol::v1::TrackerState;
  const std::vector<std::pair<const char*, std::function<void(Position&)>>> forgeries = {
      {"live_s 1e12", [](Position& p) { p.liveS = 1e12; }},
      {"live_s 1e308", [](Position& p) { p.liveS = 1e308; }},
      {"live_s +30 s", [](Position& p) { p.liveS += 30; }},
      {"live_s +0.09 s", [](Position& p) { p.liveS += 0.09; }},
      {"latency_s 0.45", [](Position& p) { p.latencyS = 0.45; }},
      {"seq 2^62", [](Position& p) { p.seq = std::uint64_t{1} << 62; }},
      {"seq +40", [](Position& p) { p.seq += 40; }},
      {"ref_s +100", [](Position& p) { p.refS += 100; }},
      {"ref_s 0", [](Position& p) { p.refS = 0; }},
      {"tempo 0", [](Position& p) { p.tempoRatio = 0; }},
      {"tempo 16", [](Position& p) { p.tempoRatio = 16; }},
      {"state waiting", [](Position& p) { p.state = S::kWaiting; }},
      {"state lost", [](Position& p) { p.state = S::kLost; }},
      {"new session", [other](Position& p) { std::memcpy(p.session.data(), other, 16); p.seq = 0; p.refS = 90; }},
  };
  for (std::size_t i = 0; i < forgeries.size(); ++i)
    sc.attacks.push_back({2.0 + 0.8 * double(i), forgeries[i].second});
  const auto r = run(sc);
  const auto e = absErrors(r), b = absErrors(baseline);
  std::printf("forged: accepted %llu of %llu real, implausible %llu; |error| median %.2f ms (baseline %.2f), max %.2f ms (baseline %.2f)\n",
              static_cast<unsigned long long>(r.counters.accepted), static_cast<unsigned long long>(baseline.counters.accepted),
              static_cast<unsigned long long>(r.counters.rejected[static_cast<std::size_t>(protocol::v1::Reject::kImplausible)]),
              percentile(e, 0.5), percentile(b, 0.5), percentile(e, 1.0), percentile(b, 1.0));
  // Every real packet still accepted, but one that a forged packet accepted in its place (its
  // seq taken, so the real one is a duplicate): "state lost" is plausible, and harmless.
  EXPECT_GE(r.counters.accepted + 2, baseline.counters.accepted);
  EXPECT_GE(r.counters.rejected[static_cast<std::size_t>(protocol::v1::Reject::kImplausible)], forgeries.size() - 2);
  EXPECT_LE(r.counters.sessionChanges, 0u);
  EXPECT_EQ(r.resyncs, 0u) << "a forged packet made the violin jump";
  EXPECT_LT(percentile(e, 0.5), percentile(b, 0.5) + 0.5);
  EXPECT_LT(percentile(e, 1.0), percentile(b, 1.0) + 10.0);
}

// Every attack of the hostile relay (tests/support/attacks.hpp), one every 0.2 s, over a faulty
// network: the violin as close to the piano as over the same network without them, no jump.
TEST_F(Faults, EveryAttackOfTheHostileRelayOverAFaultyNetwork) {
  Scenario sc;
  sc.seconds = 16;
  sc.faults.loss = 0.05;
  sc.faults.duplicate = 0.05;
  sc.faults.jitterSeconds = 0.03;
  sc.faults.seed = 8;
  const auto baseline = run(sc);
  const auto all = duet::test::attacks();
  for (int i = 0; 1.0 + 0.2 * i < sc.seconds - 1; ++i) {
    const auto& a = all[static_cast<std::size_t>(i) % all.size()];
    sc.attacks.push_back({1.0 + 0.2 * i, a.forge});
  }
  const auto r = run(sc);
  const auto e = absErrors(r), b = absErrors(baseline);
  std::printf("every attack: %zu forged, implausible %llu; |error| median %.2f ms (baseline %.2f), p99 %.2f (%.2f), max %.2f (%.2f); relocks %llu (%llu)\n",
              sc.attacks.size(), static_cast<unsigned long long>(r.counters.rejected[static_cast<std::size_t>(protocol::v1::Reject::kImplausible)]),
              percentile(e, 0.5), percentile(b, 0.5), percentile(e, 0.99), percentile(b, 0.99), percentile(e, 1.0),
              percentile(b, 1.0), static_cast<unsigned long long>(r.relocks), static_cast<unsigned long long>(baseline.relocks));
  EXPECT_EQ(r.resyncs, 0u);
  EXPECT_EQ(r.counters.sessionChanges, 0u);
  EXPECT_LE(r.relocks, baseline.relocks);
  EXPECT_LT(percentile(e, 0.5), percentile(b, 0.5) + 0.5);
  EXPECT_LT(percentile(e, 0.99), percentile(b, 0.99) + 5.0);
}

TEST_F(Faults, ARestartedTrackerIsFollowedAtOnce) {
  Scenario sc;
  sc.restartAt = 6.0;
  sc.faults.jitterSeconds = 0.06;  // the old session's last packets arrive after the new one's first
  sc.faults.seed = 2;
  const auto r = run(sc);
  EXPECT_EQ(r.counters.sessionChanges, 1u);
  double firstNew = 0;
  for (double d : r.deliveries)
    if (d >= kLocalStart + 6.0) {
      firstNew = d;
      break;
    }
  ASSERT_GT(firstNew, 0);
  double worst = 0;
  for (const auto& s : r.samples)
    if (s.localS >= firstNew + 0.1 && s.localS < firstNew + 2) worst = std::max(worst, std::abs(s.errMs));
  // Followed at once: within milliseconds, where waiting for the old session's silence would be
  // hundreds. Measured 11.8 ms with the follower's 0.25 s correction (6.5 ms with 0.5 s, which
  // follows the packets' 60 ms jitter less closely and an accelerando's tempo worse: issue 14).
  std::printf("restart: worst |error| %.2f ms from 0.1 s to 2 s after the new session's first packet\n", worst);
  EXPECT_LT(worst, 15.0);
}

TEST_F(Faults, ARestartedAnimatorPicksUpThePlaceFromTheNextPacket) {
  Scenario sc;
  sc.animatorStart = 7.3;  // joins mid-piece
  const auto r = run(sc);
  ASSERT_FALSE(r.samples.empty());
  EXPECT_LT(r.samples.front().localS - (kLocalStart + 7.3), 0.03);  // playing within 30 ms
  double worst = 0;
  for (const auto& s : r.samples)
    if (s.localS >= kLocalStart + 7.4) worst = std::max(worst, std::abs(s.errMs));
  EXPECT_LT(worst, 6.0);
}
