#include "tracker/io/runner.hpp"
#include <algorithm>

#include <charconv>
#include <chrono>
#include <string_view>
#include <array>
#include <exception>
#include <thread>

#include "common/error.hpp"
#include "common/log.hpp"
#include "common/spsc_ring.hpp"

namespace tracker::io {
using Clock = std::chrono::steady_clock;

TraceWriter::TraceWriter(const std::filesystem::path& path) : m_path(path) {
  m_file = std::fopen(path.c_str(), "w");
  if (!m_file) throw duet::Error(path.string() + ": cannot write trace");
  std::fputs("live_s,rehearsal_s,reference_s,tempo,state,reference_beats,tempo_bpm,confidence,cost\n", m_file);
}

TraceWriter::~TraceWriter() {
  if (m_file) std::fclose(m_file);
}

void TraceWriter::write(const Estimate& e) {
  // std::to_chars writes what printf's %.Nf does, several times faster (the trace was 4% of an
  // offline run); a value too long for the line (never in practice) takes the printf path.
  char line[320];
  char* p = line;
  char* const end = line + sizeof line;
  bool ok = true;
  auto num = [&](double v, int precision) {
    const auto r = std::to_chars(p, end - 1, v, std::chars_format::fixed, precision);
    ok = ok && r.ec == std::errc{};
    if (ok) {
      p = r.ptr;
      *p++ = ',';
    }
  };
  num(e.liveS, 3);
  num(e.rehearsalS, 4);
  num(e.refS, 4);
  num(e.tempoRatio, 4);
  const std::string_view state = toString(e.state);
  if (ok && end - p > static_cast<std::ptrdiff_t>(state.size() + 1)) {
    p = std::copy(state.begin(), state.end(), p);
    *p++ = ',';
  } else {
    ok = false;
  }
  num(e.refBeats, 4);
  num(e.tempoBpm, 2);
  num(e.confidence, 3);
  num(e.cost, 4);
  if (ok) {
    p[-1] = '\n';
    std::fwrite(line, 1, static_cast<std::size_t>(p - line), m_file);
  } else {
    std::fprintf(m_file, "%.3f,%.4f,%.4f,%.4f,%s,%.4f,%.2f,%.3f,%.4f\n", e.liveS, e.rehearsalS, e.refS, e.tempoRatio,
                 toString(e.state), e.refBeats, e.tempoBpm, e.confidence, e.cost);
  }
}

protocol::v1::Position toPacket(const Estimate& e, const std::array<char, 17>& session, std::uint64_t seq) {
  protocol::v1::Position p;
  p.seq = seq;
  p.session = session;
  p.sentNs = std::chrono::duration_cast<std::chrono::nanoseconds>(
                 std::chrono::system_clock::now().time_since_epoch())
                 .count();
  p.liveS = e.liveS;
  p.rehearsalS = e.rehearsalS;
  p.refS = e.refS;
  p.refBeats = e.refBeats;
  p.tempoRatio = e.tempoRatio;
  p.tempoBpm = e.tempoBpm;
  p.state = static_cast<protocol::v1::TrackerState>(e.state);
  p.confidence = e.confidence;
  return p;
}

Outlet::Outlet(TraceWriter* trace, protocol::udp::Sender* sender)
    : m_trace(trace), m_sender(sender), m_session(protocol::v1::makeSessionId()) {}

void Outlet::takeCue(const std::function<bool(double)>& apply) {
  protocol::v1::Cue c;
  if (!m_cues || !m_cues->read(c)) return;
  char what[96];
  std::snprintf(what, sizeof what, "%.2f s (bar %d)", c.refS, c.bar);
  if (apply(c.refS)) duet::log::info(std::string("cue: the pianist is at ") + what + ": tracking from there");
  else duet::log::warn(std::string("cue: ") + what + " is not within the piece: ignored");
}

void Outlet::emit(const Estimate& e, RunStats& stats, double ageS, double computeS) {
  stats.computeMicros.push_back(computeS * 1e6);
  ++stats.frames;
  if (m_trace) m_trace->write(e);
  if (m_sender) {
    auto packet = toPacket(e, m_session, m_seq++);
    // How long ago the live instant happened: the hop's age when it was taken, plus the work.
    if (ageS >= 0) packet.latencyS = std::clamp(ageS + computeS, 0.0, 10.0);
    packet.inputDb = std::clamp(e.levelDb, -200.0, 20.0);
    if (m_sender->send(packet)) ++stats.packetsSent;
    else ++stats.sendFailures;
  }
  if (m_observer && stats.frames % static_cast<std::uint64_t>(m_observeEvery) == 0) m_observer(e);
}

Runner::Runner(Tracker& tracker, TraceWriter* trace, protocol::udp::Sender* sender)
    : m_tracker(tracker), m_out(trace, sender) {}

void Runner::handleHop(const float* hop, RunStats& stats, double ageS) {
  m_out.takeCue([this](double refS) { return m_tracker.cue(refS); });
  const auto t0 = Clock::now();
  const Estimate& e = m_tracker.process(hop);
  m_out.emit(e, stats, ageS, std::chrono::duration<double>(Clock::now() - t0).count());
}

RunStats Runner::runOffline(const std::vector<float>& samples, const std::atomic<bool>& stop) {
  RunStats stats;
  const std::size_t hop = static_cast<std::size_t>(m_tracker.hopSamples());
  stats.computeMicros.reserve(samples.size() / hop + 1);
  const auto start = Clock::now();
  for (std::size_t pos = 0; pos + hop <= samples.size() && !stop; pos += hop) handleHop(&samples[pos], stats, -1);
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames * hop) / m_tracker.sampleRate();
  return stats;
}

RunStats Runner::runOffline(duet::audio::MonoReader& reader, std::size_t leadInSamples, const std::atomic<bool>& stop) {
  RunStats stats;
  const std::size_t hop = static_cast<std::size_t>(m_tracker.hopSamples());
  const double rate = m_tracker.sampleRate();
  // The header's length is a hint (a forged one may claim anything): at most 6 hours reserved.
  stats.computeMicros.reserve(static_cast<std::size_t>(
      std::min((reader.headerSeconds() * rate + double(leadInSamples)) / double(hop), 6 * 3600.0 * rate / double(hop))) + 1);
  duet::SpscRing<float> ring(std::size_t(1) << 20);  // 47 s at 22.05 kHz
  std::atomic<bool> done{false}, quit{false};
  std::exception_ptr error;
  const auto start = Clock::now();
  std::thread producer([&] {
    try {
      std::vector<float> buf(std::size_t(1) << 14);
      auto pushAll = [&](std::size_t n) {
        std::size_t at = 0;
        while (at < n && !quit.load(std::memory_order_relaxed)) {
          at += ring.push(buf.data() + at, n - at);
          if (at < n) std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
      };
      for (std::size_t zeros = leadInSamples; zeros > 0 && !quit;) {
        const std::size_t n = std::min(zeros, buf.size());
        std::fill_n(buf.begin(), n, 0.f);
        pushAll(n);
        zeros -= n;
      }
      while (!quit) {
        const std::size_t n = reader.read(buf.data(), buf.size());
        if (n == 0) break;
        pushAll(n);
      }
    } catch (...) {
      error = std::current_exception();
    }
    done.store(true, std::memory_order_release);
  });
  std::vector<float> buf(hop);
  std::size_t have = 0;
  while (!stop) {
    have += ring.pop(buf.data() + have, hop - have);
    if (have == hop) {
      handleHop(buf.data(), stats, -1);
      have = 0;
      continue;
    }
    // Every push happened before `done`: an empty ring after it is the end.
    if (done.load(std::memory_order_acquire) && ring.available() == 0) break;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  quit = true;
  producer.join();
  if (error) std::rethrow_exception(error);
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames * hop) / rate;
  return stats;
}

RunStats Runner::runRealtime(const std::vector<float>& samples, const std::atomic<bool>& stop) {
  RunStats stats;
  const std::size_t hop = static_cast<std::size_t>(m_tracker.hopSamples());
  const double rate = m_tracker.sampleRate();
  stats.computeMicros.reserve(samples.size() / hop + 1);
  // The ring holds 2 s: the player (standing in for the device callback) never blocks.
  duet::SpscRing<float> ring(static_cast<std::size_t>(rate * 2));
  std::atomic<bool> playerDone{false};
  std::atomic<std::uint64_t> overruns{0};
  const auto start = Clock::now();
  std::thread player([&] {
    std::size_t pos = 0;
    std::uint64_t block = 0;
    while (pos < samples.size() && !stop) {
      const std::size_t n = std::min(hop, samples.size() - pos);
      ++block;
      std::this_thread::sleep_until(start + std::chrono::duration<double>(double(block * hop) / rate));
      const std::size_t pushed = ring.push(&samples[pos], n);
      if (pushed < n) overruns += n - pushed;
      pos += n;
    }
    playerDone = true;
  });
  std::vector<float> buf(hop);
  std::size_t have = 0;
  while (!stop) {
    have += ring.pop(buf.data() + have, hop - have);
    if (have == hop) {
      // The player released this hop's last sample at start + its live time.
      const double liveEnd = double((stats.frames + 1) * hop) / rate;
      handleHop(buf.data(), stats, std::chrono::duration<double>(Clock::now() - start).count() - liveEnd);
      have = 0;
      continue;
    }
    if (playerDone && ring.available() == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  player.join();
  stats.overruns = overruns;
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames * hop) / rate;
  return stats;
}

RunStats Runner::runDevice(duet::device::DeviceInput& device, const std::atomic<bool>& stop, double maxSeconds) {
  return runLive(device, stop, maxSeconds);
}

RunStats Runner::runDevice(duet::jack::JackInput& input, const std::atomic<bool>& stop, double maxSeconds) {
  return runLive(input, stop, maxSeconds);
}

template <class Input>
RunStats Runner::runLive(Input& device, const std::atomic<bool>& stop, double maxSeconds) {
  RunStats stats;
  const std::size_t hop = static_cast<std::size_t>(m_tracker.hopSamples());
  const double rate = m_tracker.sampleRate();
  const std::size_t maxFrames = maxSeconds > 0 ? static_cast<std::size_t>(maxSeconds * rate / hop) : 0;
  stats.computeMicros.reserve(maxFrames ? maxFrames : 1 << 20);
  std::vector<float> buf(hop);
  std::size_t have = 0;
  const auto start = Clock::now();
  device.start();
  const double inputLatency = device.inputLatency();
  while (!stop && (maxFrames == 0 || stats.frames < maxFrames)) {
    if constexpr (requires { device.lost(); }) {
      if (device.lost()) {
        stats.inputLost = true;
        break;
      }
    }
    have += device.read(buf.data() + have, hop - have);
    if (have == hop) {
      // The device delivered this hop's last sample its input latency after it sounded.
      handleHop(buf.data(), stats, inputLatency);
      have = 0;
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  device.stop();
  stats.overruns = device.overruns();
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames * hop) / rate;
  return stats;
}

}  // namespace tracker::io

namespace tracker::io {

std::vector<NoteOn> performanceNotes(const duet::midi::File& f, int channel) {
  std::vector<NoteOn> out;
  for (const auto& t : f.tracks) {
    if (t.playsDrums()) continue;
    for (const auto& n : t.notes)
      if (channel < 0 || n.channel == channel) out.push_back({n.onSeconds, n.pitch, n.velocity});
  }
  std::stable_sort(out.begin(), out.end(), [](const NoteOn& a, const NoteOn& b) { return a.liveS < b.liveS; });
  return out;
}

SymbolicRunner::SymbolicRunner(SymbolicTracker& tracker, TraceWriter* trace, protocol::udp::Sender* sender, double frameSeconds)
    : m_tracker(tracker), m_out(trace, sender), m_frameSeconds(frameSeconds) {}

void SymbolicRunner::frame(double liveS, RunStats& stats, double ageS) {
  m_out.takeCue([this](double refS) { return m_tracker.cue(refS); });
  const auto t0 = Clock::now();
  const Estimate& e = m_tracker.frame(liveS);
  m_out.emit(e, stats, ageS, std::chrono::duration<double>(Clock::now() - t0).count());
}

RunStats SymbolicRunner::runNotes(const std::vector<NoteOn>& notes, double leadInSeconds, bool realtime,
                                  const std::atomic<bool>& stop) {
  RunStats stats;
  const double end = leadInSeconds + (notes.empty() ? 0.0 : notes.back().liveS) + 2.0;
  stats.computeMicros.reserve(static_cast<std::size_t>(end / m_frameSeconds) + 2);
  std::size_t next = 0;
  const auto start = Clock::now();
  for (std::uint64_t k = 1; !stop; ++k) {
    const double f = double(k) * m_frameSeconds;
    if (f > end + 1e-9) break;
    if (realtime) std::this_thread::sleep_until(start + std::chrono::duration<double>(f));
    const auto t0 = Clock::now();
    while (next < notes.size() && notes[next].liveS + leadInSeconds <= f) {
      m_tracker.noteOn(notes[next].liveS + leadInSeconds, notes[next].pitch, notes[next].velocity);
      ++next;
      ++stats.notes;
    }
    const double ageS = realtime ? std::chrono::duration<double>(t0 - start).count() - f : -1.0;
    frame(f, stats, realtime ? std::max(0.0, ageS) : -1.0);
  }
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames) * m_frameSeconds;
  return stats;
}

RunStats SymbolicRunner::runJack(duet::jack::MidiPorts& ports, int channel, const std::atomic<bool>& stop, double maxSeconds) {
  RunStats stats;
  const double rate = ports.sampleRate();
  const std::uint64_t first = ports.now();
  const double inputLatency = ports.inLatency() / rate;
  const auto start = Clock::now();
  stats.computeMicros.reserve(maxSeconds > 0 ? static_cast<std::size_t>(maxSeconds / m_frameSeconds) + 2 : 1 << 20);
  std::array<duet::jack::MidiEvent, 256> events;
  for (std::uint64_t k = 1; !stop; ++k) {
    std::this_thread::sleep_until(start + std::chrono::duration<double>(double(k) * m_frameSeconds));
    if (ports.shutdown()) {
      stats.inputLost = true;
      break;
    }
    const std::uint64_t now = ports.now();
    const double liveS = double(now - std::min(now, first)) / rate;
    for (std::size_t n; (n = ports.read(events.data(), events.size())) > 0;)
      for (std::size_t i = 0; i < n; ++i) {
        const auto& e = events[i];
        const bool on = (e.data[0] & 0xF0) == 0x90 && e.size == 3 && e.data[2] > 0;
        if (!on || (channel >= 0 && (e.data[0] & 0x0F) != channel)) continue;
        const double t = e.frame > first ? double(e.frame - first) / rate : 0.0;
        m_tracker.noteOn(std::min(t, liveS), e.data[1], e.data[2]);
        ++stats.notes;
      }
    frame(liveS, stats, inputLatency);
    if (maxSeconds > 0 && liveS >= maxSeconds) break;
  }
  stats.wallSeconds = std::chrono::duration<double>(Clock::now() - start).count();
  stats.audioSeconds = double(stats.frames) * m_frameSeconds;
  return stats;
}

}  // namespace tracker::io
