#pragma once
// MIDI through a native JACK client: one input port, one output port, or both, with the JACK
// frame clock as the time base (frame-accurate in both directions).
//
//  - In: the process callback copies each event of the input port, stamped with its absolute
//    frame (the cycle's first frame plus the event's offset), into a lock-free SPSC ring that
//    the caller's thread drains (read()). Events that do not fit are counted (dropped()).
//  - Out: the caller's thread queues events stamped with the absolute frame they are due at
//    (send()); the process callback writes each one at its offset in the cycle it falls in. One
//    already due (late) goes out at the cycle's first frame and is counted (late()).
//  - The client never starts a server (JackNoStartServer): without one the constructor throws
//    duet::Error naming the server. A server that goes away is seen by shutdown().
//
// The process callback never allocates, locks or logs. Not copyable; one object per client.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/spsc_ring.hpp"

namespace duet::jack {

struct MidiEvent {
  std::uint64_t frame = 0;  // absolute JACK frame (jack_nframes_t unwrapped to 64 bits)
  std::uint8_t size = 0;    // 1..3 (system exclusive and longer messages are not carried)
  std::uint8_t data[3] = {0, 0, 0};
};

struct MidiPortsConfig {
  std::string client = "duet";
  std::string inPort;   // "" = none, e.g. "midi_in"
  std::string outPort;  // "" = none, e.g. "violin_midi"
  std::size_t ringEvents = 4096;
};

class MidiPorts {
 public:
  // Opens the client, registers the ports and activates it. Throws duet::Error when no JACK
  // server runs (or a port cannot be made).
  explicit MidiPorts(const MidiPortsConfig& cfg);
  ~MidiPorts();
  MidiPorts(const MidiPorts&) = delete;
  MidiPorts& operator=(const MidiPorts&) = delete;

  std::string clientName() const;  // as JACK named it (it may differ from the one asked for)
  std::string inPortName() const;  // "client:port", "" if none
  std::string outPortName() const;
  double sampleRate() const;
  std::uint32_t bufferFrames() const;
  // The current frame time (jack_frame_time, unwrapped): "now" on the JACK clock.
  std::uint64_t now() const;
  // The input port's capture latency (frames, max of the range), the output's playback latency.
  std::uint32_t inLatency() const;
  std::uint32_t outLatency() const;
  // Connects `from` to `to` (full port names); throws duet::Error naming them on failure.
  void connect(const std::string& from, const std::string& to);

  // Consumer side of the input ring: up to max events, oldest first.
  std::size_t read(MidiEvent* out, std::size_t max) noexcept;
  // Producer side of the output ring (one thread). False: the ring is full (counted).
  bool send(const MidiEvent& e) noexcept;
  // Events queued for output and not yet written by the process callback.
  std::size_t pending() const noexcept;

  std::uint64_t received() const { return m_received.load(std::memory_order_relaxed); }
  std::uint64_t dropped() const { return m_dropped.load(std::memory_order_relaxed); }
  std::uint64_t sent() const { return m_sent.load(std::memory_order_relaxed); }
  std::uint64_t late() const { return m_late.load(std::memory_order_relaxed); }
  std::uint64_t xruns() const { return m_xruns.load(std::memory_order_relaxed); }
  bool shutdown() const { return m_shutdown.load(std::memory_order_acquire); }

 private:
  static int process(std::uint32_t frames, void* self);
  static int xrun(void* self);
  static void onShutdown(void* self);
  void processIn(std::uint32_t frames, std::uint64_t first) noexcept;
  void processOut(std::uint32_t frames, std::uint64_t first) noexcept;
  std::uint64_t unwrap(std::uint32_t frame) const noexcept;
  void* m_client = nullptr;
  void* m_in = nullptr;
  void* m_out = nullptr;
  SpscRing<MidiEvent> m_inRing, m_outRing;
  // The process callback's own queue of output events not yet due (sorted by frame).
  std::vector<MidiEvent> m_waiting;
  std::size_t m_waitingCount = 0;
  std::atomic<std::size_t> m_waitingShown{0};  // m_waitingCount, for pending()
  std::atomic<std::uint64_t> m_epochFrames{0};  // the high bits of the unwrapped clock
  std::atomic<std::uint64_t> m_received{0}, m_dropped{0}, m_sent{0}, m_late{0}, m_xruns{0};
  std::atomic<bool> m_shutdown{false};
};

// A MIDI channel message's length from its status byte (0: not a channel message).
int channelMessageSize(std::uint8_t status) noexcept;

}  // namespace duet::jack
