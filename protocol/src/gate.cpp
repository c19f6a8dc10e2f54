#include "protocol/v1/gate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace protocol::v1 {
namespace {
bool sameSession(const Position& a, const Position& b) {
  return std::memcmp(a.session.data(), b.session.data(), kSessionIdLength) == 0;
}
constexpr double kTempoFloor = 0.1;         // tempi below this count as this in the tempo rule
constexpr double kCandidateExpiryS = 1.0;   // a candidate with no agreeing packet for this long is dropped
}  // namespace

std::string_view toString(Rule r) {
  switch (r) {
    case Rule::kNone: return "none";
    case Rule::kLiveAhead: return "live_ahead";
    case Rule::kLiveBehind: return "live_behind";
    case Rule::kTimeBack: return "time_back";
    case Rule::kSeqJump: return "seq_jump";
    case Rule::kPositionJump: return "position_jump";
    case Rule::kTempoJump: return "tempo_jump";
    case Rule::kStateOrder: return "state_order";
    case Rule::kSessionUnconfirmed: return "session_unconfirmed";
    case Rule::kLiveAbsurd: return "live_absurd";
    case Rule::kCount: break;
  }
  return "?";
}

namespace {
// Every key once: name, field, allowed range (readConfig and validate share it).
struct NumberKey {
  const char* name;
  double GateConfig::*field;
  double lo, hi;
  const char* doc;
};
constexpr NumberKey kNumbers[] = {
    {"liveAheadSeconds", &GateConfig::liveAheadSeconds, 0.005, 10, "a packet whose live time is further ahead of the receive clock's (arrival − fastest "
     "offset) is `implausible` (`live_ahead`)"},
    {"liveBehindSeconds", &GateConfig::liveBehindSeconds, 0.05, 60, "... or further behind it (`live_behind`)"},
    {"maxPacketsPerSecond", &GateConfig::maxPacketsPerSecond, 1, 100000, "`seq` may run ahead of the last accepted one by this per second of receive time since it "
     "..."},
    {"seqSlack", &GateConfig::seqSlack, 0, 100000, "... plus this many; further is a `seq_jump`"},
    {"positionJumpSeconds", &GateConfig::positionJumpSeconds, 0.05, 1e6, "while tracking, a position further than this (+ half the live time since the last packet) "
     "from the last one extrapolated at its tempo is a `position_jump`; keep it below "
     "`follower.resyncSeconds`, so a packet that passes never makes the violin seek"},
    {"tempoStepRatio", &GateConfig::tempoStepRatio, 1.01, 1000, "a tempo that changes by more than this factor from one packet to the next (within 1 s) is "
     "a `tempo_jump`"},
    {"confirmSeconds", &GateConfig::confirmSeconds, 0, 10, "... spanning at least this much receive time"},
    {"sessionSilenceSeconds", &GateConfig::sessionSilenceSeconds, 0, 60, "a new session is followed at once when the current one has sent nothing for this long (a "
     "tracker that restarted)"},
    {"maxLiveSeconds", &GateConfig::maxLiveSeconds, 3600, 1e15, "a live time beyond this (31 years: no input stream runs that long) is `live_absurd`, even "
     "in the first packet of a session"},
};
constexpr int kConfirmPacketsMax = 100;
}  // namespace

std::vector<std::string> validate(const GateConfig& c) {
  std::vector<std::string> e;
  auto check = [&](const char* name, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi))
      e.push_back(std::string("gate.") + name + " = " + std::to_string(v) + ": must be in [" + std::to_string(lo) +
                  ", " + std::to_string(hi) + "]");
  };
  for (const auto& k : kNumbers) check(k.name, c.*k.field, k.lo, k.hi);
  check("confirmPackets", c.confirmPackets, 1, kConfirmPacketsMax);
  return e;
}

void fields(duet::config::Visitor& r, GateConfig& c) {
  for (const auto& k : kNumbers) r.number(k.name, c.*k.field, {k.lo, k.hi}, k.doc);
  r.integer("confirmPackets", c.confirmPackets, 1, kConfirmPacketsMax, "a change of the stream (a jump, a new session) is followed once this many consecutive "
          "packets agree with it and none with the old stream ...");
}

void readConfig(duet::config::Reader& r, GateConfig& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const GateConfig& c) { return duet::config::write(c); }

double Gate::offsetOf(const Position& p, double arrival) noexcept {
  const double latency = p.latencyS > 0 && p.latencyS <= kMaxBelievedLatencyS ? p.latencyS : 0.0;
  return arrival - (p.liveS + latency);
}

std::uint64_t Gate::implausible() const {
  std::uint64_t n = 0;
  for (auto v : m_implausible) n += v;
  return n;
}

Rule Gate::judge(const Track& t, const Position& p, double arrival) const noexcept {
  const Position& last = t.last;
  // Live time against the receive clock (in double: 1e308 stays finite, comparisons hold).
  const double ahead = t.clock.value() - offsetOf(p, arrival);
  if (ahead > m_cfg.liveAheadSeconds) return Rule::kLiveAhead;
  if (-ahead > m_cfg.liveBehindSeconds) return Rule::kLiveBehind;
  // Back in live time: by more than a packet accepted as ahead could have been (so one such
  // forged packet does not make the real ones that follow it look wrong).
  if (p.liveS + m_cfg.liveAheadSeconds < last.liveS) return Rule::kTimeBack;
  const double gap = static_cast<double>(p.seq - last.seq);
  const double allowed = m_cfg.seqSlack + m_cfg.maxPacketsPerSecond * std::max(0.0, arrival - t.lastArrival);
  if (gap > allowed) return Rule::kSeqJump;
  using S = TrackerState;
  // The tracker goes waiting -> tracking <-> lost: never back to waiting, never lost before it
  // has tracked.
  if ((last.state != S::kWaiting && p.state == S::kWaiting) || (last.state == S::kWaiting && p.state == S::kLost))
    return Rule::kStateOrder;
  const double dt = std::max(0.0, p.liveS - last.liveS);
  if (last.state != S::kWaiting && p.state != S::kWaiting) {
    const double predicted = last.refS + last.tempoRatio * dt;
    if (std::abs(p.refS - predicted) > m_cfg.positionJumpSeconds + 0.5 * dt) return Rule::kPositionJump;
  }
  if (last.state == S::kTracking && p.state == S::kTracking && dt <= 1.0) {
    const double ratio = std::max(p.tempoRatio, kTempoFloor) / std::max(last.tempoRatio, kTempoFloor);
    if (ratio > m_cfg.tempoStepRatio || ratio * m_cfg.tempoStepRatio < 1.0) return Rule::kTempoJump;
  }
  return Rule::kNone;
}

void Gate::startTrack(Track& t, const Position& p, double arrival) noexcept {
  t.valid = true;
  t.last = p;
  t.firstArrival = t.lastArrival = arrival;
  t.packets = 1;
  t.clock.reset();
  t.clock.add(offsetOf(p, arrival));
}

void Gate::extend(Track& t, const Position& p, double arrival) noexcept {
  t.last = p;
  t.lastArrival = arrival;
  ++t.packets;
  t.clock.add(offsetOf(p, arrival));
}

void Gate::leave(const Track& t) noexcept {
  for (std::size_t i = 0; i < m_leftCount; ++i)
    if (std::memcmp(m_left[i].id.data(), t.last.session.data(), kSessionIdLength) == 0) {
      m_left[i].lastSeq = std::max(m_left[i].lastSeq, t.last.seq);
      return;
    }
  m_left[m_nextLeft % m_left.size()] = LeftSession{t.last.session, t.last.seq};
  ++m_nextLeft;
  m_leftCount = std::min(m_left.size(), m_leftCount + 1);
}

const Gate::LeftSession* Gate::left(const SessionId& id) const noexcept {
  for (std::size_t i = 0; i < m_leftCount; ++i)
    if (std::memcmp(m_left[i].id.data(), id.data(), kSessionIdLength) == 0) return &m_left[i];
  return nullptr;
}

Gate::Judgement Gate::reject(Rule r) noexcept {
  ++m_implausible[static_cast<std::size_t>(r)];
  return Judgement{Verdict::kImplausible, r, false, false};
}

Gate::Judgement Gate::candidate(const Position& p, double arrival, Rule why) noexcept {
  Track& c = m_candidate;
  const bool continues = c.valid && sameSession(c.last, p) && arrival - c.lastArrival <= kCandidateExpiryS;
  if (continues && p.seq <= c.last.seq) {  // a duplicate or a late packet of the candidate: no news
    ++(p.seq == c.last.seq ? m_duplicates : m_stale);
    return Judgement{p.seq == c.last.seq ? Verdict::kDuplicate : Verdict::kStale, Rule::kNone, false, false};
  }
  if (continues && judge(c, p, arrival) == Rule::kNone) extend(c, p, arrival);
  else startTrack(c, p, arrival);
  if (c.packets < m_cfg.confirmPackets || arrival - c.firstArrival < m_cfg.confirmSeconds) return reject(why);
  // Confirmed: the candidate becomes the track.
  const bool newSession = !sameSession(m_track.last, c.last);
  if (newSession) {
    leave(m_track);
    ++m_sessionChanges;
  } else {
    ++m_jumpsFollowed;
  }
  m_track = m_candidate;
  m_candidate.valid = false;
  return Judgement{Verdict::kAccept, Rule::kNone, newSession, !newSession};
}

Gate::Judgement Gate::observe(const Position& p, double arrival) noexcept {
  if (p.liveS > m_cfg.maxLiveSeconds) return reject(Rule::kLiveAbsurd);
  if (!m_track.valid) {
    startTrack(m_track, p, arrival);
    return Judgement{};
  }
  if (sameSession(m_track.last, p)) {
    if (p.seq == m_track.last.seq) {
      ++m_duplicates;
      return Judgement{Verdict::kDuplicate, Rule::kNone, false, false};
    }
    if (p.seq < m_track.last.seq) {
      ++m_stale;
      return Judgement{Verdict::kStale, Rule::kNone, false, false};
    }
    const Rule r = judge(m_track, p, arrival);
    if (r != Rule::kNone) return candidate(p, arrival, r);
    m_lost += p.seq - m_track.last.seq - 1;
    extend(m_track, p, arrival);
    m_candidate.valid = false;  // the stream goes on as it was: whatever contradicted it was not it
    return Judgement{};
  }
  // Another session. Old packets of a session left behind (late, or replayed) are stale.
  if (const LeftSession* l = left(p.session); l && p.seq <= l->lastSeq) {
    ++m_stale;
    return Judgement{Verdict::kStale, Rule::kNone, false, false};
  }
  if (arrival - m_track.lastArrival >= m_cfg.sessionSilenceSeconds) {  // the tracker restarted
    leave(m_track);
    ++m_sessionChanges;
    startTrack(m_track, p, arrival);
    m_candidate.valid = false;
    return Judgement{Verdict::kAccept, Rule::kNone, true, false};
  }
  return candidate(p, arrival, Rule::kSessionUnconfirmed);
}

}  // namespace protocol::v1
