#pragma once
// duet-animator --midi-out: the violin part to an external synth, sampler or DAW through a JACK
// MIDI port of our own (duet-animator:violin_midi), frame-accurately. A thread drains the
// Performer's MIDI tap every millisecond, stamps each event with the JACK frame it must leave at
// (output.midiLatencyMs before the live time the audio path hears it, synth::MidiScheduler) and
// queues it for the port's process callback. finish() releases whatever still sounds.
#include <atomic>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "animator/synth/midi_out.hpp"
#include "common/jack/midi.hpp"
#include "common/spsc_ring.hpp"

namespace animator::io {

class MidiOutput {
 public:
  // Opens the port and connects it to `connectTo` ("" : connected by hand). Throws duet::Error
  // when no JACK server runs or the port cannot be connected. liveNow: live time now (the
  // engine's clock), callable from any thread.
  MidiOutput(const std::string& connectTo, double latencySeconds, std::function<double()> liveNow);
  ~MidiOutput();
  duet::SpscRing<synth::MidiOutEvent>& tap() { return m_tap; }
  std::string portName() const { return m_ports.outPortName(); }
  double periodSeconds() const { return m_ports.bufferFrames() / m_ports.sampleRate(); }
  void start();
  // After the engine stopped: drains the tap, sends note-offs for anything still sounding, and
  // waits (at most timeoutS) until the port has sent everything.
  void finish(double timeoutS = 2.0);
  nlohmann::json stats() const;  // for the final JSON line
  bool lost() const { return m_ports.shutdown(); }

 private:
  void drain() noexcept;
  void queue(const synth::ScheduledMidi& m) noexcept;  // to the port's ring
  duet::jack::MidiPorts m_ports;
  duet::SpscRing<synth::MidiOutEvent> m_tap;
  synth::MidiScheduler m_scheduler;
  std::function<double()> m_liveNow;
  double m_latency;
  std::thread m_thread;
  std::atomic<bool> m_stop{false};
  std::uint64_t m_events = 0, m_queueFull = 0;
  int m_hangingAtEnd = 0;
};

}  // namespace animator::io
