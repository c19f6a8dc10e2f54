#include "common/jack/audio.hpp"

#include <jack/jack.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "client.hpp"
#include "common/error.hpp"

namespace duet::jack {

namespace {
jack_client_t* C(void* p) { return static_cast<jack_client_t*>(p); }
jack_port_t* P(void* p) { return static_cast<jack_port_t*>(p); }
constexpr std::size_t kMaxFrames = 8192;  // the largest JACK buffer the output takes
}  // namespace

AudioPorts::AudioPorts(const std::string& client, const std::string& inPort, const std::string& outL, const std::string& outR,
                       device::AudioRenderer* renderer)
    : m_renderer(renderer), m_ring(std::size_t(1) << 19), m_stereo(2 * kMaxFrames, 0.0f) {
  auto* c = detail::openClient(client, &AudioPorts::process, &AudioPorts::xrun, &AudioPorts::onShutdown, this);
  if (!inPort.empty()) m_in = detail::registerPort(c, client, inPort, JACK_DEFAULT_AUDIO_TYPE, JackPortIsInput);
  if (!outL.empty()) m_outL = detail::registerPort(c, client, outL, JACK_DEFAULT_AUDIO_TYPE, JackPortIsOutput);
  if (!outR.empty()) m_outR = detail::registerPort(c, client, outR, JACK_DEFAULT_AUDIO_TYPE, JackPortIsOutput);
  m_client = c;
  if (const std::uint32_t buffer = jack_get_buffer_size(C(m_client)); buffer > kMaxFrames) {
    jack_client_close(C(m_client));
    m_client = nullptr;
    throw duet::Error("JACK: the server's buffer of " + std::to_string(buffer) + " frames is larger than " +
                      std::to_string(kMaxFrames));
  }
  detail::activate(c, client);  // the process callback may run from here on: m_client is set
}

AudioPorts::~AudioPorts() {
  if (!m_client) return;
  if (!shutdown()) jack_deactivate(C(m_client));
  jack_client_close(C(m_client));
}

double AudioPorts::sampleRate() const { return jack_get_sample_rate(C(m_client)); }

std::string AudioPorts::portName(int which) const {
  void* p = which == 0 ? m_in : which == 1 ? m_outL : m_outR;
  return p ? jack_port_name(P(p)) : "";
}

void AudioPorts::connect(const std::string& from, const std::string& to) { detail::connect(C(m_client), from, to); }

double AudioPorts::inputLatency() const {
  if (!m_in) return 0;
  jack_latency_range_t r{};
  jack_port_get_latency_range(P(m_in), JackCaptureLatency, &r);
  return r.max / sampleRate();
}

double AudioPorts::outputLatency() const {
  void* p = m_outL ? m_outL : m_outR;
  if (!p) return 0;
  jack_latency_range_t r{};
  jack_port_get_latency_range(P(p), JackPlaybackLatency, &r);
  return r.max / sampleRate();
}

void AudioPorts::clearInput() noexcept {
  float sink[1024];
  while (m_ring.pop(sink, 1024) > 0) {
  }
}

int AudioPorts::process(std::uint32_t frames, void* self) {
  auto* a = static_cast<AudioPorts*>(self);
  a->m_cycles.fetch_add(1, std::memory_order_relaxed);
  if (a->m_in) {
    const auto* in = static_cast<const float*>(jack_port_get_buffer(P(a->m_in), frames));
    const std::size_t pushed = a->m_ring.push(in, frames);
    if (pushed < frames) a->m_overruns.fetch_add(frames - pushed, std::memory_order_relaxed);
  }
  if (a->m_outL || a->m_outR) {
    auto* l = a->m_outL ? static_cast<float*>(jack_port_get_buffer(P(a->m_outL), frames)) : nullptr;
    auto* r = a->m_outR ? static_cast<float*>(jack_port_get_buffer(P(a->m_outR), frames)) : nullptr;
    const std::uint32_t n = std::min<std::uint32_t>(frames, kMaxFrames);
    if (a->m_renderer) {
      // Heard after this cycle's buffer is taken: the ports' playback latency (from the
      // process callback, where JACK keeps it current).
      jack_latency_range_t range{};
      jack_port_get_latency_range(P(a->m_outL ? a->m_outL : a->m_outR), JackPlaybackLatency, &range);
      a->m_renderer->renderAudio(a->m_stereo.data(), n, 2, double(range.max) / jack_get_sample_rate(C(a->m_client)));
    } else {
      std::fill_n(a->m_stereo.data(), 2 * n, 0.0f);
    }
    for (std::uint32_t i = 0; i < n; ++i) {
      if (l) l[i] = a->m_stereo[2 * i];
      if (r) r[i] = a->m_stereo[2 * i + 1];
    }
    for (std::uint32_t i = n; i < frames; ++i) {
      if (l) l[i] = 0;
      if (r) r[i] = 0;
    }
  }
  return 0;
}

int AudioPorts::xrun(void* self) {
  static_cast<AudioPorts*>(self)->m_xruns.fetch_add(1, std::memory_order_relaxed);
  return 0;
}

void AudioPorts::onShutdown(void* self) { static_cast<AudioPorts*>(self)->m_shutdown.store(true, std::memory_order_release); }

JackInput::JackInput(const std::string& connectFrom, int analysisRate)
    : m_ports("duet-tracker", "piano_in", "", "", nullptr), m_in(4096) {
  const int rate = static_cast<int>(m_ports.sampleRate());
  if (!audio::Resampler::supports(rate, analysisRate))
    throw duet::Error("JACK runs at " + std::to_string(rate) + " Hz, which the tracker cannot resample to " +
                      std::to_string(analysisRate) + " Hz (use 44100, 48000 or 96000)");
  m_resampler = std::make_unique<audio::Resampler>(rate, analysisRate);
  m_out.resize(m_resampler->maxOutput(m_in.size()));
  if (!connectFrom.empty()) m_ports.connect(connectFrom, m_ports.portName(0));
}

std::size_t JackInput::read(float* out, std::size_t n) {
  std::size_t done = 0;
  while (done < n) {
    if (m_outPos == m_outLen) {
      const std::size_t got = m_ports.readRaw(m_in.data(), m_in.size());
      if (got == 0) break;
      m_outLen = m_resampler->process(m_in.data(), got, m_out.data());
      m_outPos = 0;
      continue;
    }
    const std::size_t k = std::min(n - done, m_outLen - m_outPos);
    std::copy_n(m_out.data() + m_outPos, k, out + done);
    m_outPos += k;
    done += k;
  }
  return done;
}

double JackInput::inputLatency() const { return m_ports.inputLatency() + m_resampler->delaySeconds(); }

}  // namespace duet::jack
