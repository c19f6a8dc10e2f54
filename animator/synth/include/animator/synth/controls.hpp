#pragma once
// The operator's controls over the violin (the console, OSC, the HTTP API): what they ask, and
// how the performer obeys. A Control crosses from the console's threads to the audio thread
// through a lock-free ring (ControlQueue); the audio thread applies it at the start of its next
// buffer, so a command is heard within one buffer of arriving.
//
//  - hold: every sounding note is released and no new one starts; the position goes on being
//    followed, so resume plays on from where the pianist is then (a seek: the notes passed
//    while held are not played in a burst).
//  - jump: the violin goes to a place (reference seconds: the console converts a bar) and waits
//    there for the pianist: it plays again once the followed position arrives within
//    ControlsConfig::arriveSeconds before the place, or passes it (a seek that lands up to
//    ControlsConfig::windowSeconds beyond it counts too). Resume cancels the wait; a jump while
//    held ends the hold (the violin waits at the new place instead). The tracker
//    is cued to the same place separately (protocol cue), so that it locks there at once.
//  - mute / unmute, volume: the output gain (volume in [0, 2], 1 = as rendered), ramped over
//    ControlsConfig::rampSeconds so a change never clicks; the notes go on underneath, so an
//    unmute is mid-phrase, as a fader would be.
//  - lead: a nudge of the engine's lead (seconds, added; the total stays within ±0.5 s).
//  - panic: every note and every tail stops at once (all sound off); playing goes on with the
//    next note.
#include <cstdint>
#include <mutex>
#include <string_view>

#include "common/config.hpp"
#include "common/spsc_ring.hpp"

namespace animator::synth {

enum class ControlKind : std::uint8_t { kHold, kResume, kJump, kMute, kUnmute, kVolume, kLead, kPanic, kCount };
inline constexpr std::size_t kControlKinds = static_cast<std::size_t>(ControlKind::kCount);
std::string_view toString(ControlKind k);  // "hold", "resume", ...

struct Control {
  ControlKind kind = ControlKind::kHold;
  double value = 0;  // jump: reference seconds; volume: gain; lead: seconds added
};

struct ControlsConfig {
  double arriveSeconds = 0.05;  // a jump's wait ends when the position is this close before the place
  double windowSeconds = 1.0;   // ... or has passed it by at most this much
  double rampSeconds = 0.01;    // gain changes (mute, volume) are ramped over this long
  double maxLeadNudgeSeconds = 0.5;  // the lead nudges add up to at most this, either way
};
// Its keys, once (common/config.hpp): the animator's "controls" section.
void fields(duet::config::Visitor& v, ControlsConfig& c);

// What the audio thread has applied, for a status display (a snapshot of plain values).
struct ControlState {
  bool held = false;
  bool muted = false;
  bool waiting = false;   // a jump waits for the pianist
  double jumpRefS = 0;    // ... at this place
  double volume = 1;
  double leadNudgeS = 0;
  std::uint64_t applied[kControlKinds] = {};
};

// Many producers (the console's HTTP and WebSocket handlers, the OSC thread), one consumer (the
// audio thread). Producers take a mutex among themselves; the consumer never locks.
class ControlQueue {
 public:
  explicit ControlQueue(std::size_t capacity = 256) : m_ring(capacity) {}
  // False when the queue is full (the audio thread is not running): the caller reports it.
  bool push(const Control& c) {
    std::lock_guard<std::mutex> lock(m_producers);
    return m_ring.push(c);
  }
  // Realtime-safe.
  bool pop(Control& out) noexcept { return m_ring.pop(&out, 1) == 1; }

 private:
  std::mutex m_producers;
  duet::SpscRing<Control> m_ring;
};

}  // namespace animator::synth
