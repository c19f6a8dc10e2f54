#include "animator/synth/engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace animator::synth {

void fields(duet::config::Visitor& v, EngineConfig& c) {
  v.number("subBlockSeconds", c.subBlockSeconds, {0.0005, 0.005}, "a device buffer is rendered in sub-blocks this long: the timing resolution of violin "
          "events");
  v.number("extraLeadSeconds", c.extraLeadSeconds, {-1, 1}, "added to the measured lead (output latency + the tracker's reported latency); e.g. a "
          "known one-way network delay between two laptops, or the distance from the speakers");
  v.number("clockGain", c.clockGain, {0, 1}, "how fast the output's live clock follows the measured time per buffer (the sample count "
          "carries it in between)");
  v.number("clockResyncSeconds", c.clockResyncSeconds, {0.001, 1}, "a measured time further off than this re-bases the output clock (a stalled device, a new "
          "tracker session)");
  v.number("midiLatencyMs", c.midiLatencyMs, {0, 1000}, "with --midi-out: the external synth's latency from MIDI in to sound out, declared; each "
          "event is sent this much before the live time it is heard at (events that cannot be "
          "are sent at once and counted as late)");
  v.number("midiMarginMs", c.midiMarginMs, {0, 1000}, "with --midi-out and no --device: the engine renders this much further ahead than the "
          "latency and a JACK period need, so that the thread handing the events to JACK may wake "
          "up late (a loaded machine) without any event going out late");
}

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double BlockClock::next(double measured, double bufferS) noexcept {
  if (!m_valid || std::abs(measured - m_pred) > m_resync) {
    if (m_valid) ++m_resyncs;
    m_pred = measured;
    m_valid = true;
  } else {
    m_pred += m_gain * (measured - m_pred);
  }
  const double t = m_pred;
  m_pred += bufferS;
  return t;
}

AudioEngine::AudioEngine(const EngineConfig& cfg, Performer& performer, Synth& synth, double sampleRate,
                         duet::TripleBuffer<Arrival>& latest, duet::SpscRing<OutputChunk>* chunks)
    : m_cfg(cfg),
      m_performer(performer),
      m_synth(synth),
      m_rate(sampleRate),
      m_subBlock(std::clamp(static_cast<int>(std::lround(cfg.subBlockSeconds * sampleRate)), 16,
                            OutputChunk::kMaxFrames)),
      m_latest(latest),
      m_chunks(chunks),
      m_now(&steadySeconds),
      m_clock(cfg.clockGain, cfg.clockResyncSeconds) {}

void AudioEngine::renderAudio(float* out, unsigned long frames, int channels, double dacDelayS) noexcept {
  const double now = m_now();
  if (m_controls) {
    Control c;
    while (m_controls->pop(c)) m_performer.apply(c);
  }
  Arrival a;
  if (m_latest.read(a)) {
    m_arrival = a;
    m_have = true;
    m_performer.onPacket(a.packet);
    if (a.epoch != m_epoch) {  // a new tracker session: its live time starts anew
      m_epoch = a.epoch;
      m_clock.reset();
    }
  }
  if (!m_have) {  // nothing to follow yet: silence, and no clock
    std::fill(out, out + frames * static_cast<unsigned long>(channels), 0.0f);
    if (m_controls) m_controlState.write(m_performer.controls());
    return;
  }
  if (m_stopRequested.load(std::memory_order_relaxed) && !m_stopped) {
    m_performer.stop();
    m_stopped = true;
  }
  const double liveNow = now - m_arrival.offsetS;
  const double measured = liveNow + dacDelayS + m_cfg.extraLeadSeconds + m_performer.controls().leadNudgeS;
  double live = m_clock.next(measured, double(frames) / m_rate);
  m_resyncs.store(m_clock.resyncs(), std::memory_order_relaxed);
  m_lastLead.store(live - liveNow, std::memory_order_relaxed);
  m_offsetForViews.store(m_arrival.offsetS, std::memory_order_relaxed);
  m_startedFlag.store(true, std::memory_order_release);
  unsigned long done = 0;
  while (done < frames) {
    const int n = static_cast<int>(std::min<unsigned long>(static_cast<unsigned long>(m_subBlock), frames - done));
    if (m_stopped) m_synth.render(m_scratch, n);  // tails only: nothing new starts
    else m_performer.renderBlock(live, m_scratch, n);
    if (done == 0) {
      const auto& f = m_performer.follower();
      m_heard.write(Heard{live, m_performer.player().position(), f.tempo(), f.playing() && !m_stopped,
                          static_cast<std::uint64_t>(m_performer.player().notesStarted())});
    }
    for (int i = 0; i < n; ++i) {
      float* o = out + (done + static_cast<unsigned long>(i)) * static_cast<unsigned long>(channels);
      if (channels == 1) {
        o[0] = 0.5f * (m_scratch[2 * i] + m_scratch[2 * i + 1]);
      } else {
        o[0] = m_scratch[2 * i];
        o[1] = m_scratch[2 * i + 1];
        for (int c = 2; c < channels; ++c) o[c] = 0.0f;
      }
    }
    if (m_chunks) {
      OutputChunk c;
      c.liveS = live;
      c.frames = n;
      std::copy(m_scratch, m_scratch + 2 * n, c.stereo);
      if (!m_chunks->push(c)) m_chunksDropped.fetch_add(1, std::memory_order_relaxed);
    }
    live += double(n) / m_rate;
    done += static_cast<unsigned long>(n);
  }
  // The controls' state as this buffer left it (a jump's wait may have ended in it).
  if (m_controls) m_controlState.write(m_performer.controls());
}

}  // namespace animator::synth
