#include "animator/io/midi_output.hpp"

#include <chrono>

#include "common/log.hpp"

namespace animator::io {

namespace {
duet::jack::MidiPortsConfig portsConfig() {
  duet::jack::MidiPortsConfig c;
  c.client = "duet-animator";
  c.outPort = "violin_midi";
  c.ringEvents = 8192;
  return c;
}
}  // namespace

MidiOutput::MidiOutput(const std::string& connectTo, double latencySeconds, std::function<double()> liveNow)
    : m_ports(portsConfig()), m_tap(8192), m_scheduler(latencySeconds), m_liveNow(std::move(liveNow)), m_latency(latencySeconds) {
  if (!connectTo.empty()) m_ports.connect(m_ports.outPortName(), connectTo);
}

MidiOutput::~MidiOutput() {
  m_stop = true;
  if (m_thread.joinable()) m_thread.join();
}

void MidiOutput::start() {
  m_thread = std::thread([this] {
    while (!m_stop.load(std::memory_order_acquire)) {
      drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
}

void MidiOutput::queue(const synth::ScheduledMidi& m) noexcept {
  duet::jack::MidiEvent j;
  j.frame = m.frame;
  j.size = m.size;
  for (int i = 0; i < 3; ++i) j.data[i] = m.data[i];
  ++m_events;
  if (!m_ports.send(j)) ++m_queueFull;
}

void MidiOutput::drain() noexcept {
  synth::MidiOutEvent e;
  // Both clocks read once, at one instant, for all the events taken now: notes of one chord
  // keep one frame and their order. The pair is read again if the thread was preempted between
  // the two reads (the JACK clock moved on by more than 0.2 ms): a late pair shifts every event.
  const double rate = m_ports.sampleRate();
  double liveNow = 0;
  std::uint64_t frameNow = 0;
  for (int attempt = 0; attempt < 8; ++attempt) {
    const std::uint64_t before = m_ports.now();
    liveNow = m_liveNow();
    frameNow = m_ports.now();
    if (frameNow - before <= static_cast<std::uint64_t>(0.0002 * rate)) break;
  }
  while (m_tap.pop(&e, 1) == 1) {
    m_scheduler.take(e, liveNow, frameNow, rate, [this](const synth::ScheduledMidi& m) { queue(m); });
  }
}

void MidiOutput::finish(double timeoutS) {
  m_stop = true;
  if (m_thread.joinable()) m_thread.join();
  drain();
  m_hangingAtEnd = m_scheduler.sounding();
  m_scheduler.releaseAll(m_ports.now(), [this](const synth::ScheduledMidi& m) { queue(m); });
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeoutS);
  while (m_ports.pending() > 0 && !m_ports.shutdown() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (m_ports.pending() > 0) duet::log::warn("midi-out: " + std::to_string(m_ports.pending()) + " events not sent at the end");
}

nlohmann::json MidiOutput::stats() const {
  return {{"port", m_ports.outPortName()},
          {"latency_ms", m_latency * 1000},
          {"events", m_events},
          {"sent", m_ports.sent()},
          {"note_ons", m_scheduler.noteOns()},
          {"note_offs", m_scheduler.noteOffs()},
          {"released", m_scheduler.released()},
          {"sounding_at_end", m_hangingAtEnd},
          {"late", m_scheduler.late() + m_ports.late()},
          {"dropped", m_ports.dropped() + m_queueFull},
          {"xruns", m_ports.xruns()},
          {"server_lost", m_ports.shutdown()}};
}

}  // namespace animator::io
