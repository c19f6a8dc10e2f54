#pragma once
// Live audio input from a PortAudio device (ALSA, PulseAudio or JACK). The PortAudio callback
// only mixes the device's channels to mono and copies them into a lock-free SPSC ring; samples
// that do not fit are counted as overruns (atomically). It never allocates, locks or logs.
// The reading side (a worker thread) converts the device rate to the analysis rate with
// the polyphase resampler (libsamplerate for odd rates) and hands out hop-sized blocks.
#include <atomic>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "common/resampler.hpp"
#include "common/spsc_ring.hpp"

namespace duet::device {

struct DeviceInfo {
  int index;
  std::string name, hostApi;
  int inputs, outputs;
  double defaultRate;
};
// Initialises PortAudio for the caller's lifetime of the returned guard.
class PortAudioSession {
 public:
  explicit PortAudioSession(const std::string& jackClientName = "duet");
  ~PortAudioSession();
  PortAudioSession(const PortAudioSession&) = delete;
  PortAudioSession& operator=(const PortAudioSession&) = delete;
  std::vector<DeviceInfo> devices() const;
  // One line per device ("3: USB Audio (ALSA, 2 in, 2 out, 48000 Hz)"), for --list-devices.
  void list(std::ostream& out) const;
  // "default" = the default input (or output) device; otherwise the first device whose name
  // contains `name`. Throws duet::Error listing the devices when none matches.
  int find(const std::string& name, bool input) const;
};

class DeviceInput {
 public:
  // Opens the device at its default rate with up to 2 input channels. Throws duet::Error.
  DeviceInput(const PortAudioSession& pa, const std::string& name, int analysisRate);
  ~DeviceInput();
  // Seconds from sound at the device to the analysis sample that holds it: PortAudio's input
  // latency plus the resampler's group delay.
  double inputLatency() const;
  void start();
  void stop();
  // Reads up to n analysis-rate samples (non-blocking). Not realtime-safe (resampling).
  std::size_t read(float* out, std::size_t n);
  std::uint64_t overruns() const { return m_overruns.load(); }
  double deviceRate() const { return m_rate; }
  const std::string& deviceName() const { return m_name; }

  // The PortAudio callback's body, exposed for tests: copies one buffer into the ring.
  void capture(const float* interleaved, unsigned long frames) noexcept;

 private:
  void* m_stream = nullptr;
  int m_channels = 1;
  double m_rate = 48000;
  int m_analysisRate;
  std::string m_name;
  duet::SpscRing<float> m_ring;
  std::atomic<std::uint64_t> m_overruns{0};
  std::unique_ptr<duet::audio::Resampler> m_poly;  // the usual rates (44.1, 48, 96 kHz)
  void* m_src = nullptr;  // SRC_STATE, for rates the polyphase filter refuses
  std::vector<float> m_in, m_out;
  std::size_t m_outPos = 0, m_outLen = 0;
};

// Something that fills an output device's buffers from its callback. renderAudio() runs on the
// audio thread: it must not allocate, lock, log or wait.
class AudioRenderer {
 public:
  virtual ~AudioRenderer() = default;
  // `out` holds frames x channels interleaved floats; `dacDelayS` is how long from now until its
  // first frame is heard (PortAudio's timing when it knows, else the stream's output latency).
  virtual void renderAudio(float* out, unsigned long frames, int channels, double dacDelayS) noexcept = 0;
};

// An output stream on a PortAudio device, driven by an AudioRenderer. Opened at `rate`, or at
// the device's own rate when rate <= 0 (a JACK server has one fixed rate). Throws duet::Error.
class DeviceOutput {
 public:
  DeviceOutput(const PortAudioSession& pa, const std::string& name, AudioRenderer& renderer, double rate = 0);
  ~DeviceOutput();
  DeviceOutput(const DeviceOutput&) = delete;
  DeviceOutput& operator=(const DeviceOutput&) = delete;
  void start();
  void stop();
  double rate() const { return m_rate; }
  int channels() const { return m_channels; }
  double outputLatency() const { return m_latency; }  // seconds, as PortAudio reports it
  const std::string& deviceName() const { return m_name; }
  std::uint64_t underflows() const { return m_underflows.load(); }  // buffers the device found late
  std::uint64_t callbacks() const { return m_callbacks.load(); }

  // The PortAudio callback's body (public for the C trampoline).
  void callback(float* out, unsigned long frames, double dacDelayS, bool underflow) noexcept;

 private:
  void* m_stream = nullptr;
  AudioRenderer& m_renderer;
  int m_channels = 2;
  double m_rate = 48000, m_latency = 0;
  std::string m_name;
  std::atomic<std::uint64_t> m_underflows{0}, m_callbacks{0};
};

// Plays a buffer to a PortAudio output device (for `duet play`: a live take into JACK or the
// speakers). The callback copies from the preloaded buffer: no allocation, no locks.
class FilePlayer {
 public:
  FilePlayer(const PortAudioSession& pa, const std::string& name, std::vector<float> interleaved, int channels,
             double rate);
  ~FilePlayer();
  void start();
  bool finished() const { return m_pos.load() >= m_data.size(); }
  double seconds() const { return double(m_pos.load()) / m_channels / m_rate; }
  void render(float* out, unsigned long frames) noexcept;
  const std::string& deviceName() const { return m_name; }

 private:
  void* m_stream = nullptr;
  std::vector<float> m_data;
  int m_channels, m_outChannels = 2;
  double m_rate;
  std::string m_name;
  std::atomic<std::size_t> m_pos{0};
};

}  // namespace duet::device
