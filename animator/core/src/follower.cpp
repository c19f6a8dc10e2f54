#include "animator/follower.hpp"

#include "protocol/v1/gate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace animator {
using protocol::v1::TrackerState;

bool LiveClock::observe(const protocol::v1::Position& p, double arrival, bool rebase) noexcept {
  // The live instant liveS happened latencyS before the packet was sent (the sender's own
  // input latency and processing), and at least the network's fastest transit before arrival.
  // The offset is a minimum over the session, so one packet claiming a huge latency would shift
  // the clock for good: latencies beyond kMaxBelievedLatencyS (no audio input is that slow)
  // count as 0, and the offset is a low quantile, not the smallest.
  const double latency = p.latencyS > 0 && p.latencyS <= protocol::v1::kMaxBelievedLatencyS ? p.latencyS : 0.0;
  const double offset = arrival - (p.liveS + latency);
  const bool newSession = std::memcmp(p.session.data(), m_session.data(), m_session.size()) != 0;
  if (!m_valid || newSession || rebase) {
    m_session = p.session;
    m_fastest.reset();
    m_fastest.add(offset);
    m_offset = m_fastest.value();
    m_valid = true;
    return true;
  }
  m_fastest.add(offset);
  m_offset = m_fastest.value();
  return false;
}

void fields(duet::config::Visitor& r, FollowerConfig& c) {
  r.number("correctionSeconds", c.correctionSeconds, {0.01, 10}, "time constant for making up small position errors by running slightly faster or slower");
  r.number("integralSeconds", c.integralSeconds, {0, 60}, "time constant of the learnt rate bias: a persistent gap between the packets' tempo and "
          "the rate their positions advance at (a tempo that lags an accelerando) is integrated away "
          "instead of leaving `(rate - tempo) × correctionSeconds` of constant lag; `4 × "
          "correctionSeconds` is critically damped, 0 turns it off");
  r.number("maxBiasRatio", c.maxBiasRatio, {0, 1}, "the learnt bias stays within this fraction of the tempo");
  r.number("integralAfterSeconds", c.integralAfterSeconds, {0, 60}, "the bias learns only from this far into a tracker session (the first seconds' errors are "
          "the clock settling and lock-on, not a tempo's)");
  r.number("resyncSeconds", c.resyncSeconds, {0.05, 30}, "errors larger than this jump (all notes released, then playing resumes there)");
  r.number("holdSeconds", c.holdSeconds, {0, 60}, "keep playing at the last tempo this long when the tracker is lost or packets stop");
  r.number("maxRateRatio", c.maxRateRatio, {1, 8}, "a correction never runs faster than this times the tempo");
  r.number("relockAfterSeconds", c.relockAfterSeconds, {0.02, 10}, "no packet for this long (live time), or the tracker back from lost, counts as an outage");
  r.number("relockToleranceSeconds", c.relockToleranceSeconds, {0, 1}, "after an outage, the first packet closes a larger error at once (re-lock) instead of over "
          "`correctionSeconds`");
}

void readConfig(duet::config::Reader& r, FollowerConfig& c) {
  fields(r, c);
  r.finish();
}

void PositionFollower::onPacket(const protocol::v1::Position& p) noexcept {
  if (m_have && std::memcmp(p.session.data(), m_last.session.data(), m_last.session.size()) == 0 &&
      p.seq <= m_last.seq)
    return;  // older than what we have
  const bool sameSession = m_have && std::memcmp(p.session.data(), m_last.session.data(), m_last.session.size()) == 0;
  // Lost for a while (as long as an outage): the position may be off, re-lock. One lost packet
  // between tracking ones (a flicker, or a forged packet) is not worth a jump.
  if (p.state == TrackerState::kLost && (!sameSession || m_last.state != TrackerState::kLost)) m_lostSinceLive = p.liveS;
  if (sameSession && p.state == TrackerState::kTracking &&
      (p.liveS - m_last.liveS > m_cfg.relockAfterSeconds ||
       (m_last.state == TrackerState::kLost && p.liveS - m_lostSinceLive >= m_cfg.relockAfterSeconds)))
    m_relock = true;
  if (!sameSession) {
    m_tracked = false;
    m_bias = 0;  // what the old tracker's tempo lacked says nothing of the new one's
    m_sessionLive = p.liveS;
  }
  m_last = p;
  m_have = true;
  if (p.state == TrackerState::kTracking) {
    m_lastTrackingLive = p.liveS;
    m_tracked = true;
  }
}

PositionFollower::Output PositionFollower::at(double t) noexcept {
  const Output o = evaluate(t);
  m_tempo = o.tempoRatio;
  m_playing = o.playing;
  return o;
}

PositionFollower::Output PositionFollower::evaluate(double t) noexcept {
  Output o;
  if (!m_have) return o;
  // Waiting, or "lost" before the session ever tracked (no real tracker says that): hold.
  if (m_last.state == TrackerState::kWaiting || (m_last.state == TrackerState::kLost && !m_tracked)) {
    o.refS = m_started ? m_out : m_last.refS;
    m_outLive = t;
    m_bias = 0;
    return o;
  }
  // Lost, or no packet for a while: carry on at the last tempo for holdSeconds.
  const double sinceTracking = t - m_lastTrackingLive;
  if (sinceTracking > m_cfg.holdSeconds) {
    o.refS = m_out;
    m_outLive = t;
    m_bias = 0;
    return o;
  }
  const double tempo = std::max(0.0, m_last.tempoRatio);
  const double target = m_last.refS + tempo * (t - m_last.liveS);
  if (!m_started) {
    m_started = true;
    m_bias = 0;
    m_out = target;
    m_outLive = t;
    o.jumped = true;
  } else {
    const double dt = std::max(0.0, t - m_outLive);
    const double predicted = m_out + tempo * dt;
    const double err = target - predicted;
    if (std::abs(err) > m_cfg.resyncSeconds) {
      m_out = target;
      o.jumped = true;
      m_bias = 0;
      ++m_resyncs;
    } else if (m_relock && std::abs(err) > m_cfg.relockToleranceSeconds) {
      // Behind: move there, the player plays through what lies between (no note cut); ahead:
      // a seek back (the only way not to stay ahead of the piano).
      o.jumped = target < m_out;
      m_out = target;
      m_bias = 0;
      ++m_relocks;
    } else {
      // The bias learns once the session has settled (its clock offset and lock-on dominate the
      // first seconds' errors, and are not a tempo's).
      if (m_cfg.integralSeconds > 0 && t - m_sessionLive >= m_cfg.integralAfterSeconds) {
        const double limit = m_cfg.maxBiasRatio * std::max(tempo, 0.05);
        m_bias = std::clamp(m_bias + err * dt / (m_cfg.correctionSeconds * m_cfg.integralSeconds), -limit, limit);
      }
      const double rate = std::clamp(tempo + m_bias + err / m_cfg.correctionSeconds, 0.0,
                                     std::max(tempo, 0.05) * m_cfg.maxRateRatio);
      m_out += rate * dt;
    }
    m_outLive = t;
  }
  m_relock = false;
  o.playing = true;
  o.refS = m_out;
  o.tempoRatio = tempo;
  return o;
}

}  // namespace animator
