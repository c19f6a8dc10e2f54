// Fuzz target: *sequences* of packets through everything that follows them — encode/decode, the
// receiver's gate, the network thread's hand-over (ArrivalPublisher), the audio engine with
// FluidSynth, the follower and score player, and the recorder's bounds — on a simulated clock.
// The input is a script: a real tracker's stream (advancing, with jitter and gaps) interleaved
// with forged packets (any field set to an extreme, to raw bytes, or to a value that contradicts
// the stream), session changes, time jumps and audio buffers.
// Invariants: nothing throws; every sample rendered is finite and bounded; the violin's position
// is finite; the recorder never holds more than the wall clock allows; a stop releases every note.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "animator/io/recorder.hpp"
#include "animator/synth/engine.hpp"
#include "fuzz_check.hpp"
#include "protocol/v1/codec.hpp"
#include "protocol/v1/gate.hpp"

namespace {
using namespace animator;
using namespace animator::synth;
using protocol::v1::Position;

double g_now = 0;
double fakeNow() { return g_now; }

constexpr int kRate = 22050;
constexpr int kBuffer = 128;

Synth& sharedSynth() {  // one for the whole run: loading a soundfont per input would be all it did
  static Synth* s = [] {
    SynthConfig c;
    c.sampleRate = kRate;
    return new Synth(c, resolveSoundfont("timgm"));
  }();
  return *s;
}

std::vector<ScoreEvent> part() {
  std::vector<ScoreEvent> ev;
  duet::midi::Event program;
  program.kind = duet::midi::EventKind::kProgramChange;
  program.a = 40;
  ev.push_back({0.0, program});
  for (int i = 0; i < 80; ++i) {
    duet::midi::Event on, off;
    on.kind = duet::midi::EventKind::kNoteOn;
    on.a = static_cast<std::uint8_t>(60 + i % 20);
    on.b = 90;
    on.seconds = 0.25 * i;
    off = on;
    off.kind = duet::midi::EventKind::kNoteOff;
    off.b = 0;
    off.seconds = on.seconds + 0.2;
    ev.push_back({on.seconds, on});
    ev.push_back({off.seconds, off});
  }
  return ev;
}

struct Reader {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t byte() { return n ? (--n, *p++) : 0; }
  double raw() {
    std::uint64_t bits = 0;
    for (int i = 0; i < 8; ++i) bits = bits << 8 | byte();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
  }
  double extreme() {
    static const double kValues[] = {0.0, 1e-300, 0.02, 1.0, 16.0, 2000.0, 1e12, 1e308, -1.0, 5e-324, 123.456};
    return kValues[byte() % std::size(kValues)];
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in{data, size};
  g_now = 500.0;
  sharedSynth().allNotesOff();
  Performer perf(FollowerConfig{}, ScorePlayerConfig{}, part(), sharedSynth());
  duet::TripleBuffer<Arrival> latest;
  duet::SpscRing<OutputChunk> chunks(1024);
  duet::SpscRing<SoundedNote> notes(1024);
  AudioEngine engine(EngineConfig{}, perf, sharedSynth(), kRate, latest, &chunks);
  engine.setClock(&fakeNow);
  ArrivalPublisher publisher(latest);
  protocol::v1::Gate gate;
  io::Recorder recorder(io::RecorderConfig{kRate, 0.02, 1.0}, chunks, notes);
  const double start = g_now;

  Position real;
  std::memcpy(real.session.data(), "00000000000000aa", 16);
  real.state = protocol::v1::TrackerState::kTracking;
  real.tempoRatio = 1.0;
  real.confidence = 0.9;
  double offset = 490.0;  // local time of live time 0
  std::vector<float> buf(2 * kBuffer);
  auto deliver = [&](const Position& p, double arrival) {
    std::string datagram;
    try {
      datagram = protocol::v1::encode(p);
    } catch (const std::exception&) {
      return;  // a sender could not send it (too long, out of range)
    }
    const auto d = protocol::v1::decode(datagram);
    if (!d.ok()) return;
    const auto j = gate.observe(d.position, arrival);
    if (j.verdict == protocol::v1::Gate::Verdict::kAccept) publisher.publish(d.position, arrival, j.jumpFollowed);
  };
  auto render = [&](int buffers) {
    for (int b = 0; b < buffers; ++b) {
      g_now += double(kBuffer) / kRate;
      engine.renderAudio(buf.data(), kBuffer, 2, 0.005);
      for (float x : buf) FUZZ_CHECK(std::isfinite(x) && std::abs(x) < 64.0f);
      Heard h;
      if (engine.heard(h)) FUZZ_CHECK(std::isfinite(h.refS) && std::isfinite(h.tempo));
      FUZZ_CHECK(std::isfinite(perf.player().position()));
      recorder.drain(g_now - start);
      FUZZ_CHECK(double(recorder.written()) <= (g_now - start + 1.0) * kRate + 1);
    }
  };

  for (int steps = 0; in.n > 0 && steps < 2000; ++steps) {
    switch (in.byte() % 8) {
      case 0:
      case 1: {  // the real tracker: the next packet, 1-20 ms in transit
        real.seq += 1;
        real.liveS += 0.02;
        real.refS += 0.02 * real.tempoRatio;
        deliver(real, offset + real.liveS + 0.001 + 0.019 * (in.byte() / 255.0));
        render(1 + in.byte() % 4);
        break;
      }
      case 2: {  // a forged copy with one field set to an extreme or to raw bytes
        Position f = real;
        f.seq += 1;
        const std::uint8_t field = in.byte();
        const double v = field & 0x80 ? in.raw() : in.extreme();
        switch (field % 10) {
          case 0: f.liveS = v; break;
          case 1: f.refS = v; break;
          case 2: f.tempoRatio = v; break;
          case 3: f.latencyS = v; break;
          case 4: f.rehearsalS = v; break;
          case 5: f.refBeats = v; break;
          case 6: f.confidence = v; break;
          case 7: f.seq = real.seq + (std::uint64_t{in.byte()} << (in.byte() % 63)); break;
          case 8: f.state = static_cast<protocol::v1::TrackerState>(in.byte() % 3); break;
          case 9: f.session[in.byte() % 16] = "0123456789abcdef"[in.byte() % 16]; break;
        }
        deliver(f, offset + real.liveS + 0.002);
        break;
      }
      case 3:  // the tracker restarts: a new session from live time 0
        real.session[15] = "0123456789abcdef"[in.byte() % 16];
        real.seq = 0;
        offset = g_now + 0.001;
        real.liveS = 0;
        break;
      case 4:  // the tracker's position really jumps (a restart of the pianist, a skip)
        real.refS = std::max(0.0, real.refS + (in.byte() - 128) * 0.5);
        break;
      case 5:  // the tempo changes
        real.tempoRatio = 0.25 + in.byte() / 64.0;
        break;
      case 6:  // an outage: nothing arrives for a while, the audio goes on
        render(in.byte() % 64);
        real.liveS += (in.byte() % 64) * 0.02;
        break;
      case 7:  // the receive clock jumps (the machine stalled)
        g_now += in.byte() * 0.01;
        break;
    }
  }
  // A stop releases every note, whatever came before.
  engine.requestStop();
  render(4);
  FUZZ_CHECK(perf.player().sounding() == 0);
  recorder.drain(g_now - start);
  return 0;
}
