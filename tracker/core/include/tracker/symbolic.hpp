#pragma once
// The symbolic tracker: follows a pianist's note events (a MIDI keyboard, a performance MIDI
// file) against the reference's piano notes, with the any-time tracker's machinery at the level
// of notes instead of audio frames.
//
//  - The reference: the piano part's notes grouped into events (a chord, or one note): onsets
//    within `chordSeconds` of the event's first note.
//  - Every hypothesis at once: after each live note-on a dynamic programme over all the events
//    (an online note-level alignment, after Dannenberg 1984 and Nakamura et al. 2015) gives each
//    event the cost of the best way of having played the notes so far and ending at it. A note
//    may be a member of the event it is at (a chord's notes come in any order), or the first
//    note of an event up to `window` events on (the events passed are missed notes, at
//    `missCost` each), or extra (an ornament, a wrong or repeated note: `extraCost`), or a wrong
//    note in place of the next event's (`wrongCost`). An advance also pays for its timing: the
//    reference time it covers against the live time it took at the path's own tempo. And from
//    the best event anywhere, a note may start the path at any event it belongs to for
//    `jumpCost`: a restart, a skip, a cut, or a pianist who began elsewhere.
//  - The decision: the chosen event follows its own path onward (the best event within the
//    window ahead of it). A far event (more than `farSeconds` away) takes over only while it is
//    cheaper by `switchMargin` for `switchHoldNotes` notes in a row: the hysteresis of the audio
//    tracker's decision maker, counted in notes. Only from a path in trouble (under
//    `troubleShare` of its recent notes its own); such a path also gives way to a far place up
//    to `troubleDiscount` less `switchMargin` dearer whose last `troubleRunNotes` notes were its
//    own, unless a near place has as long a run.
//  - The tempo model: a least-squares line through the chosen path's events over the last
//    `tempoWindowSeconds` of live time. Between notes the position runs on at that tempo from the
//    last event played, at most `aheadSeconds` of reference time past the next event (a
//    ritardando or a held note: the position waits there for the pianist), and at most
//    `memberSeconds` past the event when one of its notes was just heard (its first note may
//    have come early).
//  - The state: waiting until the first note is placed; lost while less than `lostShare` of the
//    last `confidenceNotes` notes were the chosen path's own (the position runs on at the tempo).
//
// Pure: no threads, devices or sockets. noteOn() and frame() allocate nothing (the arrays are
// sized by the piece at construction). Example: a C major chord (60 64 67) at reference 1.0 s
// then G (67) at 1.5 s; live 60 64 67 at 10.00-10.02 s and 67 at 10.60 s: after the chord the
// chosen event is the chord's (reference 1.0 s at live 10.00 s), after the G the G's, and the
// tempo 0.5 / 0.6 = 0.83.
#include <array>
#include <cstdint>
#include <vector>

#include "common/bundle.hpp"
#include "common/config.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/symbolic_config.hpp"
#include "tracker/tracker.hpp"

namespace tracker {

// SymbolicConfig: tracker/symbolic_config.hpp (the "symbolic" section of the tracker's config).


// The reference as the symbolic tracker sees it: the piano part's notes in reference seconds.
struct SymbolicPiece {
  std::vector<duet::midi::Note> piano;
  duet::midi::TempoMap tempo;
  duet::MonotoneMap rehearsalToReference;  // for Estimate::rehearsalS (empty: the reference's)
  // The bundle's reference MIDI and alignment only: no rehearsal audio or features needed.
  static SymbolicPiece load(const duet::bundle::Bundle& b);
  // Every note of every track that does not play drums (a performance MIDI as the reference).
  static SymbolicPiece fromMidi(const duet::midi::File& f);
};

class SymbolicTracker {
 public:
  // Throws duet::Error when the piece has no notes.
  SymbolicTracker(const SymbolicConfig& cfg, const SymbolicPiece& piece);
  // A live note-on at liveS seconds since the stream began (non-decreasing; an earlier time is
  // taken as the last one). Pitch 0..127; velocity 1..127. Realtime-safe.
  void noteOn(double liveS, int pitch, int velocity) noexcept;
  // The estimate at liveS (not before the last note): once per frame. Realtime-safe.
  const Estimate& frame(double liveS) noexcept;
  const Estimate& last() const { return m_est; }
  // An operator's cue: the pianist is at reference seconds refS now. False (nothing changes)
  // when refS is not within the piece. Realtime-safe.
  bool cue(double refS) noexcept;
  std::uint64_t cues() const { return m_cues; }
  std::uint64_t notes() const { return m_notes; }
  std::size_t events() const { return m_time.size(); }
  // The chosen event (0-based) and its reference time; -1 while waiting.
  int chosenEvent() const { return m_chosen - 1; }
  double eventTime(std::size_t e) const { return m_time[e]; }

 private:
  double stateTime(int s) const noexcept;  // the state's event's reference time (state 0: the first's)
  int member(int state, int pitch, std::uint64_t mask) const noexcept;  // -1: not a free member
  double timing(int from, int to, double t) const noexcept;
  void decide() noexcept;
  double outputTempo() const noexcept;
  SymbolicConfig m_cfg;
  duet::midi::TempoMap m_tempoMap;
  duet::MonotoneMap m_rehearsal;
  // Events 1..E are states 1..E; state 0 is "before the piece" (nothing played yet).
  std::vector<double> m_time;            // per event (0-based): reference seconds
  std::vector<int> m_first, m_count;     // per event: its pitches in m_pitch
  std::vector<std::uint8_t> m_pitch;
  std::vector<int> m_before;             // per state: reference notes of the events before it
  std::array<std::vector<int>, 128> m_byPitch;  // per pitch: the states whose event has it
  double m_cap = 0, m_prune = 0;         // no path / a path that can no longer matter
  // Per state: cost, matched members, live time entered, the path's tempo, whether the last
  // note was its own; and the next note's.
  std::vector<double> m_cost, m_nextCost;
  std::vector<std::uint64_t> m_mask, m_nextMask;
  std::vector<std::uint64_t> m_prev, m_nextPrev;  // the event before's members not charged as missed
  std::vector<double> m_entered, m_nextEntered;
  std::vector<double> m_heard, m_nextHeard;  // the live time of the path's last note of its event
  std::vector<double> m_tempo, m_nextTempo;
  std::vector<double> m_nextInst;  // the winning advance's own tempo (0: none), applied after the note
  std::vector<std::uint8_t> m_own, m_nextOwn;
  std::vector<float> m_rate, m_nextRate;  // the path's recent own-note rate (troubleNotes)
  std::vector<std::uint32_t> m_run, m_nextRun;  // the path's own notes in a row (a jump's seed: 1)
  // The states worth extending (cost below m_prune), and those a note reached (m_stamp: the
  // note's round), so a note costs the paths alive, not the whole piece.
  std::vector<int> m_active, m_nextActive, m_touched;
  std::vector<std::uint64_t> m_stamp;
  std::uint64_t m_round = 0;
  int m_chosen = 0;
  int m_challenger = -1, m_challengeNotes = 0;
  double m_challengeSince = 0;  // live time the challenger began to lead
  // The chosen path's events for the tempo line: (live, reference) ring.
  std::vector<double> m_lineT, m_lineR;
  std::size_t m_lineHead = 0, m_lineCount = 0;
  double m_lastEntered = -1;
  int m_lineState = -1;
  double m_cueRef = 0, m_cueLive = 0;  // the last cue: where and when
  std::vector<std::uint8_t> m_ownRing;
  std::size_t m_ownHead = 0, m_ownCount = 0;
  double m_lastLive = 0, m_lastNote = -1e9, m_velocity = 0;
  std::uint64_t m_notes = 0, m_cues = 0, m_frame = 0;
  Estimate m_est;
};

}  // namespace tracker
