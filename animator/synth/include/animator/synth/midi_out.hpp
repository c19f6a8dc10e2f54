#pragma once
// The violin as MIDI for an external synth (duet-animator --midi-out): turns the Performer's
// MIDI tap (events stamped with the live time they are heard at) into events stamped with the
// output clock's frame they must leave at, `latency` before they are heard, and keeps the notes
// sounding so that a release of everything (a seek, a hold, a stop, a panic) becomes a note-off
// for each of them, and nothing hangs at the end.
//
// Pure: the caller gives the clocks (live time now, the output's frame now and its rate) with
// every event. Not thread-safe; take() and releaseAll() allocate nothing.
#include <array>
#include <cstdint>

#include "animator/synth/performer.hpp"

namespace animator::synth {

struct ScheduledMidi {
  std::uint64_t frame = 0;  // the output clock's frame it is due at
  std::uint8_t size = 0;
  std::uint8_t data[3] = {0, 0, 0};
};

class MidiScheduler {
 public:
  explicit MidiScheduler(double latencySeconds) : m_latency(latencySeconds) {}
  // One tapped event: calls emit(ScheduledMidi) once per MIDI event it becomes (a release of
  // everything: one note-off per sounding note). liveNow and frameNow are read at one instant.
  template <typename Emit>
  void take(const MidiOutEvent& e, double liveNow, std::uint64_t frameNow, double rate, Emit&& emit) {
    if (e.size == 0) {
      releaseAll(due(e.liveS, liveNow, frameNow, rate), emit);
      return;
    }
    const int type = e.data[0] & 0xF0, ch = e.data[0] & 0x0F, key = e.data[1] & 0x7F;
    auto& n = m_sounding[static_cast<std::size_t>(ch * 128 + key)];
    if (type == 0x90 && e.data[2] > 0) {
      ++n;
      ++m_noteOns;
    } else if (type == 0x80 || type == 0x90) {
      if (n == 0) return;  // a note-off for a note already released: not sent twice
      --n;
      ++m_noteOffs;
    }
    emit(ScheduledMidi{due(e.liveS, liveNow, frameNow, rate), e.size, {e.data[0], e.data[1], e.data[2]}});
  }
  // A note-off at `frame` for every note sounding, then sustain off on the channels that had one.
  template <typename Emit>
  void releaseAll(std::uint64_t frame, Emit&& emit) {
    for (int ch = 0; ch < 16; ++ch) {
      bool any = false;
      for (int key = 0; key < 128; ++key) {
        auto& n = m_sounding[static_cast<std::size_t>(ch * 128 + key)];
        for (; n > 0; --n) {
          emit(ScheduledMidi{frame, 3, {static_cast<std::uint8_t>(0x80 | ch), static_cast<std::uint8_t>(key), 0}});
          ++m_noteOffs;
          ++m_released;
          any = true;
        }
      }
      if (any) emit(ScheduledMidi{frame, 3, {static_cast<std::uint8_t>(0xB0 | ch), 64, 0}});
    }
  }
  // The frame an event heard at liveS leaves at: latency before it, not before frameNow.
  std::uint64_t due(double liveS, double liveNow, std::uint64_t frameNow, double rate) const noexcept;
  int sounding() const noexcept;
  std::uint64_t noteOns() const { return m_noteOns; }
  std::uint64_t noteOffs() const { return m_noteOffs; }
  std::uint64_t released() const { return m_released; }  // note-offs made by releases
  std::uint64_t late() const { return m_late; }            // events due before now

 private:
  double m_latency;
  std::array<std::uint16_t, 16 * 128> m_sounding{};
  std::uint64_t m_noteOns = 0, m_noteOffs = 0, m_released = 0;
  mutable std::uint64_t m_late = 0;
};

}  // namespace animator::synth
