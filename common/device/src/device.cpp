#include "common/device/device.hpp"

#include <ostream>

#include <pa_jack.h>
#include <portaudio.h>
#include <samplerate.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>

#include "common/error.hpp"

namespace duet::device {

PortAudioSession::PortAudioSession(const std::string& jackClientName) {
  PaJack_SetClientName(jackClientName.c_str());
  // PortAudio probes every host API; ALSA prints a page of errors on machines without a sound
  // card. Those lines say nothing about the device we will use: silence stderr while probing.
  const int saved = ::dup(2);
  const int devnull = ::open("/dev/null", O_WRONLY);
  if (saved >= 0 && devnull >= 0) ::dup2(devnull, 2);
  const PaError err = Pa_Initialize();
  if (saved >= 0) {
    ::dup2(saved, 2);
    ::close(saved);
  }
  if (devnull >= 0) ::close(devnull);
  if (err != paNoError) throw duet::Error(std::string("PortAudio: cannot initialise: ") + Pa_GetErrorText(err));
}

PortAudioSession::~PortAudioSession() { Pa_Terminate(); }

void PortAudioSession::list(std::ostream& out) const {
  for (const auto& d : devices())
    out << d.index << ": " << d.name << " (" << d.hostApi << ", " << d.inputs << " in, " << d.outputs << " out, "
        << d.defaultRate << " Hz)\n";
}

std::vector<DeviceInfo> PortAudioSession::devices() const {
  std::vector<DeviceInfo> out;
  const int n = Pa_GetDeviceCount();
  for (int i = 0; i < n; ++i) {
    const PaDeviceInfo* d = Pa_GetDeviceInfo(i);
    if (!d) continue;
    const PaHostApiInfo* h = Pa_GetHostApiInfo(d->hostApi);
    out.push_back({i, d->name, h ? h->name : "?", d->maxInputChannels, d->maxOutputChannels, d->defaultSampleRate});
  }
  return out;
}

int PortAudioSession::find(const std::string& name, bool input) const {
  if (name == "default") {
    const int d = input ? Pa_GetDefaultInputDevice() : Pa_GetDefaultOutputDevice();
    if (d != paNoDevice) return d;
  } else {
    for (const auto& d : devices())
      if (d.name.find(name) != std::string::npos && (input ? d.inputs : d.outputs) > 0) return d.index;
  }
  std::string list;
  for (const auto& d : devices())
    list += "\n  " + std::to_string(d.index) + ": " + d.name + " (" + d.hostApi + ", " + std::to_string(d.inputs) +
            " in, " + std::to_string(d.outputs) + " out)";
  throw duet::Error("no " + std::string(input ? "input" : "output") + " audio device '" + name + "'" +
                    (list.empty() ? std::string(" (PortAudio sees no devices at all)") : "; devices:" + list));
}

namespace {
// Opens a float32 stream on one side of a device at its default rate, up to 2 channels.
PaStream* openStream(int dev, bool input, double rate, int* channels, std::string* name, PaStreamCallback* cb,
                     void* user) {
  const PaDeviceInfo* info = Pa_GetDeviceInfo(dev);
  *name = info->name;
  *channels = std::clamp(input ? info->maxInputChannels : info->maxOutputChannels, 1, 2);
  PaStreamParameters p{};
  p.device = dev;
  p.channelCount = *channels;
  p.sampleFormat = paFloat32;
  p.suggestedLatency = input ? info->defaultLowInputLatency : info->defaultLowOutputLatency;
  PaStream* s = nullptr;
  const PaError err = Pa_OpenStream(&s, input ? &p : nullptr, input ? nullptr : &p, rate, 256, paNoFlag, cb, user);
  if (err != paNoError)
    throw duet::Error(std::string("cannot open audio ") + (input ? "input '" : "output '") + *name + "' at " +
                      std::to_string(static_cast<int>(rate)) + " Hz: " + Pa_GetErrorText(err));
  return s;
}

int inputCallback(const void* in, void*, unsigned long frames, const PaStreamCallbackTimeInfo*,
                  PaStreamCallbackFlags, void* user) {
  if (in) static_cast<DeviceInput*>(user)->capture(static_cast<const float*>(in), frames);
  return paContinue;
}
}  // namespace

DeviceInput::DeviceInput(const PortAudioSession& pa, const std::string& name, int analysisRate)
    : m_analysisRate(analysisRate), m_ring(1 << 18) {
  const int dev = pa.find(name, true);
  m_rate = Pa_GetDeviceInfo(dev)->defaultSampleRate;
  m_stream = openStream(dev, true, m_rate, &m_channels, &m_name, inputCallback, this);
  m_in.resize(4096);
  const int rate = static_cast<int>(m_rate);
  if (rate == m_rate && duet::audio::Resampler::supports(rate, analysisRate)) {
    m_poly = std::make_unique<duet::audio::Resampler>(rate, analysisRate);
    m_out.resize(m_poly->maxOutput(m_in.size()));
  } else {
    int e = 0;
    m_src = src_new(SRC_SINC_MEDIUM_QUALITY, 1, &e);
    if (!m_src) throw duet::Error(std::string("libsamplerate: ") + src_strerror(e));
    m_out.resize(static_cast<std::size_t>(4096.0 * analysisRate / m_rate) + 64);
  }
}

DeviceInput::~DeviceInput() {
  stop();
  if (m_stream) Pa_CloseStream(static_cast<PaStream*>(m_stream));
  if (m_src) src_delete(static_cast<SRC_STATE*>(m_src));
}

double DeviceInput::inputLatency() const {
  const PaStreamInfo* info = m_stream ? Pa_GetStreamInfo(static_cast<PaStream*>(m_stream)) : nullptr;
  return (info ? info->inputLatency : 0.0) + (m_poly ? m_poly->delaySeconds() : 0.0);
}

void DeviceInput::start() {
  const PaError err = Pa_StartStream(static_cast<PaStream*>(m_stream));
  if (err != paNoError) throw duet::Error("cannot start audio input '" + m_name + "': " + Pa_GetErrorText(err));
}

void DeviceInput::stop() {
  if (m_stream && Pa_IsStreamActive(static_cast<PaStream*>(m_stream)) == 1) Pa_StopStream(static_cast<PaStream*>(m_stream));
}

void DeviceInput::capture(const float* in, unsigned long frames) noexcept {
  // Mix to mono in small chunks on the stack, then push; what does not fit is counted.
  float mono[256];
  unsigned long done = 0;
  while (done < frames) {
    const unsigned long n = std::min<unsigned long>(256, frames - done);
    for (unsigned long i = 0; i < n; ++i) {
      float s = 0;
      for (int c = 0; c < m_channels; ++c) s += in[(done + i) * m_channels + c];
      mono[i] = s / static_cast<float>(m_channels);
    }
    const std::size_t pushed = m_ring.push(mono, n);
    if (pushed < n) m_overruns.fetch_add(n - pushed, std::memory_order_relaxed);
    done += n;
  }
}

std::size_t DeviceInput::read(float* out, std::size_t n) {
  std::size_t done = 0;
  while (done < n) {
    if (m_outPos < m_outLen) {
      const std::size_t k = std::min(n - done, m_outLen - m_outPos);
      std::copy(&m_out[m_outPos], &m_out[m_outPos] + k, out + done);
      m_outPos += k;
      done += k;
      continue;
    }
    const std::size_t got = m_ring.pop(m_in.data(), m_in.size());
    if (got == 0) break;
    if (m_poly) {
      m_outLen = m_poly->process(m_in.data(), got, m_out.data());
      m_outPos = 0;
      continue;
    }
    SRC_DATA d{};
    d.data_in = m_in.data();
    d.input_frames = static_cast<long>(got);
    d.data_out = m_out.data();
    d.output_frames = static_cast<long>(m_out.size());
    d.src_ratio = double(m_analysisRate) / m_rate;
    src_process(static_cast<SRC_STATE*>(m_src), &d);
    // Input the converter did not consume is not kept: the buffer is sized so it consumes all.
    m_outLen = static_cast<std::size_t>(d.output_frames_gen);
    m_outPos = 0;
  }
  return done;
}

namespace {
int outputCallback(const void*, void* out, unsigned long frames, const PaStreamCallbackTimeInfo*,
                   PaStreamCallbackFlags, void* user) {
  auto* p = static_cast<FilePlayer*>(user);
  p->render(static_cast<float*>(out), frames);
  return p->finished() ? paComplete : paContinue;
}
}  // namespace

namespace {
int rendererCallback(const void*, void* out, unsigned long frames, const PaStreamCallbackTimeInfo* time,
                     PaStreamCallbackFlags flags, void* user) {
  auto* d = static_cast<DeviceOutput*>(user);
  double delay = -1;
  if (time && time->outputBufferDacTime > 0 && time->currentTime > 0)
    delay = time->outputBufferDacTime - time->currentTime;
  d->callback(static_cast<float*>(out), frames, delay, (flags & paOutputUnderflow) != 0);
  return paContinue;
}
}  // namespace

DeviceOutput::DeviceOutput(const PortAudioSession& pa, const std::string& name, AudioRenderer& renderer, double rate)
    : m_renderer(renderer) {
  const int dev = pa.find(name, false);
  m_rate = rate > 0 ? rate : Pa_GetDeviceInfo(dev)->defaultSampleRate;
  m_stream = openStream(dev, false, m_rate, &m_channels, &m_name, rendererCallback, this);
  const PaStreamInfo* info = Pa_GetStreamInfo(static_cast<PaStream*>(m_stream));
  m_latency = info ? info->outputLatency : 0.0;
}

DeviceOutput::~DeviceOutput() {
  stop();
  if (m_stream) Pa_CloseStream(static_cast<PaStream*>(m_stream));
}

void DeviceOutput::start() {
  const PaError err = Pa_StartStream(static_cast<PaStream*>(m_stream));
  if (err != paNoError) throw duet::Error("cannot start audio output '" + m_name + "': " + Pa_GetErrorText(err));
}

void DeviceOutput::stop() {
  if (m_stream && Pa_IsStreamActive(static_cast<PaStream*>(m_stream)) == 1) Pa_StopStream(static_cast<PaStream*>(m_stream));
}

void DeviceOutput::callback(float* out, unsigned long frames, double dacDelayS, bool underflow) noexcept {
  m_callbacks.fetch_add(1, std::memory_order_relaxed);
  if (underflow) m_underflows.fetch_add(1, std::memory_order_relaxed);
  // A delay PortAudio cannot tell (or reports as nonsense) falls back to the stream's latency.
  if (!(dacDelayS >= 0 && dacDelayS < 2)) dacDelayS = m_latency;
  m_renderer.renderAudio(out, frames, m_channels, dacDelayS);
}

FilePlayer::FilePlayer(const PortAudioSession& pa, const std::string& name, std::vector<float> interleaved,
                       int channels, double rate)
    : m_data(std::move(interleaved)), m_channels(channels), m_rate(rate) {
  m_stream = openStream(pa.find(name, false), false, rate, &m_outChannels, &m_name, outputCallback, this);
}

FilePlayer::~FilePlayer() {
  if (m_stream) {
    if (Pa_IsStreamActive(static_cast<PaStream*>(m_stream)) == 1) Pa_StopStream(static_cast<PaStream*>(m_stream));
    Pa_CloseStream(static_cast<PaStream*>(m_stream));
  }
}

void FilePlayer::start() {
  const PaError err = Pa_StartStream(static_cast<PaStream*>(m_stream));
  if (err != paNoError) throw duet::Error("cannot start audio output '" + m_name + "': " + Pa_GetErrorText(err));
}

void FilePlayer::render(float* out, unsigned long frames) noexcept {
  std::size_t pos = m_pos.load(std::memory_order_relaxed);
  for (unsigned long i = 0; i < frames; ++i) {
    for (int c = 0; c < m_outChannels; ++c) {
      const int src = std::min(c, m_channels - 1);
      out[i * m_outChannels + c] = pos + src < m_data.size() ? m_data[pos + src] : 0.0f;
    }
    pos += static_cast<std::size_t>(m_channels);
  }
  m_pos.store(std::min(pos, m_data.size()), std::memory_order_relaxed);
}

}  // namespace duet::device
