#pragma once
// Audio through a native JACK client (--jack on both programs): named ports, no connection made
// unless asked, latency from JACK's port latency ranges, xruns counted.
//
//  - Input (duet-tracker:piano_in): the process callback copies the port's samples into a
//    lock-free SPSC ring; read() resamples them to the analysis rate on the caller's thread (the
//    polyphase filter), as common/device's DeviceInput does for PortAudio.
//  - Output (duet-animator:violin_out_L/R): the process callback has a device::AudioRenderer fill
//    an interleaved stereo buffer (preallocated for the largest JACK buffer) and splits it into
//    the two ports; the renderer is told how long until its first frame is heard (the ports'
//    playback latency).
// The process callback never allocates, locks or logs. Without a running server the constructor
// throws duet::Error naming it (the client never starts one).
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/device/device.hpp"
#include "common/resampler.hpp"
#include "common/spsc_ring.hpp"

namespace duet::jack {

class AudioPorts {
 public:
  // An input port `inPort` ("" : none) and/or two output ports `outL`/`outR` driven by
  // `renderer` ("" : none). Activates the client.
  AudioPorts(const std::string& client, const std::string& inPort, const std::string& outL, const std::string& outR,
             device::AudioRenderer* renderer);
  ~AudioPorts();
  AudioPorts(const AudioPorts&) = delete;
  AudioPorts& operator=(const AudioPorts&) = delete;

  double sampleRate() const;
  std::string portName(int which) const;  // 0: input, 1: left, 2: right ("" if none)
  void connect(const std::string& from, const std::string& to);  // throws duet::Error naming them
  // Seconds: from the sound at the capture to our input (capture latency), and from our output
  // to the speakers (playback latency), as JACK's latency ranges say (their max).
  double inputLatency() const;
  double outputLatency() const;
  // Consumer side of the input: up to n samples at the JACK rate.
  std::size_t readRaw(float* out, std::size_t n) noexcept { return m_ring.pop(out, n); }
  void clearInput() noexcept;  // drops what the ring holds (the audio before start)
  std::uint64_t overruns() const { return m_overruns.load(std::memory_order_relaxed); }
  std::uint64_t xruns() const { return m_xruns.load(std::memory_order_relaxed); }
  std::uint64_t cycles() const { return m_cycles.load(std::memory_order_relaxed); }
  bool shutdown() const { return m_shutdown.load(std::memory_order_acquire); }

 private:
  static int process(std::uint32_t frames, void* self);
  static int xrun(void* self);
  static void onShutdown(void* self);
  void* m_client = nullptr;
  void* m_in = nullptr;
  void* m_outL = nullptr;
  void* m_outR = nullptr;
  device::AudioRenderer* m_renderer;
  SpscRing<float> m_ring;
  std::vector<float> m_stereo;  // the renderer's interleaved buffer, for the largest JACK buffer
  std::atomic<std::uint64_t> m_overruns{0}, m_xruns{0}, m_cycles{0};
  std::atomic<bool> m_shutdown{false};
};

// The tracker's live input from JACK, the same interface as device::DeviceInput: analysis-rate
// samples from duet-tracker:piano_in, connected from `connectFrom` ("" : by hand).
class JackInput {
 public:
  JackInput(const std::string& connectFrom, int analysisRate);
  void start() { m_ports.clearInput(); }
  void stop() {}
  // Not realtime-safe (resampling); the caller's thread.
  std::size_t read(float* out, std::size_t n);
  double inputLatency() const;  // capture latency plus the resampler's delay
  std::uint64_t overruns() const { return m_ports.overruns(); }
  std::uint64_t xruns() const { return m_ports.xruns(); }
  bool lost() const { return m_ports.shutdown(); }
  double deviceRate() const { return m_ports.sampleRate(); }
  std::string deviceName() const { return m_ports.portName(0); }

 private:
  AudioPorts m_ports;
  std::unique_ptr<audio::Resampler> m_resampler;
  std::vector<float> m_in, m_out;
  std::size_t m_outPos = 0, m_outLen = 0;
};

}  // namespace duet::jack
