#pragma once
// Plays a part (the violin track) along a moving reference position. Each call to advance()
// emits, in order, the part's events whose reference time lies in (from, to]. A move backwards
// or a jump forward larger than `maxGapSeconds` is a seek: every sounding note is released first
// and the controllers in force at the new place are restated, so no note hangs and the sound
// matches the score where it resumes. Pure and single-threaded; advance() is realtime-safe.
//
// Example: notes at 1.0 s and 1.5 s; advance(0.9, 1.2) emits the first note-on; a seek to
// 10.0 s releases it before anything at 10 s sounds.
#include <cstddef>
#include <vector>

#include "common/midi.hpp"
#include "common/config.hpp"

namespace animator {

struct ScoreEvent {
  double refS;
  duet::midi::Event event;  // channel message (tick/seconds/beats as in the file)
};

class EventSink {
 public:
  virtual ~EventSink() = default;
  virtual void send(const duet::midi::Event& e) noexcept = 0;
  virtual void allNotesOff() noexcept = 0;
};

struct ScorePlayerConfig {
  double maxGapSeconds = 0.5;  // forward moves larger than this are seeks, not playback
};
// Its keys, once (common/config.hpp): the animator's "player" section.
void fields(duet::config::Visitor& v, ScorePlayerConfig& c);

class ScorePlayer {
 public:
  ScorePlayer(const ScorePlayerConfig& cfg, std::vector<ScoreEvent> events);
  // Builds the event list of the given tracks (channel messages only).
  static std::vector<ScoreEvent> eventsOf(const duet::midi::File& f, const std::vector<int>& tracks);

  // Moves the play head from its current position to `to`, emitting what lies between.
  void advance(double to, EventSink& sink) noexcept;
  // Seeks without playing: releases every note, restates controllers and programs.
  void seek(double to, EventSink& sink) noexcept;
  // Releases everything and stops at the current position.
  void stop(EventSink& sink) noexcept;

  double position() const { return m_pos; }
  std::size_t notesStarted() const { return m_notesStarted; }
  std::size_t seeks() const { return m_seeks; }
  int sounding() const { return m_sounding; }
  double endSeconds() const { return m_events.empty() ? 0.0 : m_events.back().refS; }

 private:
  ScorePlayerConfig m_cfg;
  std::vector<ScoreEvent> m_events;
  std::size_t m_next = 0;  // first event with refS > m_pos
  double m_pos = 0.0;
  bool m_positioned = false;
  std::size_t m_notesStarted = 0, m_seeks = 0;
  int m_sounding = 0;
};

}  // namespace animator
