#pragma once
// The animator's audio engine: what runs inside the output device's callback (or a paced thread
// standing in for one). Per buffer it takes the newest packet from the network thread (a triple
// buffer), works out the live time at which the buffer will be heard, and renders the violin in
// short sub-blocks at that time, so notes sound when the pianist's timing puts them rather than
// one network + buffer + device latency late. Everything it hands out (the rendered audio for
// files, the notes it sounded) goes through lock-free rings to a non-audio thread.
//
// When is a buffer heard, in live time? The network thread's LiveClock gives the local instant
// of live time 0 (from the fastest packet, less the latency the tracker reported). A buffer
// rendered at local time L is heard at L + dacDelay (the device's output latency), i.e. at live
// time L - offset + dacDelay + extraLead. BlockClock smooths that measurement against the
// buffer's own sample count (callbacks wake with jitter; the sample clock does not).
//
// renderAudio() never allocates, locks, logs or waits (see tests/rt).
#include <atomic>
#include <cstdint>

#include "animator/synth/performer.hpp"
#include "common/device/device.hpp"
#include "common/spsc_ring.hpp"
#include "common/triple_buffer.hpp"

namespace animator::synth {

// Smoothed live time of consecutive buffers: follows the measured time with a small gain, and
// jumps to it when they differ by more than resyncSeconds (a new tracker session, a stall).
class BlockClock {
 public:
  BlockClock(double gain, double resyncSeconds) : m_gain(gain), m_resync(resyncSeconds) {}
  // Live time of this buffer's first frame, given the measured one; then advances by the buffer.
  double next(double measuredS, double bufferS) noexcept;
  std::uint64_t resyncs() const { return m_resyncs; }
  void reset() noexcept { m_valid = false; }

 private:
  double m_gain, m_resync;
  bool m_valid = false;
  double m_pred = 0;
  std::uint64_t m_resyncs = 0;
};

struct EngineConfig {
  double subBlockSeconds = 0.0015;   // event timing resolution inside a device buffer
  double extraLeadSeconds = 0.0;     // added to the measured lead (e.g. a known network delay)
  double clockGain = 0.02;           // BlockClock
  double clockResyncSeconds = 0.02;  // BlockClock
  // --midi-out: the external synth's own latency (MIDI in to sound out); its events are sent
  // this much before the live time they are heard at.
  double midiLatencyMs = 0.0;
  // ... and without a device the engine renders this much earlier still than the latency and a
  // JACK period need, for the thread that hands the events to JACK to wake up late.
  double midiMarginMs = 20.0;
};
// Its keys, once (common/config.hpp): part of the animator's "output" section.
void fields(duet::config::Visitor& v, EngineConfig& c);

// What the network thread publishes: the newest packet and the clock offset at that moment.
struct Arrival {
  protocol::v1::Position packet;
  double offsetS = 0;     // local time of live time 0
  std::uint32_t epoch = 0;  // changes when the LiveClock was re-based (new session)
};

// The network side of the hand-over, run for every accepted packet: keeps the LiveClock and
// publishes the packet with the clock's offset; a re-based clock (a new tracker session) gets
// a new epoch, so the engine starts the new session's live time afresh. Not for the audio thread.
class ArrivalPublisher {
 public:
  explicit ArrivalPublisher(duet::TripleBuffer<Arrival>& latest) : m_latest(latest) {}
  // Returns true when the clock was re-based (a new tracker session, or `rebase`: the receiver
  // followed a confirmed change of the stream), not for the very first packet.
  bool publish(const protocol::v1::Position& p, double localArrivalS, bool rebase = false) noexcept {
    const bool rebased = m_clock.observe(p, localArrivalS, rebase);
    const bool changed = rebased && m_any;
    if (changed) ++m_epoch;
    m_any = true;
    m_latest.write(Arrival{p, m_clock.offset(), m_epoch});
    return changed;
  }
  const LiveClock& clock() const { return m_clock; }

 private:
  duet::TripleBuffer<Arrival>& m_latest;
  LiveClock m_clock;
  std::uint32_t m_epoch = 0;
  bool m_any = false;
};

// Where the violin is, for the picture: the score place of the last buffer's start and the live
// time it is heard at, with the tempo to extrapolate to any instant.
struct Heard {
  double liveS = 0, refS = 0, tempo = 0;
  bool playing = false;
  std::uint64_t notesStarted = 0;  // violin notes begun so far
};

// Rendered audio, as heard, for writers (a file of the violin, the duet recording).
struct OutputChunk {
  static constexpr int kMaxFrames = 256;
  double liveS = 0;  // live time of the first frame
  int frames = 0;
  float stereo[2 * kMaxFrames];
};

class AudioEngine final : public duet::device::AudioRenderer {
 public:
  AudioEngine(const EngineConfig& cfg, Performer& performer, Synth& synth, double sampleRate,
              duet::TripleBuffer<Arrival>& latest, duet::SpscRing<OutputChunk>* chunks);
  void renderAudio(float* out, unsigned long frames, int channels, double dacDelayS) noexcept override;
  // The local clock the engine reads (steady clock seconds); tests replace it.
  void setClock(double (*now)()) { m_now = now; }
  // The operator's controls: applied at the start of each buffer (and before the first packet).
  void setControls(ControlQueue* queue) { m_controls = queue; }
  // The newest state the controls left (a status reader; published every buffer).
  bool controls(ControlState& out) { return m_controlState.read(out); }
  // Asks the engine to release every note at the next buffer and keep rendering the tails.
  void requestStop() noexcept { m_stopRequested.store(true); }

  bool started() const { return m_startedFlag.load(std::memory_order_acquire); }
  std::uint64_t chunksDropped() const { return m_chunksDropped.load(); }
  std::uint64_t clockResyncs() const { return m_resyncs.load(); }
  double lastLeadS() const { return m_lastLead.load(); }  // live time heard - live time now
  // The newest Heard (a render thread reads it; the audio thread publishes one per buffer).
  bool heard(Heard& out) { return m_heard.read(out); }
  // Live time now on the engine's clock (the network thread's offset), for the picture.
  double liveNow() const { return m_now() - m_offsetForViews.load(std::memory_order_relaxed); }

 private:
  EngineConfig m_cfg;
  Performer& m_performer;
  Synth& m_synth;
  double m_rate;
  int m_subBlock;
  duet::TripleBuffer<Arrival>& m_latest;
  duet::SpscRing<OutputChunk>* m_chunks;
  double (*m_now)();
  BlockClock m_clock;
  Arrival m_arrival{};
  bool m_have = false, m_stopped = false;
  std::uint32_t m_epoch = 0;
  std::atomic<bool> m_stopRequested{false}, m_startedFlag{false};
  std::atomic<std::uint64_t> m_chunksDropped{0}, m_resyncs{0};
  std::atomic<double> m_lastLead{0}, m_offsetForViews{0};
  duet::TripleBuffer<Heard> m_heard;
  ControlQueue* m_controls = nullptr;
  duet::TripleBuffer<ControlState> m_controlState;
  float m_scratch[2 * OutputChunk::kMaxFrames];
};

double steadySeconds();

}  // namespace animator::synth
