#include "tracker/symbolic.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include "common/error.hpp"

namespace tracker {

void fields(duet::config::Visitor& r, SymbolicConfig& c) {
  r.number("chordSeconds", c.chordSeconds, {0, 0.5}, "reference notes whose onsets are within this of an event's first note form one event (a chord)");
  r.integer("window", c.window, 1, 64, "a note may advance the path by at most this many events (the ones passed are missed notes)");
  r.number("missCost", c.missCost, {0, 10}, "cost of each reference note passed without being played");
  r.number("wrongCost", c.wrongCost, {0, 10}, "cost of a note in place of the next event's that is none of its notes");
  r.number("extraCost", c.extraCost, {0, 10}, "cost of a note that is no event's (an ornament, a repeated or wrong note): the path stays");
  r.number("orderSeconds", c.orderSeconds, {0, 5}, "a note of the event before the path's within this of the path's entry (played out of order, or late) ...");
  r.number("orderCost", c.orderCost, {0, 10}, "... has its miss refunded, less this");
  r.number("lateSeconds", c.lateSeconds, {0, 5}, "a chord's note this long after the chord's first note starts to cost ...");
  r.number("latePerSecond", c.latePerSecond, {0, 100}, "... this much per second later, up to `extraCost`");
  r.number("timingWeight", c.timingWeight, {0, 10}, "an advance's timing cost: weight x min(cap, |reference time covered - tempo x live time| / "
           "(floor + share x the larger of the two))");
  r.number("timingFloorSeconds", c.timingFloorSeconds, {0.001, 10}, "the timing cost's floor (above)");
  r.number("timingShare", c.timingShare, {0.01, 10}, "the timing cost's share of the interval (above)");
  r.number("timingCap", c.timingCap, {0, 100}, "the timing cost's cap (above)");
  r.number("tempoGain", c.tempoGain, {0, 1}, "a path's own tempo moves this share toward each advance's (log domain)");
  r.number("jumpCost", c.jumpCost, {0, 100}, "cost of starting a path anywhere else at a note of it (a restart, a skip, a cut)");
  r.number("jumpPerSecond", c.jumpPerSecond, {0, 10}, "... plus this per second of distance from the chosen place ...");
  r.number("jumpMaxExtra", c.jumpMaxExtra, {0, 100}, "... up to this much more");
  r.number("farSeconds", c.farSeconds, {0, 600}, "the best event farther than this from the chosen path is a jump ...");
  r.number("switchMargin", c.switchMargin, {0, 100}, "... and takes over when cheaper than the chosen path by this ...");
  r.integer("switchHoldNotes", c.switchHoldNotes, 1, 100, "... for this many notes in a row");
  r.number("switchHoldSeconds", c.switchHoldSeconds, {0, 60}, "... and for this long");
  r.integer("troubleNotes", c.troubleNotes, 1, 256, "a path's own-note rate: the share of about this many recent notes that were its own ...");
  r.number("troubleShare", c.troubleShare, {0, 1}, "... and a far place takes over only from a path whose rate is below this");
  r.number("troubleDiscount", c.troubleDiscount, {0, 100}, "a path in trouble also gives way to a far place that is at most this less "
           "`switchMargin` dearer ...");
  r.integer("troubleRunNotes", c.troubleRunNotes, 1, 256, "... and whose last this many notes were all its own");
  r.number("tempoWindowSeconds", c.tempoWindowSeconds, {0.2, 60}, "the tempo: a line through the chosen path's events over this much live time");
  r.number("minTempo", c.minTempo, {0.05, 1}, "bounds of the tempo (reference seconds per live second)");
  r.number("maxTempo", c.maxTempo, {1, 10}, "bounds of the tempo (reference seconds per live second)");
  r.number("memberSeconds", c.memberSeconds, {0, 60}, "a note of the chosen event places the position at most this past the event "
           "(from its entry at the tempo otherwise: the entry may have been an early note)");
  r.number("aheadSeconds", c.aheadSeconds, {0, 60}, "between notes the position runs on at the tempo, at most this past the next event not yet played");
  r.integer("confidenceNotes", c.confidenceNotes, 1, 256, "the confidence: the share of the last this many notes that were the chosen path's own");
  r.number("lostShare", c.lostShare, {0, 1}, "below this confidence the state is lost (the position runs on at the tempo)");
  r.number("cueSpreadSeconds", c.cueSpreadSeconds, {0, 30}, "an operator's cue opens the events this far after the cued place");
}

namespace {
constexpr double kCued = -2.0;   // entered: a virtual start (state 0, or a cue), nothing played there
constexpr double kUnseen = -1.0;  // entered: never reached
constexpr int kMaxChord = 64;
constexpr double kSeedSlack = 0.5;  // see the pruning in noteOn()

void sortNotes(std::vector<duet::midi::Note>& n) {
  std::sort(n.begin(), n.end(), [](const auto& a, const auto& b) {
    return a.onSeconds != b.onSeconds ? a.onSeconds < b.onSeconds : a.pitch < b.pitch;
  });
}
}  // namespace

SymbolicPiece SymbolicPiece::load(const duet::bundle::Bundle& b) {
  const auto& m = b.manifest();
  const auto midi = duet::midi::read(b.file(m.midi));
  SymbolicPiece p;
  p.tempo = midi.tempo;
  p.rehearsalToReference = b.rehearsalToReference();
  const int v = m.roles.violinTrack;
  for (int t : m.roles.pianoTracks)
    if (t >= 0 && t < static_cast<int>(midi.tracks.size()) && t != v) {
      const auto& n = midi.tracks[static_cast<std::size_t>(t)].notes;
      p.piano.insert(p.piano.end(), n.begin(), n.end());
    }
  sortNotes(p.piano);
  if (p.piano.empty()) throw duet::Error(b.file(m.midi).string() + ": the piano part has no notes to follow");
  return p;
}

SymbolicPiece SymbolicPiece::fromMidi(const duet::midi::File& f) {
  SymbolicPiece p;
  p.tempo = f.tempo;
  for (const auto& t : f.tracks)
    if (!t.playsDrums()) p.piano.insert(p.piano.end(), t.notes.begin(), t.notes.end());
  sortNotes(p.piano);
  return p;
}

SymbolicTracker::SymbolicTracker(const SymbolicConfig& cfg, const SymbolicPiece& piece)
    : m_cfg(cfg), m_tempoMap(piece.tempo), m_rehearsal(piece.rehearsalToReference) {
  auto notes = piece.piano;
  sortNotes(notes);
  if (notes.empty()) throw duet::Error("the reference has no piano notes to follow");
  for (const auto& n : notes) {
    const bool join = !m_time.empty() && n.onSeconds - m_time.back() <= m_cfg.chordSeconds && m_count.back() < kMaxChord;
    if (!join) {
      m_time.push_back(n.onSeconds);
      m_first.push_back(static_cast<int>(m_pitch.size()));
      m_count.push_back(0);
    }
    m_pitch.push_back(n.pitch);
    ++m_count.back();
  }
  const std::size_t states = m_time.size() + 1;
  m_before.assign(states, 0);
  for (std::size_t s = 2; s < states; ++s) m_before[s] = m_before[s - 1] + m_count[s - 2];
  for (std::size_t s = 1; s < states; ++s) {
    std::uint64_t seen[2] = {0, 0};
    for (int i = 0; i < m_count[s - 1]; ++i) {
      const int p = m_pitch[static_cast<std::size_t>(m_first[s - 1] + i)] & 127;
      if (!(seen[p >> 6] & (std::uint64_t(1) << (p & 63)))) m_byPitch[static_cast<std::size_t>(p)].push_back(static_cast<int>(s));
      seen[p >> 6] |= std::uint64_t(1) << (p & 63);
    }
  }
  m_cap = 4.0 * (m_cfg.jumpCost + m_cfg.jumpMaxExtra + m_cfg.extraCost + m_cfg.wrongCost) + 1.0;
  m_prune = m_cfg.jumpCost + m_cfg.jumpMaxExtra + std::max(m_cfg.extraCost, m_cfg.wrongCost);
  m_cost.assign(states, m_cap);
  m_mask.assign(states, 0);
  m_prev.assign(states, ~std::uint64_t(0));
  m_nextPrev.assign(states, ~std::uint64_t(0));
  m_entered.assign(states, kUnseen);
  m_heard.assign(states, kUnseen);
  m_nextHeard.assign(states, kUnseen);
  m_tempo.assign(states, 1.0);
  m_own.assign(states, 0);
  m_rate.assign(states, 1.0f);
  m_nextRate.assign(states, 1.0f);
  m_run.assign(states, 0);
  m_nextRun.assign(states, 0);
  m_nextCost.assign(states, m_cap);
  m_nextMask.assign(states, 0);
  m_nextEntered.assign(states, kUnseen);
  m_nextTempo.assign(states, 1.0);
  m_nextInst.assign(states, 0.0);
  m_nextOwn.assign(states, 0);
  m_stamp.assign(states, 0);
  m_active.reserve(states);
  m_nextActive.reserve(states);
  m_touched.reserve(states);
  m_cost[0] = 0;
  m_entered[0] = kCued;
  m_active.push_back(0);
  const std::size_t line = static_cast<std::size_t>(std::ceil(m_cfg.tempoWindowSeconds * 64)) + 8;
  m_lineT.assign(line, 0);
  m_lineR.assign(line, 0);
  m_ownRing.assign(static_cast<std::size_t>(std::max(1, m_cfg.confidenceNotes)), 0);
  m_est.state = State::kWaiting;
  m_est.refS = m_time.front();
  m_est.rehearsalS = m_rehearsal.empty() ? m_est.refS : m_rehearsal.inverse(m_est.refS);
}

double SymbolicTracker::stateTime(int s) const noexcept {
  return m_time[static_cast<std::size_t>(std::max(1, s) - 1)];
}

int SymbolicTracker::member(int s, int pitch, std::uint64_t mask) const noexcept {
  const auto e = static_cast<std::size_t>(s - 1);
  const int n = std::min(m_count[e], kMaxChord);
  const std::uint8_t* p = m_pitch.data() + m_first[e];
  for (int i = 0; i < n; ++i)
    if (p[i] == pitch && !(mask & (std::uint64_t(1) << i))) return i;
  return -1;
}

double SymbolicTracker::timing(int from, int to, double t) const noexcept {
  const double entered = m_entered[static_cast<std::size_t>(from)];
  if (entered < 0) return 0.0;  // a virtual start: no time to compare with
  const double covered = stateTime(to) - stateTime(from);
  const double expected = m_tempo[static_cast<std::size_t>(from)] * (t - entered);
  const double d = std::abs(covered - expected);
  const double x = d / (m_cfg.timingFloorSeconds + m_cfg.timingShare * std::max(covered, expected));
  return m_cfg.timingWeight * std::min(m_cfg.timingCap, x);
}

void SymbolicTracker::noteOn(double liveS, int pitch, int velocity) noexcept {
  const double t = std::max(liveS, m_lastLive);
  m_lastLive = t;
  m_lastNote = t;
  m_velocity = std::clamp(velocity, 1, 127);
  ++m_notes;
  pitch = std::clamp(pitch, 0, 127);
  const int states = static_cast<int>(m_cost.size());
  const int window = std::max(1, m_cfg.window);
  ++m_round;
  m_touched.clear();
  auto touch = [&](int s) {
    if (m_stamp[static_cast<std::size_t>(s)] == m_round) return;
    m_stamp[static_cast<std::size_t>(s)] = m_round;
    m_nextCost[static_cast<std::size_t>(s)] = m_cap;
    m_touched.push_back(s);
  };
  const double a = 1.0 / std::max(1, m_cfg.troubleNotes);
  int from = 0;  // the state an offer extends (its own-note rate carries on)
  bool seeding = false;  // the offers are jumps: a new path's run of own notes starts
  auto offer = [&](int s, double cost, std::uint64_t mask, std::uint64_t prev, double entered, double heard, double tempo,
                   bool own, double inst = 0.0) {
    const auto i = static_cast<std::size_t>(s);
    touch(s);
    // Ties go to the later entry: two paths that meet here, the one that arrived now is the news.
    if (cost < m_nextCost[i] - 1e-9 || (cost <= m_nextCost[i] + 1e-9 && entered > m_nextEntered[i])) {
      m_nextCost[i] = cost;
      m_nextMask[i] = mask;
      m_nextPrev[i] = prev;
      m_nextEntered[i] = entered;
      m_nextHeard[i] = heard;
      m_nextTempo[i] = tempo;
      m_nextInst[i] = inst;
      m_nextOwn[i] = own ? 1 : 0;
      m_nextRate[i] = static_cast<float>((1 - a) * m_rate[static_cast<std::size_t>(from)] + (own ? a : 0.0));
      m_nextRun[i] = seeding ? 1 : own ? std::min<std::uint32_t>(m_run[static_cast<std::size_t>(from)] + 1, 1u << 30) : 0;
    }
  };
  const double nowTempo = outputTempo();
  for (int k : m_active) {
    const auto ki = static_cast<std::size_t>(k);
    const double ck = m_cost[ki];
    from = k;
    // Stay: a free note of this chord, or an extra note.
    offer(k, ck + m_cfg.extraCost, m_mask[ki], m_prev[ki], m_entered[ki], m_heard[ki], m_tempo[ki], false);
    if (k >= 1) {
      const int mi = member(k, pitch, m_mask[ki]);
      if (mi >= 0) {
        if (m_entered[ki] == kCued) {
          offer(k, ck, std::uint64_t(1) << mi, m_prev[ki], t, t, m_tempo[ki], true);
        } else if (m_entered[ki] >= 0) {
          const double late = std::max(0.0, t - m_entered[ki] - m_cfg.lateSeconds) * m_cfg.latePerSecond;
          offer(k, ck + std::min(late, m_cfg.extraCost), m_mask[ki] | (std::uint64_t(1) << mi), m_prev[ki], m_entered[ki], t,
                m_tempo[ki], true);
        }
      }
      // A note of the event before, out of order or late: its miss is refunded.
      if (k >= 2 && m_entered[ki] >= 0 && t - m_entered[ki] <= m_cfg.orderSeconds) {
        const int pi = member(k - 1, pitch, m_prev[ki]);
        if (pi >= 0)
          offer(k, ck - m_cfg.missCost + m_cfg.orderCost, m_mask[ki], m_prev[ki] | (std::uint64_t(1) << pi), m_entered[ki],
                m_heard[ki], m_tempo[ki], true);
      }
    }
    if (m_entered[ki] == kUnseen) continue;
    // Advance to one of the next `window` events.
    const bool virtualStart = m_entered[ki] < 0;
    const int missedHere = virtualStart || k == 0 ? 0 : m_count[ki - 1] - std::popcount(m_mask[ki]);
    const int beforeNext = virtualStart ? m_before[ki] : (k + 1 < states ? m_before[ki + 1] : m_before[ki]);
    for (int s = k + 1; s < std::min(states, k + window + 1); ++s) {
      const int mi = member(s, pitch, 0);
      const int missed = missedHere + m_before[static_cast<std::size_t>(s)] - beforeNext;
      const double c = ck + m_cfg.missCost * missed + (mi >= 0 ? 0.0 : m_cfg.wrongCost) + timing(k, s, t);
      if (c >= m_cap) continue;
      // The path's tempo moves toward this advance's: computed once per state after the loop.
      double inst = 0;
      if (!virtualStart) {
        const double dT = t - m_entered[ki], dR = stateTime(s) - stateTime(k);
        if (dT > 0.06 && dR > 0.03) inst = std::clamp(dR / dT, m_cfg.minTempo, m_cfg.maxTempo);
      }
      const double tempo = k == 0 ? nowTempo : m_tempo[ki];
      // The event before the new one: what of it was charged as missed may still come.
      const std::uint64_t prev = s == k + 1 && !virtualStart ? m_mask[ki] : 0;
      offer(s, c, mi >= 0 ? (std::uint64_t(1) << mi) : 0, prev, t, t, tempo, mi >= 0, inst);
    }
  }
  // Jump: from the best path anywhere to any event this note belongs to.
  const double here = stateTime(m_chosen);
  from = m_chosen;  // a jump starts with the chosen path's record
  seeding = true;
  for (int s : m_byPitch[static_cast<std::size_t>(pitch)]) {
    const int mi = member(s, pitch, 0);
    const double extra = std::min(m_cfg.jumpMaxExtra, m_cfg.jumpPerSecond * std::abs(stateTime(s) - here));
    offer(s, m_cfg.jumpCost + extra, std::uint64_t(1) << mi, ~std::uint64_t(0), t, t, nowTempo, true);
  }
  // Normalise (the best costs 0), keep what can still matter, and forget the rest.
  double best = m_cap;
  for (int s : m_touched) best = std::min(best, m_nextCost[static_cast<std::size_t>(s)]);
  for (int s : m_active) m_cost[static_cast<std::size_t>(s)] = m_cap;
  m_nextActive.clear();
  for (int s : m_touched) {
    const auto i = static_cast<std::size_t>(s);
    const double c = m_nextCost[i] - best;
    // A path costlier than a fresh jump to its place (and a little slack) can only lose to one:
    // a seed that did not match the next notes goes, and the paths alive stay few.
    const double fresh = m_cfg.jumpCost + std::min(m_cfg.jumpMaxExtra, m_cfg.jumpPerSecond * std::abs(stateTime(s) - here));
    if (c >= std::min(m_prune, fresh + kSeedSlack)) {
      m_cost[i] = m_cap;
      continue;
    }
    m_cost[i] = c;
    m_mask[i] = m_nextMask[i];
    m_prev[i] = m_nextPrev[i];
    m_entered[i] = m_nextEntered[i];
    m_heard[i] = m_nextHeard[i];
    double tempo = m_nextTempo[i];
    if (m_nextInst[i] > 0) tempo *= std::pow(m_nextInst[i] / tempo, m_cfg.tempoGain);
    m_tempo[i] = std::clamp(tempo, m_cfg.minTempo, m_cfg.maxTempo);
    m_own[i] = m_nextOwn[i];
    m_rate[i] = m_nextRate[i];
    m_run[i] = m_nextRun[i];
    m_nextActive.push_back(s);
  }
  std::swap(m_active, m_nextActive);
  decide();
  // The confidence: whether this note was the chosen path's own.
  const auto c = static_cast<std::size_t>(m_chosen);
  m_ownRing[m_ownHead] = m_chosen > 0 ? m_own[c] : 0;
  m_ownHead = (m_ownHead + 1) % m_ownRing.size();
  m_ownCount = std::min(m_ownCount + 1, m_ownRing.size());
  // The tempo line: the chosen path's events as it enters them.
  if (m_chosen > 0 && m_entered[c] >= 0 && (m_chosen != m_lineState || m_entered[c] != m_lastEntered)) {
    m_lineState = m_chosen;
    m_lastEntered = m_entered[c];
    m_lineT[m_lineHead] = m_entered[c];
    m_lineR[m_lineHead] = stateTime(m_chosen);
    m_lineHead = (m_lineHead + 1) % m_lineT.size();
    m_lineCount = std::min(m_lineCount + 1, m_lineT.size());
  }
}

void SymbolicTracker::decide() noexcept {
  const int states = static_cast<int>(m_cost.size());
  int best = m_active.empty() ? m_chosen : m_active.front();
  for (int s : m_active)
    if (m_cost[static_cast<std::size_t>(s)] < m_cost[static_cast<std::size_t>(best)]) best = s;
  // The chosen path's own continuation: the best state from it to a window ahead.
  int local = m_chosen;
  for (int s = m_chosen; s < std::min(states, m_chosen + std::max(1, m_cfg.window) + 1); ++s)
    if (m_cost[static_cast<std::size_t>(s)] < m_cost[static_cast<std::size_t>(local)]) local = s;
  auto isNear = [&](int s) {
    return (s >= m_chosen && s <= m_chosen + m_cfg.window) || std::abs(stateTime(s) - stateTime(local)) <= m_cfg.farSeconds;
  };
  const bool trouble = m_chosen == 0 || m_rate[static_cast<std::size_t>(local)] < m_cfg.troubleShare;
  int target = best;
  double margin = m_cfg.switchMargin;
  if (isNear(best)) {
    // The best place is the chosen path's own. But a path in trouble (its recent notes were not
    // its own: a restart, a skip) gives way to a far place that has played its last notes in a
    // row and is nearly as cheap: the far place's entry, paid at once, need not be earned back.
    // Not when a place near the chosen one has played as many notes in a row: the same music
    // nearby is the likelier (a look-alike passage far away is not a restart).
    target = -1;
    if (trouble && m_chosen > 0 && m_cfg.troubleDiscount > 0) {
      std::uint32_t nearRun = 0;
      for (int s : m_active) {
        const auto i = static_cast<std::size_t>(s);
        if (isNear(s))
          nearRun = std::max(nearRun, m_run[i]);
        else if (m_run[i] >= static_cast<std::uint32_t>(m_cfg.troubleRunNotes) &&
                 (target < 0 || m_cost[i] < m_cost[static_cast<std::size_t>(target)]))
          target = s;
      }
      if (target >= 0 && nearRun >= m_run[static_cast<std::size_t>(target)]) target = -1;
      margin -= m_cfg.troubleDiscount;
    }
    if (target < 0) {
      m_chosen = best;
      m_challengeNotes = 0;
      return;
    }
  }
  // A far place takes over only from a path in trouble: one whose recent notes were not its own
  // (a restart, a skip). Look-alike music elsewhere, fitting the timing a little better, does not.
  if (trouble && m_cost[static_cast<std::size_t>(local)] - m_cost[static_cast<std::size_t>(target)] >= margin) {
    const bool same = m_challenger > 0 && std::abs(stateTime(m_challenger) - stateTime(target)) <= m_cfg.farSeconds;
    m_challengeNotes = same ? m_challengeNotes + 1 : 1;
    if (!same) m_challengeSince = m_lastLive;
    m_challenger = target;
    if (m_challengeNotes >= m_cfg.switchHoldNotes && m_lastLive - m_challengeSince >= m_cfg.switchHoldSeconds) {
      m_chosen = target;
      m_challengeNotes = 0;
      m_challenger = -1;
      m_lineCount = 0;  // a new place: its tempo line starts afresh
      return;
    }
  } else {
    m_challengeNotes = 0;
  }
  m_chosen = isNear(best) ? best : local;
}

double SymbolicTracker::outputTempo() const noexcept {
  const double path = m_chosen > 0 ? m_tempo[static_cast<std::size_t>(m_chosen)] : 1.0;
  if (m_lineCount < 3) return path;
  const std::size_t n = m_lineT.size();
  const double newest = m_lineT[(m_lineHead + n - 1) % n];
  double sw = 0, st = 0, sr = 0;
  std::size_t used = 0;
  double oldest = newest;
  for (std::size_t i = 0; i < m_lineCount; ++i) {
    const std::size_t at = (m_lineHead + n - 1 - i) % n;
    if (newest - m_lineT[at] > m_cfg.tempoWindowSeconds) break;
    sw += 1;
    st += m_lineT[at];
    sr += m_lineR[at];
    oldest = m_lineT[at];
    ++used;
  }
  if (used < 3 || newest - oldest < 0.4) return path;
  const double mt = st / sw, mr = sr / sw;
  double stt = 0, str = 0;
  for (std::size_t i = 0; i < used; ++i) {
    const std::size_t at = (m_lineHead + n - 1 - i) % n;
    stt += (m_lineT[at] - mt) * (m_lineT[at] - mt);
    str += (m_lineT[at] - mt) * (m_lineR[at] - mr);
  }
  if (stt <= 1e-9) return path;
  return std::clamp(str / stt, m_cfg.minTempo, m_cfg.maxTempo);
}

const Estimate& SymbolicTracker::frame(double liveS) noexcept {
  const double t = std::max(liveS, m_lastLive);
  m_lastLive = t;
  Estimate& e = m_est;
  e.frame = m_frame++;
  e.liveS = t;
  const auto c = static_cast<std::size_t>(m_chosen);
  if (m_chosen > 0 && m_entered[c] == kCued) {
    // Cued and no note played there yet: on from the cued place at the tempo.
    const double r = outputTempo();
    e.refS = m_cueRef + r * (t - m_cueLive);
    e.tempoRatio = r;
    e.state = State::kTracking;
    e.confidence = 0.5;
    e.chosen = m_chosen - 1;
  } else if (m_chosen <= 0 || m_entered[c] < 0) {
    e.state = State::kWaiting;
    e.refS = m_chosen > 0 ? stateTime(m_chosen) : m_time.front();
    e.tempoRatio = m_chosen > 0 ? m_tempo[c] : 1.0;
    e.confidence = 0;
    e.chosen = -1;
  } else {
    const double r = outputTempo();
    // From the event's entry at the tempo; but a note of the event just heard places the
    // position at most memberSeconds past it (the event's first note may have come early).
    const double anchor = std::max(m_entered[c], m_heard[c] - m_cfg.memberSeconds / r);
    double pos = stateTime(m_chosen) + r * (t - anchor);
    if (m_chosen + 1 < static_cast<int>(m_cost.size())) pos = std::min(pos, stateTime(m_chosen + 1) + m_cfg.aheadSeconds);
    e.refS = pos;
    e.tempoRatio = r;
    int own = 0;
    for (std::size_t i = 0; i < m_ownCount; ++i) own += m_ownRing[i];
    e.confidence = m_ownCount ? double(own) / double(m_ownCount) : 0.0;
    const bool enough = m_ownCount * 2 >= m_ownRing.size();
    e.state = enough && e.confidence < m_cfg.lostShare ? State::kLost : State::kTracking;
    e.chosen = m_chosen - 1;
  }
  e.cost = 1.0 - e.confidence;
  e.rehearsalS = m_rehearsal.empty() ? e.refS : m_rehearsal.inverse(e.refS);
  e.refBeats = m_tempoMap.secondsToBeats(std::max(0.0, e.refS));
  e.tempoBpm = std::clamp(e.tempoRatio * m_tempoMap.bpmAtSeconds(std::max(0.0, e.refS)), 0.0, 2000.0);
  // The input level: the last note's velocity, fading by 20 dB a second.
  const double since = t - m_lastNote;
  e.levelDb = since > 4.0 ? -120.0 : 20.0 * std::log10(m_velocity / 127.0) - 20.0 * since;
  return e;
}

bool SymbolicTracker::cue(double refS) noexcept {
  if (!std::isfinite(refS) || refS < m_time.front() - 1.0 || refS > m_time.back() + 1.0) return false;
  for (int s : m_active) m_cost[static_cast<std::size_t>(s)] = m_cap;
  m_active.clear();
  // The event at or before the cued place, and every event within the spread after it.
  const auto it = std::upper_bound(m_time.begin(), m_time.end(), refS);
  const int first = std::max(1, static_cast<int>(it - m_time.begin()));
  const double tempo = outputTempo();
  for (int s = first; s <= static_cast<int>(m_time.size()); ++s) {
    if (s > first && stateTime(s) > refS + m_cfg.cueSpreadSeconds) break;
    const auto i = static_cast<std::size_t>(s);
    m_cost[i] = 0;
    m_mask[i] = 0;
    m_prev[i] = ~std::uint64_t(0);
    m_entered[i] = kCued;
    m_heard[i] = kCued;
    m_tempo[i] = tempo;
    m_own[i] = 0;
    m_rate[i] = 1.0f;
    m_run[i] = 0;
    m_active.push_back(s);
  }
  m_chosen = first;
  m_challenger = -1;
  m_challengeNotes = 0;
  m_lineCount = 0;
  m_lineState = -1;
  m_cueRef = refS;
  m_cueLive = m_lastLive;
  ++m_cues;
  return true;
}

}  // namespace tracker
