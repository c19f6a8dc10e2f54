#include "animator/score_player.hpp"

#include <algorithm>

namespace animator {

void fields(duet::config::Visitor& v, ScorePlayerConfig& c) {
  v.number("maxGapSeconds", c.maxGapSeconds, {0.01, 60}, "a forward move larger than this is a seek, not playback (skipped notes are not played)");
}
using duet::midi::EventKind;

ScorePlayer::ScorePlayer(const ScorePlayerConfig& cfg, std::vector<ScoreEvent> events)
    : m_cfg(cfg), m_events(std::move(events)) {
  std::stable_sort(m_events.begin(), m_events.end(),
                   [](const ScoreEvent& a, const ScoreEvent& b) { return a.refS < b.refS; });
}

std::vector<ScoreEvent> ScorePlayer::eventsOf(const duet::midi::File& f, const std::vector<int>& tracks) {
  std::vector<ScoreEvent> out;
  for (int t : tracks) {
    if (t < 0 || t >= static_cast<int>(f.tracks.size())) continue;
    for (const auto& e : f.tracks[static_cast<std::size_t>(t)].events) {
      if (e.kind > EventKind::kPitchBend) continue;
      ScoreEvent se{e.seconds, e};
      se.event.data.clear();
      out.push_back(std::move(se));
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const ScoreEvent& a, const ScoreEvent& b) {
    // At equal times note-offs first, so a repeated note is re-struck, not cut.
    if (a.refS != b.refS) return a.refS < b.refS;
    return a.event.kind == EventKind::kNoteOff && b.event.kind != EventKind::kNoteOff;
  });
  return out;
}

void ScorePlayer::seek(double to, EventSink& sink) noexcept {
  sink.allNotesOff();
  m_sounding = 0;
  ++m_seeks;
  // Restate programs and controllers in force at `to` (events before it, non-note); events at
  // `to` itself stay pending, so the next advance() plays a note that starts exactly there.
  const auto it = std::lower_bound(m_events.begin(), m_events.end(), to,
                                   [](const ScoreEvent& e, double v) { return e.refS < v; });
  for (auto e = m_events.begin(); e != it; ++e) {
    const auto k = e->event.kind;
    if (k == EventKind::kProgramChange || k == EventKind::kControlChange || k == EventKind::kPitchBend) {
      if (k == EventKind::kControlChange && e->event.a == 64) continue;  // the pedal starts up
      sink.send(e->event);
    }
  }
  m_next = static_cast<std::size_t>(it - m_events.begin());
  m_pos = to;
  m_positioned = true;
}

void ScorePlayer::advance(double to, EventSink& sink) noexcept {
  if (!m_positioned) {
    // First position: program and controllers, then play from here.
    seek(to, sink);
    --m_seeks;
    return;
  }
  if (to < m_pos || to - m_pos > m_cfg.maxGapSeconds) {
    seek(to, sink);
    return;
  }
  while (m_next < m_events.size() && m_events[m_next].refS <= to) {
    const auto& e = m_events[m_next++].event;
    if (e.kind == EventKind::kNoteOn) {
      ++m_notesStarted;
      ++m_sounding;
    } else if (e.kind == EventKind::kNoteOff && m_sounding > 0) {
      --m_sounding;
    }
    sink.send(e);
  }
  m_pos = to;
}

void ScorePlayer::stop(EventSink& sink) noexcept {
  sink.allNotesOff();
  m_sounding = 0;
}

}  // namespace animator
