#include "animator/io/session.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <array>
#include <cmath>
#include <ctime>
#include <fstream>

#include "animator/console/osc_control.hpp"
#include "animator/console/server.hpp"
#include "animator/io/recorder.hpp"
#include "animator/motion/body.hpp"
#include "animator/render/renderer.hpp"
#include "animator/io/midi_output.hpp"
#include "common/jack/audio.hpp"
#include "animator/synth/engine.hpp"
#include "animator/vmc/vmc.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/device/device.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/spsc_ring.hpp"
#include "common/triple_buffer.hpp"
#include "protocol/udp/cue.hpp"
#include "protocol/udp/udp.hpp"

namespace animator::io {
namespace {
using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

// Between the device and the engine: lets the device open before the engine exists, and lets a
// paced thread take over if the device stops calling back, with a try-lock so the two never
// render at once (lock-free: the loser renders silence).
struct Deferred final : duet::device::AudioRenderer {
  std::atomic<duet::device::AudioRenderer*> target{nullptr};
  std::atomic<bool> deviceLost{false}, busy{false};
  void renderAudio(float* out, unsigned long frames, int channels, double delay) noexcept override {
    render(out, frames, channels, delay, !deviceLost.load(std::memory_order_acquire));
  }
  void render(float* out, unsigned long frames, int channels, double delay, bool allowed) noexcept {
    auto* t = target.load(std::memory_order_acquire);
    if (t && allowed && !busy.exchange(true, std::memory_order_acquire)) {
      t->renderAudio(out, frames, channels, delay);
      busy.store(false, std::memory_order_release);
    } else {
      std::fill(out, out + frames * static_cast<unsigned long>(channels), 0.0f);
    }
  }
};
}  // namespace

void Faults::add(const std::string& thread, const std::string& what) noexcept {
  try {
    duet::log::error(thread + " thread: " + what);
    std::lock_guard<std::mutex> lock(m_mutex);
    m_list.push_back(thread + ": " + what);
  } catch (...) {  // out of memory while reporting: the thread has ended all the same
  }
}

std::vector<std::string> Faults::list() const {
  std::lock_guard<std::mutex> lock(m_mutex);
  return m_list;
}

struct Session::Impl {
  SessionOptions opt;
  Config cfg;
  duet::bundle::Bundle bundle;
  duet::midi::File score;
  std::filesystem::path soundfont;
  int sr = 0;
  Faults faults;

  // Sound.
  std::unique_ptr<duet::device::PortAudioSession> pa;
  Deferred deferred;
  std::unique_ptr<duet::device::DeviceOutput> device;
  std::unique_ptr<synth::Synth> synth;
  std::unique_ptr<synth::Performer> performer;
  std::unique_ptr<duet::SpscRing<synth::OutputChunk>> chunks;
  duet::SpscRing<synth::SoundedNote> notes{1 << 14};
  duet::TripleBuffer<synth::Arrival> latest;
  std::unique_ptr<synth::AudioEngine> engine;
  std::unique_ptr<MidiOutput> midi;  // --midi-out
  std::unique_ptr<duet::jack::AudioPorts> jackOut;  // --jack (destroyed before the engine)
  nlohmann::json jackStats;                         // its counters, kept when it closes
  std::unique_ptr<Recorder> recorder;

  // The stage and VMC.
  std::unique_ptr<avatar::Avatar> avatar;
  std::unique_ptr<motion::Body> body;
  std::unique_ptr<render::Renderer> stage;
  std::unique_ptr<render::CameraDirector> camera;  // the stage window's (phrase boundaries of the violin part)
  std::unique_ptr<vmc::VmcSender> vmc;
  std::uint64_t stageFrames = 0;
  double stageLongestGapS = 0;  // between two drawn frames, once the music has begun
  bool windowClosed = false;

  // Network.
  boost::asio::io_context io;
  std::unique_ptr<synth::ArrivalPublisher> publisher;
  std::unique_ptr<protocol::udp::Receiver> receiver;
  std::atomic<double> lastArrivalS{0.0};
  std::atomic<bool> anyPacket{false};

  // The operator: the console, OSC, cues to the tracker.
  synth::ControlQueue controls;
  std::unique_ptr<console::Bars> bars;
  std::unique_ptr<console::Server> console;
  std::unique_ptr<console::OscControl> osc;
  std::unique_ptr<protocol::udp::CueSender> cueSender;
  std::mutex cueMutex;  // the console's and the OSC thread's jumps
  std::string consoleUrl;
  duet::TripleBuffer<synth::Arrival> statusLatest;  // the newest packet, for the console
  struct RecentNote {
    std::uint64_t seq;
    synth::SoundedNote note;
  };
  std::mutex recentMutex;
  std::array<RecentNote, 16> recent{};
  std::uint64_t recentCount = 0;

  std::pair<int, std::string> command(const console::Command& c, const std::string& from);
  nlohmann::json consoleStatus(const synth::Heard& heard, const synth::ControlState& cs, const synth::Arrival& a);

  // Threads.
  std::thread net, paced, drain;
  std::atomic<bool> audioStop{false};
  std::atomic<std::uint64_t> pacedBuffers{0}, pacedLate{0};
  // Without a device nothing is heard from the paced output, and with --midi-out the MIDI is
  // what sounds: the engine renders this much further ahead, so every event can leave
  // output.midiLatencyMs before it is heard (the violin's file is placed by live time anyway).
  double pacedAheadS = 0;
  Clock::time_point startedAt{};
  bool started = false, stopped = false;

  explicit Impl(const SessionOptions& o)
      : opt(o), cfg(o.config), bundle(duet::bundle::Bundle::open(o.bundle)) {}

  void startPaced() {
    paced = std::thread([this] {
      faults.guard("audio", [this] {
        const int period = std::max(16, static_cast<int>(cfg.pacedPeriodSeconds * sr));
        const double periodS = double(period) / sr;
        std::vector<float> buf(static_cast<std::size_t>(period) * 2);
        const auto step = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(periodS));
        auto next = Clock::now();
        while (!audioStop) {
          // As a device with two buffers: the one rendered now is heard when the current one
          // ends, on a steady sample clock. Woken more than a period late, a device would have
          // played silence meanwhile: the next buffer is heard a period from now (no burst).
          const auto now = Clock::now();
          if (now > next + step) {
            next = now;
            pacedLate.fetch_add(1, std::memory_order_relaxed);
          }
          pacedBuffers.fetch_add(1, std::memory_order_relaxed);
          const double heardIn = seconds(next) + periodS - seconds(now) + pacedAheadS;
          deferred.render(buf.data(), static_cast<unsigned long>(period), 2, std::max(0.0, heardIn), true);
          next += step;
          std::this_thread::sleep_until(next);
        }
      });
    });
  }
};

Session::Session(const SessionOptions& o) {
  if (o.record.has_value() != o.recordPiano.has_value())
    throw duet::UsageError(o.record ? "--record needs --record-piano FILE (the live piano)"
                                    : "--record-piano is only used with --record FILE");
  if (o.idleExitSeconds < 0) throw duet::UsageError("--idle-exit must be >= 0");
  if (!(o.vmcFps >= 1 && o.vmcFps <= 240)) throw duet::UsageError("--vmc-fps must be in [1, 240]");
  if (o.window && (o.windowWidth < 16 || o.windowHeight < 16 || o.windowWidth > 7680 || o.windowHeight > 4320))
    throw duet::UsageError("--window-size must be WxH within 16x16 .. 7680x4320, e.g. 1280x720");
  m = std::make_unique<Impl>(o);
  auto& s = *m;
  const auto& manifest = s.bundle.manifest();
  s.score = duet::midi::read(s.bundle.file(manifest.midi));
  const auto& midi = s.score;
  std::vector<int> parts;
  if (manifest.roles.violinTrack >= 0) parts.push_back(manifest.roles.violinTrack);
  else duet::log::warn("the bundle has no violin part: the animator will stay silent");
  s.soundfont = synth::resolveSoundfont(s.cfg.soundfont);

  // The device decides the sample rate (a JACK server runs at one rate); open it first.
  if (o.jack && o.device) throw duet::UsageError("--device and --jack exclude each other: give one output");
  if (!o.connect.empty() && !o.jack) throw duet::UsageError("--connect is for --jack (the MIDI output connects with --midi-out PORT)");
  if (o.connect.size() > 2) throw duet::UsageError("--connect takes at most two ports (left, right)");
  if (o.jack) {
    s.jackOut = std::make_unique<duet::jack::AudioPorts>("duet-animator", "", "violin_out_L", "violin_out_R", &s.deferred);
    s.cfg.synth.sampleRate = static_cast<int>(s.jackOut->sampleRate());
    if (!o.connect.empty()) {
      s.jackOut->connect(s.jackOut->portName(1), o.connect[0]);
      s.jackOut->connect(s.jackOut->portName(2), o.connect.size() > 1 ? o.connect[1] : o.connect[0]);
    }
  }
  if (o.device) {
    s.pa = std::make_unique<duet::device::PortAudioSession>("duet-animator");
    s.device = std::make_unique<duet::device::DeviceOutput>(*s.pa, *o.device, s.deferred);
    s.cfg.synth.sampleRate = static_cast<int>(s.device->rate());
  }
  s.sr = s.cfg.synth.sampleRate;
  s.synth = std::make_unique<synth::Synth>(s.cfg.synth, s.soundfont);
  s.performer = std::make_unique<synth::Performer>(s.cfg.follower, s.cfg.player, ScorePlayer::eventsOf(midi, parts), *s.synth,
                                                   s.cfg.controls);
  s.chunks = std::make_unique<duet::SpscRing<synth::OutputChunk>>(static_cast<std::size_t>(4.0 * s.sr / 64));  // >= 4 s
  s.performer->setNoteLog(&s.notes);
  const bool toFiles = o.audioOut || o.record;
  s.engine = std::make_unique<synth::AudioEngine>(s.cfg.engine, *s.performer, *s.synth, s.sr, s.latest,
                                                  toFiles ? s.chunks.get() : nullptr);
  s.engine->setControls(&s.controls);
  if (o.midiOut) {
    auto* engine = s.engine.get();
    s.midi = std::make_unique<MidiOutput>(*o.midiOut == "-" ? std::string() : *o.midiOut, s.cfg.engine.midiLatencyMs / 1000.0,
                                          [engine] { return engine->liveNow(); });
    s.performer->setMidiTap(&s.midi->tap());
    // The engine's lead must cover the declared latency, a JACK period and the drain thread's
    // wake-up (output.midiMarginMs: a loaded machine wakes it late).
    const double needed = s.cfg.engine.midiLatencyMs / 1000.0 + s.midi->periodSeconds() + s.cfg.engine.midiMarginMs / 1000.0;
    const double outLatency = s.device ? s.device->outputLatency() : s.jackOut ? s.jackOut->outputLatency() : 0.0;
    if (!s.device && !s.jackOut) s.pacedAheadS = needed;
    else if (outLatency < needed)
      duet::log::warn("midi-out: the audio output plays " + std::to_string(std::lround(outLatency * 1000)) +
                      " ms ahead, less than the " + std::to_string(std::lround(needed * 1000)) +
                      " ms the MIDI needs: its events go out late (without --device the engine plays far enough ahead)");
    duet::log::info("violin MIDI on " + s.midi->portName() + (*o.midiOut == "-" ? std::string(" (not connected)") : " -> " + *o.midiOut) +
                    ", " + std::to_string(s.cfg.engine.midiLatencyMs) + " ms ahead");
  }
  s.recorder = std::make_unique<Recorder>(RecorderConfig{s.sr, s.cfg.engine.clockResyncSeconds, 1.0}, *s.chunks, s.notes);
  if (o.audioOut) s.recorder->openViolin(*o.audioOut);
  if (o.record) s.recorder->openDuet(*o.record, duet::audio::readMono(*o.recordPiano, s.sr));
  if (o.notes) s.recorder->openNotes(*o.notes);

  // The stage window, opened before any thread starts: a missing display is an error with
  // nothing running.
  if (o.window || o.vmc) {
    s.avatar = std::make_unique<avatar::Avatar>(o.avatar ? avatar::loadGltf(*o.avatar, o.boneMap ? avatar::readBoneMap(*o.boneMap) : avatar::BoneMap{}) : avatar::makeDefaultAvatar());
    std::optional<motion::PoseSequence> poses;
    if (!manifest.motion.empty()) poses = motion::readPoseCsv(s.bundle.file(manifest.motion));
    motion::BodyConfig bodyCfg;
    bodyCfg.hands = s.cfg.hands;
    s.body = std::make_unique<motion::Body>(motion::Body::forPiece(s.avatar->rig, midi, manifest.roles.violinTrack, std::move(poses), bodyCfg));
  }
  if (o.window) {
    render::RendererConfig rc;
    rc.width = o.windowWidth;
    rc.height = o.windowHeight;
    rc.window = true;
    rc.vsync = true;
    rc.title = "Duet: " + manifest.title;
    rc.stage = s.cfg.stage;
    s.stage = std::make_unique<render::Renderer>(rc, *s.avatar);
    s.camera = std::make_unique<render::CameraDirector>(render::CameraDirector::forPiece(s.cfg.stage, midi, manifest.roles.violinTrack));
    duet::log::info("stage window open (" + s.stage->glRenderer() + ")");
  }

  // Network: addresses checked before anything is bound.
  auto [host, listenPort] = duet::cli::parseEndpoint(o.listen, "--listen");
  const std::string multicastIf = o.multicastIf.value_or("127.0.0.1");
  if (o.multicastIf) protocol::udp::requireOnMachine(multicastIf, o.allowNetwork, "--multicast-if", "--allow-network");
  const auto listenAt = protocol::udp::resolve(s.io, host, listenPort);
  protocol::udp::requireOnMachine(listenAt, multicastIf, o.allowNetwork, "--listen", "--allow-network");
  if (o.vmc) {
    auto [vhost, vport] = duet::cli::parseEndpoint(*o.vmc, "--vmc");
    if (vport == 0) throw duet::UsageError("--vmc '" + *o.vmc + "': port 0 is not a destination (VMC apps listen on 39539)");
    const auto to = protocol::udp::resolve(s.io, vhost, vport);
    protocol::udp::requireOnMachine(to, multicastIf, o.allowNetwork, "--vmc", "--allow-network");
    s.vmc = std::make_unique<vmc::VmcSender>(s.io, to);
  }
  s.publisher = std::make_unique<synth::ArrivalPublisher>(s.latest);
  s.receiver = std::make_unique<protocol::udp::Receiver>(
      s.io, listenAt,
      [&s](const protocol::v1::Position& p, const protocol::udp::Delivery& d) {
        if (s.publisher->publish(p, d.arrivalS, d.rebased) && d.sessionChanged)
          duet::log::info("tracker session changed: following the new session");
        s.lastArrivalS = d.arrivalS;
        s.anyPacket = true;
        s.statusLatest.write(synth::Arrival{p, s.publisher->clock().offset(), 0});
      },
      multicastIf, s.cfg.gate);
  if (o.key) s.receiver->setKey(protocol::v1::Key::load(*o.key));

  // The operator's console, OSC and the cues: every address checked and bound before anything runs.
  if (o.consoleToken && (o.consoleToken->size() < 8 || o.consoleToken->size() > 128 ||
                         o.consoleToken->find_first_of(" \t\r\n\"'") != std::string::npos))
    throw duet::UsageError("--console-token must be 8 to 128 characters without spaces or quotes");
  if ((o.consoleToken || o.consoleUrlFile) && !o.console) throw duet::UsageError("--console-token and --console-url-file need --console HOST:PORT");
  if (o.console || o.oscControl) s.bars = std::make_unique<console::Bars>(s.score);
  auto handler = [&s](const console::Command& c, const std::string& from) { return s.command(c, from); };
  if (o.trackerControl) {
    auto [chost, cport] = duet::cli::parseEndpoint(*o.trackerControl, "--tracker-control");
    if (cport == 0) throw duet::UsageError("--tracker-control '" + *o.trackerControl + "': port 0 is not a destination");
    const auto to = protocol::udp::resolve(s.io, chost, cport);
    protocol::udp::requireOnMachine(to, multicastIf, o.allowNetwork, "--tracker-control", "--allow-network");
    s.cueSender = std::make_unique<protocol::udp::CueSender>(s.io, to);
    if (o.key) s.cueSender->setKey(protocol::v1::Key::load(*o.key));
  }
  if (o.oscControl) {
    auto [ohost, oport] = duet::cli::parseEndpoint(*o.oscControl, "--osc-control");
    const auto at = protocol::udp::resolve(s.io, ohost, oport);
    protocol::udp::requireOnMachine(at, multicastIf, o.allowNetwork, "--osc-control", "--allow-network");
    s.osc = std::make_unique<console::OscControl>(at, *s.bars, handler);
  }
  if (o.console) {
    auto [chost, cport] = duet::cli::parseEndpoint(*o.console, "--console");
    const auto addr = protocol::udp::resolve(s.io, chost, cport);
    protocol::udp::requireOnMachine(addr.address().to_string(), o.allowNetwork, "--console", "--allow-network");
    const std::string token = o.consoleToken.value_or(console::makeToken());
    nlohmann::json piece;
    piece["title"] = manifest.title;
    piece["duration_s"] = s.score.durationSeconds;
    nlohmann::json barList = nlohmann::json::array();
    for (int b = 1; b <= s.bars->count(); ++b) barList.push_back(nlohmann::json::array({b, s.bars->seconds(b)}));
    piece["bars"] = barList;
    int lo = 127, hi = 0;
    // Each part's notes as [on_s, off_s, key], sorted by onset (the page finds its window by bisection).
    auto notesOf = [&](const std::vector<int>& tracks) {
      std::vector<const duet::midi::Note*> all;
      for (int t : tracks)
        if (t >= 0 && t < static_cast<int>(s.score.tracks.size()))
          for (const auto& n : s.score.tracks[static_cast<std::size_t>(t)].notes) all.push_back(&n);
      std::stable_sort(all.begin(), all.end(), [](auto* a, auto* b) { return a->onSeconds < b->onSeconds; });
      nlohmann::json list = nlohmann::json::array();
      for (const auto* n : all) {
        list.push_back(nlohmann::json::array({std::round(n->onSeconds * 1000) / 1000, std::round(n->offSeconds * 1000) / 1000, int(n->pitch)}));
        lo = std::min(lo, int(n->pitch));
        hi = std::max(hi, int(n->pitch));
      }
      return list;
    };
    piece["piano"] = notesOf(manifest.roles.pianoTracks);
    piece["violin"] = notesOf({manifest.roles.violinTrack});
    piece["key_range"] = nlohmann::json::array({std::min(lo, hi), std::max(lo, hi)});
    const boost::asio::ip::tcp::endpoint at(addr.address(), addr.port());
    s.console = std::make_unique<console::Server>(s.cfg.console, at, token, *s.bars, piece.dump(), handler);
    const std::string urlHost = at.address().is_v6() ? "[" + at.address().to_string() + "]" : at.address().to_string();
    s.consoleUrl = "http://" + urlHost + ":" + std::to_string(s.console->port()) + "/?token=" + token;
    if (o.consoleUrlFile) {
      std::ofstream uf(*o.consoleUrlFile);
      uf << s.consoleUrl << "\n";
      if (!uf.flush()) throw duet::Error(o.consoleUrlFile->string() + ": cannot write the console's URL");
    }
  }
  if (o.portFile) {
    std::ofstream pf(*o.portFile);
    pf << port() << "\n";
    if (!pf.flush()) throw duet::Error(o.portFile->string() + ": cannot write the port file");
  }
}

Session::~Session() {
  if (!m) return;
  if (m->started && !m->stopped) stop(0);
  if (m->deferred.deviceLost) {
    // A device whose server died cannot be closed (PortAudio waits for it for ever): leave it to
    // the process's exit.
    (void)m->device.release();
    (void)m->pa.release();
  }
}

unsigned short Session::port() const { return m->receiver->localEndpoint().port(); }
std::string Session::consoleUrl() const { return m->consoleUrl; }

namespace {
std::string clockTime() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  localtime_r(&t, &tm);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02d:%02d:%02d.%03d", tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return buf;
}
}  // namespace

std::pair<int, std::string> Session::Impl::command(const console::Command& c, const std::string& from) {
  if (!controls.push(c.control)) return {503, "the violin is not taking commands (its audio thread is not running)"};
  std::string done = c.describe();
  if (c.control.kind == synth::ControlKind::kJump && cueSender) {
    std::lock_guard<std::mutex> lock(cueMutex);
    done += cueSender->send(c.control.value, c.bar) ? "; the tracker was cued" : "; the cue to the tracker could not be sent";
  }
  const double wall = started ? std::chrono::duration<double>(Clock::now() - startedAt).count() : 0.0;
  char at[48];
  std::snprintf(at, sizeof at, " at %s (%.2f s into the show)", clockTime().c_str(), wall);
  duet::log::plain("operator: " + done + at + ", from " + from, stderr);  // even with --quiet
  return {200, done};
}

nlohmann::json Session::Impl::consoleStatus(const synth::Heard& heard, const synth::ControlState& cs, const synth::Arrival& a) {
  nlohmann::json st;
  const double wall = std::chrono::duration<double>(Clock::now() - startedAt).count();
  st["t"] = wall;
  const bool any = anyPacket.load();
  const auto& p = a.packet;
  const bool tracking = any && p.state == protocol::v1::TrackerState::kTracking;
  // Live time now on the packets' clock; the pianist's place extrapolated to it (at most 0.5 s:
  // packets that stop do not carry the cursor on for ever).
  const double liveNow = synth::steadySeconds() - a.offsetS;
  const double pianist = p.refS + (tracking ? p.tempoRatio * std::clamp(liveNow - p.liveS, 0.0, 0.5) : 0.0);
  st["state"] = any ? std::string(protocol::v1::toString(p.state)) : std::string("no packets");
  st["live_s"] = any ? liveNow : 0.0;  // the tracker's live time now (the note log's timeline)
  st["ref_s"] = pianist;
  const auto [bar, beat] = score.barBeatAtSeconds(pianist);
  st["bar"] = bar;
  st["beat"] = beat;
  st["tempo_bpm"] = p.tempoBpm;
  st["tempo_ratio"] = p.tempoRatio;
  st["confidence"] = p.confidence;
  st["input_db"] = std::isnan(p.inputDb) ? nlohmann::json(nullptr) : nlohmann::json(p.inputDb);
  const bool moving = heard.playing && !cs.held && !cs.waiting;
  const double violin = cs.waiting ? cs.jumpRefS : moving ? heard.refS + heard.tempo * (liveNow - heard.liveS) : heard.refS;
  const auto [vbar, vbeat] = score.barBeatAtSeconds(std::max(0.0, violin));
  nlohmann::json v;
  v["ref_s"] = std::max(0.0, violin);
  v["bar"] = vbar;
  v["beat"] = vbeat;
  v["playing"] = moving;
  v["lag_ms"] = moving && tracking
                    ? nlohmann::json((pianist - violin) / std::max(p.tempoRatio, 0.05) * 1000.0)
                    : nlohmann::json(nullptr);
  st["violin"] = v;
  st["held"] = cs.held;
  st["muted"] = cs.muted;
  st["waiting"] = cs.waiting;
  st["jump_bar"] = cs.waiting ? score.barBeatAtSeconds(cs.jumpRefS).first : 0;
  st["volume"] = cs.volume;
  st["lead_ms"] = engine->lastLeadS() * 1000;
  st["lead_nudge_ms"] = cs.leadNudgeS * 1000;
  const auto c = receiver->counters();
  st["counters"] = {{"received", c.received}, {"accepted", c.accepted}, {"lost", c.lostBySeqGap},
                    {"rejected", c.toJson()["rejected_by_reason"]}};
  st["notes_started"] = heard.notesStarted;
  nlohmann::json notesJson = nlohmann::json::array();
  {
    std::lock_guard<std::mutex> lock(recentMutex);
    const std::size_t n = std::min<std::uint64_t>(recentCount, recent.size());
    for (std::size_t i = 0; i < n; ++i) {
      const auto& r = recent[(recentCount - n + i) % recent.size()];
      const auto [nb, nbeat] = score.barBeatAtSeconds(r.note.refS);
      notesJson.push_back({r.seq, r.note.liveS, r.note.refS, r.note.key, r.note.velocity, nb, nbeat});
    }
  }
  st["notes"] = notesJson;
  return st;
}
int Session::sampleRate() const { return m->sr; }
const Faults& Session::faults() const { return m->faults; }

void Session::start() {
  auto& s = *m;
  if (s.started) throw duet::Error("the session was already started");
  s.started = true;
  s.startedAt = Clock::now();
  s.receiver->start();
  s.net = std::thread([&s] { s.faults.guard("network", [&s] { s.io.run(); }); });
  s.deferred.target = s.engine.get();
  if (s.midi) s.midi->start();
  if (s.device) {
    s.device->start();
    duet::log::info("playing on '" + s.device->deviceName() + "' at " + std::to_string(s.sr) + " Hz, output latency " +
                    std::to_string(std::lround(s.device->outputLatency() * 1000)) + " ms");
  } else if (s.jackOut) {
    duet::log::info("playing on JACK ports " + s.jackOut->portName(1) + ", " + s.jackOut->portName(2) + " at " + std::to_string(s.sr) +
                    " Hz, output latency " + std::to_string(std::lround(s.jackOut->outputLatency() * 1000)) + " ms" +
                    (s.opt.connect.empty() ? std::string(" (not connected)") : std::string()));
  } else {
    s.startPaced();
  }
  const auto bound = s.receiver->localEndpoint();
  duet::log::info("listening on " + bound.address().to_string() + ":" + std::to_string(bound.port()) + ", soundfont " +
                  s.soundfont.string());
  if (s.console || s.osc) {
    s.recorder->setNoteObserver([&s](const synth::SoundedNote& n) {
      std::lock_guard<std::mutex> lock(s.recentMutex);
      s.recent[s.recentCount % s.recent.size()] = Impl::RecentNote{s.recentCount + 1, n};
      ++s.recentCount;
    });
  }
  if (s.console) {
    s.console->publish(s.consoleStatus(synth::Heard{}, synth::ControlState{}, synth::Arrival{}));
    s.console->start();
    duet::log::plain("console: " + s.consoleUrl, stderr);  // even with --quiet: the operator needs it
  }
  if (s.osc) {
    s.osc->start();
    duet::log::info("OSC control on port " + std::to_string(s.osc->port()));
  }
  const auto recordingStart = Clock::now();
  s.drain = std::thread([&s, recordingStart] {
    s.faults.guard("recorder", [&s, recordingStart] {
      auto wall = [&] { return std::chrono::duration<double>(Clock::now() - recordingStart).count(); };
      while (!s.audioStop) {
        s.recorder->drain(wall());
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      s.recorder->drain(wall());
    });
  });
}

void Session::run(const std::function<bool()>& stopRequested, const std::function<void(const Status&)>& onStatus,
                  double statusPeriodS) {
  auto& s = *m;
  if (!s.started || s.stopped) throw duet::Error("the session is not running");
  synth::Heard heard;
  auto nextFrame = Clock::now();
  const auto framePeriod = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(s.stage ? 1.0 / 60 : 1.0 / s.opt.vmcFps));
  const auto statusPeriod = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(statusPeriodS));
  auto nextStatus = Clock::now() + statusPeriod;
  std::uint64_t lastCallbacks = 0;
  auto lastCallbackAt = Clock::now();
  synth::ControlState controlState;
  synth::Arrival lastArrival;
  const auto consolePeriod = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / s.cfg.console.pushHz));
  auto nextConsole = Clock::now();
  Clock::time_point lastDrawn{};
  while (!(stopRequested && stopRequested())) {
    const auto now = Clock::now();
    if (s.device && !s.deferred.deviceLost.load()) {
      // A device that stops calling back has gone (unplugged, its server died): the violin goes
      // on for the files, the window and VMC on a paced thread, and the end says so.
      const auto cb = s.device->callbacks();
      if (cb != lastCallbacks) {
        lastCallbacks = cb;
        lastCallbackAt = now;
      } else if (now - lastCallbackAt > std::chrono::milliseconds(500)) {
        duet::log::error("the audio device '" + s.device->deviceName() +
                         "' stopped calling back (gone?): the violin goes on in the recordings, the window and VMC");
        s.deferred.deviceLost = true;
        s.startPaced();
      }
    }
    if (s.jackOut && !s.deferred.deviceLost.load() && s.jackOut->shutdown()) {
      duet::log::error("the JACK server shut down: the violin goes on in the recordings, the window and VMC");
      s.deferred.deviceLost = true;
      s.startPaced();
    }
    if (s.stage && s.stage->windowClosed()) {
      // The picture is gone; the violin is not: report it and play on.
      duet::log::warn("the stage window was closed: the violin plays on (Ctrl-C stops the animator)");
      s.stage.reset();
      s.windowClosed = true;
    }
    s.engine->heard(heard);  // keeps the last one when no buffer was rendered since
    if (s.stage || s.vmc) {
      // Where the violin sounds now, extrapolated from the engine's last buffer, and the body
      // that plays it there.
      const double liveNow = s.engine->liveNow();
      const double ref = heard.playing ? heard.refS + heard.tempo * std::max(0.0, liveNow - heard.liveS) : heard.refS;
      const auto& f = s.body->at(ref);
      if (s.stage) {
        s.stage->setCamera(s.camera->at(ref));
        s.stage->draw(*f.pose, f.instruments);
        s.stage->pollEvents();
        ++s.stageFrames;
        const auto drawn = Clock::now();
        if (s.anyPacket && lastDrawn != Clock::time_point{})
          s.stageLongestGapS = std::max(s.stageLongestGapS, std::chrono::duration<double>(drawn - lastDrawn).count());
        lastDrawn = drawn;
      }
      if (s.vmc)
        s.vmc->send(vmc::frame(s.avatar->rig, *f.pose, vmc::Instruments{f.instruments.violin, f.instruments.bow},
                               std::chrono::duration<double>(Clock::now() - s.startedAt).count()));
      // 60 frames a second at most with a window (a display without vsync would otherwise
      // take a whole core), vmcFps without one.
      nextFrame = std::max(nextFrame + framePeriod, Clock::now() - std::chrono::milliseconds(50));
      std::this_thread::sleep_until(nextFrame);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (s.console && Clock::now() >= nextConsole) {
      nextConsole = Clock::now() + consolePeriod;
      s.engine->controls(controlState);  // keeps the last one when nothing changed
      s.statusLatest.read(lastArrival);
      s.console->publish(s.consoleStatus(heard, controlState, lastArrival));
    }
    if (onStatus && Clock::now() >= nextStatus) {
      nextStatus = Clock::now() + statusPeriod;
      const auto c = s.receiver->counters();
      Status st;
      st.wallS = std::chrono::duration<double>(Clock::now() - s.startedAt).count();
      st.received = c.received;
      st.accepted = c.accepted;
      for (auto r : c.rejected) st.rejected += r;
      st.notes = heard.notesStarted;
      st.refS = heard.refS;
      std::tie(st.bar, st.beat) = s.score.barBeatAtSeconds(heard.refS);
      st.tempo = heard.tempo;
      st.playing = heard.playing;
      st.leadMs = s.engine->lastLeadS() * 1000;
      st.sinceLastPacketS = s.anyPacket ? seconds(Clock::now()) - s.lastArrivalS.load() : -1;
      onStatus(st);
    }
    if (s.opt.idleExitSeconds > 0 && s.anyPacket && seconds(Clock::now()) - s.lastArrivalS.load() > s.opt.idleExitSeconds)
      break;
  }
}

void Session::stop(double tailSeconds, const std::function<bool()>& interrupt) {
  auto& s = *m;
  if (!s.started || s.stopped) return;
  s.stopped = true;
  // No more commands: the operator's sockets close first.
  if (s.osc) s.osc->stop();
  if (s.console) s.console->stop();
  // Every note released; the tails ring out on the same timeline, then everything stops.
  s.engine->requestStop();
  const double tail = s.engine->started() ? tailSeconds : 0.0;
  for (const auto until = Clock::now() + std::chrono::duration<double>(tail);
       Clock::now() < until && !(interrupt && interrupt());)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  s.audioStop = true;
  s.recorder->requestAbort();
  s.receiver->stop();
  s.io.stop();
  if (s.paced.joinable()) s.paced.join();
  if (s.device && !s.deferred.deviceLost) s.device->stop();
  if (s.jackOut) {
    s.jackStats = {{"ports", {s.jackOut->portName(1), s.jackOut->portName(2)}},
                   {"rate", s.jackOut->sampleRate()},
                   {"output_latency_ms", s.jackOut->outputLatency() * 1000},
                   {"cycles", s.jackOut->cycles()},
                   {"xruns", s.jackOut->xruns()},
                   {"server_lost", s.jackOut->shutdown()}};
    s.jackOut.reset();
  }
  if (s.midi) s.midi->finish();
  s.drain.join();
  s.recorder->close();
  s.net.join();
}

nlohmann::json Session::counters() const {
  const auto& s = *m;
  const auto& player = s.performer->player();
  nlohmann::json c = s.receiver->counters().toJson();
  c["notes_started"] = player.notesStarted();
  c["seeks"] = player.seeks();
  c["resyncs"] = s.performer->follower().resyncs();
  c["clock_resyncs"] = s.engine->clockResyncs();
  c["lead_ms"] = s.engine->lastLeadS() * 1000;
  c["chunks_dropped"] = s.engine->chunksDropped();
  c["notes_dropped"] = s.performer->notesDropped();
  if (s.midi) {
    c["midi_out"] = s.midi->stats();
    c["midi_out"]["tap_dropped"] = s.performer->midiDropped();
  }
  c["timeline_slips"] = s.recorder->slips();
  c["timeline_shift_ms"] = s.recorder->shiftS() * 1000;
  c["timeline_gaps_cut"] = s.recorder->gapsCut();
  c["sounding_at_end"] = player.sounding();
  c["audio_out_s"] = double(s.recorder->written()) / s.sr;
  c["notes_logged"] = s.recorder->notesLogged();
  nlohmann::json recordingErrors = nlohmann::json::array();
  for (const auto& f : s.recorder->failures()) recordingErrors.push_back(f.path + ": " + f.reason);
  c["recording_failed"] = !s.recorder->failures().empty();
  c["recording_errors"] = recordingErrors;
  auto faults = s.faults.list();
  if (s.console && !s.console->fault().empty()) faults.push_back("console: " + s.console->fault());
  c["faults"] = faults;
  {
    const auto& cs = s.performer->controls();
    nlohmann::json applied = nlohmann::json::object();
    std::uint64_t any = 0;
    for (std::size_t k = 0; k < synth::kControlKinds; ++k) {
      applied[std::string(synth::toString(static_cast<synth::ControlKind>(k)))] = cs.applied[k];
      any += cs.applied[k];
    }
    if (any > 0 || s.console || s.osc) c["commands_applied"] = applied;
  }
  if (s.console) c["console"] = s.console->counters();
  if (s.osc) c["osc_control"] = s.osc->counters();
  if (s.cueSender) c["cues_sent"] = s.cueSender->sent();
  if (s.opt.window) {
    c["stage_frames"] = s.stageFrames;
    c["stage_longest_gap_ms"] = s.stageLongestGapS * 1000;
    c["window_closed"] = s.windowClosed;
  }
  if (s.vmc) {
    c["vmc_frames"] = s.vmc->frames();
    c["vmc_failures"] = s.vmc->failures();
  }
  if (!s.jackStats.is_null()) c["jack"] = s.jackStats;
  if ((!s.device && s.jackStats.is_null()) || s.deferred.deviceLost) {
    c["paced_buffers"] = s.pacedBuffers.load();
    c["paced_late"] = s.pacedLate.load();  // woken over a buffer late: a device would have underflowed
  }
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  c["max_rss_mb"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
  if (s.device) {
    c["device"] = s.device->deviceName();
    c["device_underflows"] = s.device->underflows();
    c["device_callbacks"] = s.device->callbacks();
    c["device_lost"] = s.deferred.deviceLost.load();
  }
  return c;
}

bool Session::ok() const {
  return m->recorder->failures().empty() && m->faults.list().empty() && !m->deferred.deviceLost;
}

}  // namespace animator::io
