#pragma once
// Score events for tests of the player and the audio engine: a violin (GM 40) part of notes at
// given reference times, and the channel messages around them.
#include <vector>

#include "animator/score_player.hpp"

namespace duet::test {

inline duet::midi::Event channelEvent(duet::midi::EventKind kind, int a, int b, double seconds) {
  duet::midi::Event e;
  e.kind = kind;
  e.a = static_cast<std::uint8_t>(a);
  e.b = static_cast<std::uint8_t>(b);
  e.seconds = seconds;
  return e;
}

// A note-on at ref and its note-off `length` later.
inline void addNote(std::vector<animator::ScoreEvent>& ev, double ref, int key, int velocity, double length) {
  using duet::midi::EventKind;
  ev.push_back({ref, channelEvent(EventKind::kNoteOn, key, velocity, ref)});
  ev.push_back({ref + length, channelEvent(EventKind::kNoteOff, key, 0, ref + length)});
}

// The violin program, then a note (key(i), velocity 90-100) at each reference time.
template <class KeyOf>
std::vector<animator::ScoreEvent> violinPart(const std::vector<double>& refs, double length, KeyOf key) {
  std::vector<animator::ScoreEvent> ev;
  ev.push_back({0.0, channelEvent(duet::midi::EventKind::kProgramChange, 40, 0, 0.0)});
  for (std::size_t i = 0; i < refs.size(); ++i) addNote(ev, refs[i], key(i), 100, length);
  return ev;
}

}  // namespace duet::test
