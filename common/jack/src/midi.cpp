#include "common/jack/midi.hpp"

#include <jack/jack.h>
#include <jack/midiport.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>

#include "client.hpp"
#include "common/error.hpp"

namespace duet::jack {

int channelMessageSize(std::uint8_t status) noexcept {
  switch (status & 0xF0) {
    case 0x80: case 0x90: case 0xA0: case 0xB0: case 0xE0: return 3;
    case 0xC0: case 0xD0: return 2;
    default: return 0;
  }
}

namespace {
jack_client_t* C(void* p) { return static_cast<jack_client_t*>(p); }
jack_port_t* P(void* p) { return static_cast<jack_port_t*>(p); }
}  // namespace

MidiPorts::MidiPorts(const MidiPortsConfig& cfg)
    : m_inRing(cfg.ringEvents), m_outRing(cfg.ringEvents), m_waiting(cfg.ringEvents) {
  auto* c = detail::openClient(cfg.client, &MidiPorts::process, &MidiPorts::xrun, &MidiPorts::onShutdown, this);
  if (!cfg.inPort.empty()) m_in = detail::registerPort(c, cfg.client, cfg.inPort, JACK_DEFAULT_MIDI_TYPE, JackPortIsInput);
  if (!cfg.outPort.empty()) m_out = detail::registerPort(c, cfg.client, cfg.outPort, JACK_DEFAULT_MIDI_TYPE, JackPortIsOutput);
  m_client = c;
  m_epochFrames.store(jack_frame_time(C(m_client)), std::memory_order_release);
  detail::activate(c, cfg.client);  // the process callback may run from here on: m_client is set
}

MidiPorts::~MidiPorts() {
  if (m_client) {
    if (!shutdown()) jack_deactivate(C(m_client));
    jack_client_close(C(m_client));
  }
}

std::string MidiPorts::clientName() const { return jack_get_client_name(C(m_client)); }
std::string MidiPorts::inPortName() const { return m_in ? jack_port_name(P(m_in)) : ""; }
std::string MidiPorts::outPortName() const { return m_out ? jack_port_name(P(m_out)) : ""; }
double MidiPorts::sampleRate() const { return jack_get_sample_rate(C(m_client)); }
std::uint32_t MidiPorts::bufferFrames() const { return jack_get_buffer_size(C(m_client)); }

std::uint64_t MidiPorts::unwrap(std::uint32_t frame) const noexcept {
  const std::uint64_t base = m_epochFrames.load(std::memory_order_acquire);
  const std::uint64_t high = base & ~std::uint64_t(0xFFFFFFFFu);
  std::uint64_t v = high | frame;
  constexpr std::uint64_t kHalf = std::uint64_t(1) << 31, kWrap = std::uint64_t(1) << 32;
  if (v + kHalf < base) v += kWrap;
  else if (v > base + kHalf && v >= kWrap) v -= kWrap;
  return v;
}

std::uint64_t MidiPorts::now() const { return unwrap(jack_frame_time(C(m_client))); }

std::uint32_t MidiPorts::inLatency() const {
  if (!m_in) return 0;
  jack_latency_range_t r{};
  jack_port_get_latency_range(P(m_in), JackCaptureLatency, &r);
  return r.max;
}

std::uint32_t MidiPorts::outLatency() const {
  if (!m_out) return 0;
  jack_latency_range_t r{};
  jack_port_get_latency_range(P(m_out), JackPlaybackLatency, &r);
  return r.max;
}

void MidiPorts::connect(const std::string& from, const std::string& to) { detail::connect(C(m_client), from, to); }

std::size_t MidiPorts::read(MidiEvent* out, std::size_t max) noexcept { return m_inRing.pop(out, max); }

bool MidiPorts::send(const MidiEvent& e) noexcept {
  if (m_outRing.push(e)) return true;
  m_dropped.fetch_add(1, std::memory_order_relaxed);
  return false;
}

std::size_t MidiPorts::pending() const noexcept {
  return m_outRing.available() + m_waitingShown.load(std::memory_order_relaxed);
}

int MidiPorts::process(std::uint32_t frames, void* self) {
  auto* m = static_cast<MidiPorts*>(self);
  const std::uint64_t first = m->unwrap(jack_last_frame_time(C(m->m_client)));
  m->m_epochFrames.store(first, std::memory_order_release);
  if (m->m_in) m->processIn(frames, first);
  if (m->m_out) m->processOut(frames, first);
  return 0;
}

void MidiPorts::processIn(std::uint32_t frames, std::uint64_t first) noexcept {
  void* buf = jack_port_get_buffer(P(m_in), frames);
  const std::uint32_t n = jack_midi_get_event_count(buf);
  for (std::uint32_t i = 0; i < n; ++i) {
    jack_midi_event_t ev;
    if (jack_midi_event_get(&ev, buf, i) != 0 || ev.size == 0) continue;
    const int size = channelMessageSize(ev.buffer[0]);
    if (size == 0 || static_cast<std::size_t>(size) > ev.size) continue;  // sysex, clock, active sensing
    MidiEvent e;
    e.frame = first + ev.time;
    e.size = static_cast<std::uint8_t>(size);
    for (int k = 0; k < size; ++k) e.data[k] = ev.buffer[k];
    m_received.fetch_add(1, std::memory_order_relaxed);
    if (!m_inRing.push(e)) m_dropped.fetch_add(1, std::memory_order_relaxed);
  }
}

void MidiPorts::processOut(std::uint32_t frames, std::uint64_t first) noexcept {
  void* buf = jack_port_get_buffer(P(m_out), frames);
  jack_midi_clear_buffer(buf);
  // Take what was queued into the waiting list, kept sorted by frame (events come nearly in
  // order: an insertion from the back is short).
  MidiEvent e;
  while (m_waitingCount < m_waiting.size() && m_outRing.pop(&e, 1) == 1) {
    std::size_t at = m_waitingCount++;
    while (at > 0 && m_waiting[at - 1].frame > e.frame) {
      m_waiting[at] = m_waiting[at - 1];
      --at;
    }
    m_waiting[at] = e;
  }
  std::size_t done = 0;
  for (; done < m_waitingCount; ++done) {
    const MidiEvent& w = m_waiting[done];
    if (w.frame >= first + frames) break;
    std::uint32_t offset = 0;
    if (w.frame >= first) offset = static_cast<std::uint32_t>(w.frame - first);
    else m_late.fetch_add(1, std::memory_order_relaxed);
    if (jack_midi_event_write(buf, offset, w.data, w.size) == 0) m_sent.fetch_add(1, std::memory_order_relaxed);
    else m_dropped.fetch_add(1, std::memory_order_relaxed);
  }
  if (done > 0) {
    std::copy(m_waiting.begin() + static_cast<long>(done), m_waiting.begin() + static_cast<long>(m_waitingCount), m_waiting.begin());
    m_waitingCount -= done;
  }
  m_waitingShown.store(m_waitingCount, std::memory_order_relaxed);
}

int MidiPorts::xrun(void* self) {
  static_cast<MidiPorts*>(self)->m_xruns.fetch_add(1, std::memory_order_relaxed);
  return 0;
}

void MidiPorts::onShutdown(void* self) { static_cast<MidiPorts*>(self)->m_shutdown.store(true, std::memory_order_release); }

}  // namespace duet::jack
