#pragma once
// Turns a stream of position packets into a smooth, monotone play position on the reference
// timeline, evaluated at any instant (dead reckoning between packets).
//
// LiveClock maps the animator's own clock to the tracker's live time: offset = the smallest
// (arrival - live_s - latency_s) seen in the current session, i.e. the packet that travelled
// fastest, less the latency its sender reported (input device, processing): a low quantile of
// the last 512 packets' offsets (protocol/v1/clock_offset.hpp), so that packets claiming a live
// time or a latency ahead of the truth cannot move the clock unless they are one in fifty, and a
// sender's clock drifting either way is followed.
//
// PositionFollower: the target at live time t from the latest packet p is
// p.ref_s + p.tempo_ratio * (t - p.live_s). The output never steps backwards for small errors:
// it runs at tempo + bias + error / correctionSeconds (never below 0), so a 40 ms lag is made up
// over ~0.25 s; an error larger than resyncSeconds jumps (a seek). The bias learns a persistent
// difference between the packets' tempo and the rate their positions actually advance at (a
// tracker whose tempo lags an accelerando, as a regression over seconds does): it integrates the
// error, bias' = error / (correctionSeconds * integralSeconds), so such a difference leaves no
// constant lag (with the proportional term alone it left (rate - tempo) * correctionSeconds: ~30 ms
// on the loopback test's take, every note late). integralSeconds = 4 * correctionSeconds is
// critically damped; 0 turns the bias off. The defaults (0.25 s, 2 s) were chosen on the
// tracking benchmark's 116 cases, where the violin behind the follower was within 50 ms of the
// exact score time 87.9% of the time with 0.5 s and 4 s, 88.6% with these, 88.7% with 0.15 s
// (tracker/README.md, twentieth session); on the loopback test's steep accelerando the notes'
// signed median went 13 -> 4 ms. While the tracker is waiting the
// output holds; while it is lost, or packets stop, it continues at the last tempo for
// holdSeconds, then stops. After an outage (no packet for relockAfterSeconds of live time, or
// the tracker back from being lost for as long) the first packet re-locks at once: an error beyond
// relockToleranceSeconds is closed at once, not made up slowly, so the violin is back with the
// piano within one audio buffer of packets returning (behind: it moves on and the score player
// plays through the notes between; ahead: a seek back).
//
// Pure: no clocks of its own, times are passed in (tests use a fake clock).
#include <cstdint>

#include "common/config.hpp"
#include "protocol/v1/clock_offset.hpp"
#include "protocol/v1/messages.hpp"

namespace animator {

class LiveClock {
 public:
  // Returns true when the mapping changed a lot (new session, first packet, or `rebase`: the
  // receiver followed a confirmed change of the stream, so the old minimum no longer holds).
  bool observe(const protocol::v1::Position& p, double localArrivalS, bool rebase = false) noexcept;
  bool valid() const { return m_valid; }
  double liveAt(double localS) const { return localS - m_offset; }
  double localAt(double liveS) const { return liveS + m_offset; }
  double offset() const { return m_offset; }

 private:
  bool m_valid = false;
  double m_offset = 0;
  protocol::v1::FastestOffset m_fastest;
  std::array<char, 17> m_session{};
};

struct FollowerConfig {
  double correctionSeconds = 0.25;  // time constant for making up small errors
  double integralSeconds = 2.0;     // time constant of the learnt rate bias (0: none)
  double maxBiasRatio = 0.3;       // the bias stays within this fraction of the tempo
  double integralAfterSeconds = 2.0;  // the bias learns from this long into a session on
  double resyncSeconds = 0.4;      // errors larger than this jump
  double holdSeconds = 3.0;        // keep playing at the last tempo when lost or silent
  double maxRateRatio = 2.0;       // correction never runs faster than this times the tempo
  double relockAfterSeconds = 0.2;       // a silence this long (live time) counts as an outage
  double relockToleranceSeconds = 0.01;  // after an outage, larger errors are jumped at once
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, FollowerConfig& c);
void readConfig(duet::config::Reader& r, FollowerConfig& c);

class PositionFollower {
 public:
  explicit PositionFollower(const FollowerConfig& cfg) : m_cfg(cfg) {}

  void onPacket(const protocol::v1::Position& p) noexcept;

  struct Output {
    bool playing = false;  // false: hold (waiting, stopped, or no packet yet)
    bool jumped = false;   // the position jumped (seek) at this evaluation
    double refS = 0;
    double tempoRatio = 0;
  };
  // Advances to live time t (non-decreasing between calls).
  Output at(double liveS) noexcept;

  std::uint64_t resyncs() const { return m_resyncs; }
  std::uint64_t relocks() const { return m_relocks; }  // jumps made on re-locking after an outage
  double tempo() const { return m_tempo; }    // of the last evaluation
  bool playing() const { return m_playing; }  // ditto

 private:
  Output evaluate(double liveS) noexcept;
  FollowerConfig m_cfg;
  bool m_have = false;
  protocol::v1::Position m_last{};
  double m_lastTrackingLive = 0;  // live time of the last packet in the tracking state
  double m_lostSinceLive = 0;     // live time of the first packet of the current lost run
  bool m_tracked = false;         // the session has tracked at least once
  bool m_started = false;
  double m_out = 0, m_outLive = 0;
  double m_bias = 0;  // learnt rate correction (see integralSeconds)
  double m_sessionLive = 0;  // live time of the session's first packet
  std::uint64_t m_resyncs = 0, m_relocks = 0;
  bool m_relock = false;  // the next evaluation follows an outage
  double m_tempo = 0;
  bool m_playing = false;
};

}  // namespace animator
