// duet-animator: receives duet/1 position packets and plays the violin part with FluidSynth at
// the pianist's place, to an audio device and/or files. See README.md and configs/README.md.
//
// Threads: the network thread decodes packets and keeps the live clock (LiveClock), publishing
// the newest packet through a triple buffer; the audio thread (a PortAudio callback, or a paced
// thread standing in for one when there is no device, or after the device vanished) runs the
// AudioEngine; a recorder thread (animator/io/recorder.hpp) drains the engine's lock-free rings
// into the WAV files and the note log. Any thread's exception is caught into the final JSON line.
#include <sys/resource.h>

#include <atomic>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <mutex>
#include <optional>
#include <thread>

#include "animator/io/recorder.hpp"
#include "animator/synth/engine.hpp"
#include "animator/motion/ik.hpp"
#include "animator/render/motion_source.hpp"
#include "animator/render/renderer.hpp"
#include "animator/vmc/vmc.hpp"
#include "concert.hpp"
#include "config.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/device/device.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "protocol/udp/udp.hpp"

namespace {
using animator::synth::Arrival;
using animator::synth::OutputChunk;
using animator::synth::SoundedNote;
// SIGINT/SIGTERM: the first stops the show (the tails ring briefly), a second ends at once.
std::atomic<int> g_signals{0};
void onSignal(int) { g_signals.fetch_add(1); }
bool stopRequested() { return g_signals.load() > 0; }
constexpr double kSignalTailSeconds = 0.25;  // after a signal the tails ring at most this long

const std::vector<duet::cli::Option> kOptions = {
    {"--bundle", "DIR", "piece bundle made by 'duet prepare' (required)"},
    {"--listen", "HOST:PORT", "address to receive packets on (default 127.0.0.1:9870), or a multicast group"},
    {"--multicast-if", "ADDR", "interface address to join a multicast group on (default 127.0.0.1)"},
    {"--allow-network", "", "allow --listen/--multicast-if/--vmc beyond loopback (other machines)"},
    {"--vmc", "HOST:PORT", "send the violinist's pose to VTuber software (VMC protocol; its port is usually 39539)"},
    {"--vmc-fps", "N", "VMC frames per second (default 60)"},
    {"--key", "FILE", "accept only packets signed with this shared key (HMAC-SHA256)"},
    {"--device", "NAME|default", "play the violin on this PortAudio output device"},
    {"--audio-out", "FILE", "write the violin as heard, on the live timeline (WAV)"},
    {"--record", "FILE", "write the duet as heard: live piano left, violin right (WAV)"},
    {"--record-piano", "FILE", "the live piano for --record or --from-trace: the file the tracker plays"},
    {"--notes", "FILE", "log every violin note as it sounds (CSV: live_s,ref_s,channel,key,velocity)"},
    {"--from-trace", "CSV", "offline: render the concert from a tracker trace (no network), needs --video-out"},
    {"--video-out", "FILE", "with --from-trace: the concert as an MP4 (H.264, audio muxed with ffmpeg)"},
    {"--video-size", "WxH", "video size (default 1280x720)"},
    {"--motion-out", "CSV", "with --from-trace: the pose of every video frame (pose CSV, live timeline)"},
    {"--fps", "N", "video frames per second (default 30)"},
    {"--avatar", "FILE", "a glTF/VRM avatar instead of the project's own"},
    {"--bone-map", "JSON", "for an avatar not named as VRM's humanoid: {\"hips\": \"NodeName\", ...}"},
    {"--window", "", "show the violinist in a window (the stage), following the sound"},
    {"--window-size", "WxH", "window size (default 1280x720)"},
    {"--soundfont", "FILE|NAME", "soundfont file, or fluid / timgm / musescore / csound"},
    {"--port-file", "FILE", "write the bound UDP port here once listening (for --listen ...:0)"},
    {"--idle-exit", "SECONDS", "stop when no packet came for this long after the first one"},
    {"--config", "FILE", "animator config JSON (see configs/animator.json)"},
    {"--dump-config", "", "print the effective config and exit"},
    {"--list-devices", "", "print the audio devices PortAudio sees and exit"},
    {"--quiet", "", "only warnings and errors on stderr"},
    {"--version", "", "print the version and the protocol version"},
    {"--help", "", "show this help"},
};

using animator::app::Config;

// What any thread's failure leaves behind, for the final JSON line (not for the audio thread).
class Faults {
 public:
  void add(const std::string& thread, const std::string& what) {
    duet::log::error(thread + " thread: " + what);
    std::lock_guard<std::mutex> lock(m_mutex);
    m_list.push_back(thread + ": " + what);
  }
  // Runs body, catching whatever it throws into this list: a thread never takes the process down.
  template <class F>
  void guard(const std::string& thread, F&& body) noexcept {
    try {
      try {
        body();
      } catch (const std::exception& e) {
        add(thread, e.what());
      } catch (...) {
        add(thread, "unknown exception");
      }
    } catch (...) {  // out of memory while reporting: the thread has ended all the same
    }
  }
  std::vector<std::string> list() const {
    std::lock_guard<std::mutex> lock(m_mutex);
    return m_list;
  }

 private:
  mutable std::mutex m_mutex;
  std::vector<std::string> m_list;
};

double seconds(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

int run(int argc, char** argv) {
  duet::cli::Args args(argc, argv, kOptions);
  if (args.has("--help")) {
    std::cout << duet::cli::usage(
        "duet-animator: receives duet/1 position packets and plays the violin part with\n"
        "FluidSynth at the pianist's position and tempo, ahead by the output latency so that\n"
        "notes sound on time.\n\n"
        "Usage: duet-animator --bundle DIR [--listen HOST:PORT] [--device NAME|default]\n"
        "                     [--audio-out violin.wav] [--record duet.wav --record-piano live.wav]",
        kOptions);
    return 0;
  }
  if (args.has("--version")) {
    std::cout << "duet-animator " << duet::kVersion << " (protocol " << protocol::v1::kVersion << ")\n";
    return 0;
  }
  if (args.has("--quiet")) duet::log::setLevel(duet::log::Level::kWarn);
  if (!args.positional().empty()) throw duet::UsageError("unexpected argument '" + args.positional()[0] + "'");
  if (args.has("--list-devices")) {
    duet::device::PortAudioSession pa("duet-animator");
    for (const auto& d : pa.devices())
      std::cout << d.index << ": " << d.name << " (" << d.hostApi << ", " << d.inputs << " in, " << d.outputs
                << " out, " << d.defaultRate << " Hz)\n";
    return 0;
  }

  // A file size limit (ulimit -f, a quota) is a failed write, not death by SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);

  Config cfg;
  duet::config::Errors errors;
  nlohmann::json cfgJson;
  if (auto path = args.get("--config")) cfgJson = duet::config::loadJsonFile(*path);
  {
    duet::config::Reader root(cfgJson.is_null() ? nullptr : &cfgJson, "", errors.sink());
    auto section = root.child("animator");
    readConfig(section, cfg);
    root.finish();
  }
  errors.throwIfErrors(args.value("--config", "config"));
  if (auto sf = args.get("--soundfont")) cfg.soundfont = *sf;
  if (args.has("--dump-config")) {
    std::cout << toJson(cfg).dump(2) << "\n";
    return 0;
  }
  const double idleExit = args.number("--idle-exit", 0.0);
  if (idleExit < 0) throw duet::UsageError("--idle-exit must be >= 0");
  if (args.has("--video-out") && !args.has("--from-trace"))
    throw duet::UsageError("--video-out renders from a trace: add --from-trace trace.csv (live video: not yet)");
  animator::avatar::BoneMap boneMap;
  if (auto b = args.get("--bone-map")) boneMap = animator::avatar::readBoneMap(*b);
  if (args.has("--from-trace")) {
    const auto bundle = duet::bundle::Bundle::open(args.require("--bundle"));
    animator::app::ConcertOptions co;
    co.trace = args.require("--from-trace");
    co.videoOut = args.require("--video-out");
    const std::string size = args.value("--video-size", "1280x720");
    if (std::sscanf(size.c_str(), "%dx%d", &co.width, &co.height) != 2 || co.width < 16 || co.height < 16 ||
        co.width > 7680 || co.height > 4320 || co.width % 2 || co.height % 2)
      throw duet::UsageError("--video-size must be WxH with even sides, e.g. 1280x720");
    co.fps = args.number("--fps", 30.0);
    if (!(co.fps >= 1 && co.fps <= 240)) throw duet::UsageError("--fps must be in [1, 240]");
    if (auto p = args.get("--record-piano")) co.piano = *p;
    if (auto a = args.get("--avatar")) co.avatar = *a;
    co.boneMap = boneMap;
    if (auto mo = args.get("--motion-out")) co.motionOut = *mo;
    if (auto no = args.get("--notes")) co.notesOut = *no;
    co.follower = cfg.follower;
    co.player = cfg.player;
    co.synth = cfg.synth;
    co.tailSeconds = cfg.tailSeconds;
    co.soundfont = animator::synth::resolveSoundfont(cfg.soundfont);
    const auto rep = animator::app::renderConcert(co, bundle);
    std::cout << nlohmann::json{{"video", co.videoOut.string()}, {"frames", rep.frames}, {"seconds", rep.seconds},
                                {"violin_notes", rep.notes}, {"muxed", rep.muxed},
                                {"realtime_factor", rep.wallSeconds > 0 ? rep.seconds / rep.wallSeconds : 0.0},
                                {"renderer", rep.renderer}}.dump()
              << std::endl;
    return 0;
  }
  // The live show: from here on a signal is a request to stop (one during setup stops the show
  // as soon as it begins).
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  if (args.has("--record") != args.has("--record-piano"))
    throw duet::UsageError(args.has("--record") ? "--record needs --record-piano FILE (the live piano)"
                                                : "--record-piano is only used with --record FILE");

  const auto bundle = duet::bundle::Bundle::open(args.require("--bundle"));
  const auto midi = duet::midi::read(bundle.file(bundle.manifest().midi));
  std::vector<int> parts;
  if (bundle.manifest().roles.violinTrack >= 0) parts.push_back(bundle.manifest().roles.violinTrack);
  else duet::log::warn("the bundle has no violin part: the animator will stay silent");
  const auto soundfont = animator::synth::resolveSoundfont(cfg.soundfont);

  // The device decides the sample rate (a JACK server runs at one rate); open it first.
  std::unique_ptr<duet::device::PortAudioSession> pa;
  if (args.has("--device")) pa = std::make_unique<duet::device::PortAudioSession>("duet-animator");
  // Between the device and the engine: lets the device open before the engine exists, and lets
  // a paced thread take over if the device stops calling back (it vanished), with a try-lock so
  // the two never render at once (lock-free: the loser renders silence).
  struct Deferred : duet::device::AudioRenderer {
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
  } deferred;
  std::unique_ptr<duet::device::DeviceOutput> device;
  if (pa) {
    device = std::make_unique<duet::device::DeviceOutput>(*pa, *args.get("--device"), deferred);
    cfg.synth.sampleRate = static_cast<int>(device->rate());
  }
  const int sr = cfg.synth.sampleRate;

  animator::synth::Synth synth(cfg.synth, soundfont);
  animator::synth::Performer performer(cfg.follower, cfg.player, animator::ScorePlayer::eventsOf(midi, parts), synth);
  duet::SpscRing<OutputChunk> chunks(static_cast<std::size_t>(4.0 * sr / 64));  // >= 4 s of audio
  duet::SpscRing<SoundedNote> notes(1 << 14);
  performer.setNoteLog(&notes);
  duet::TripleBuffer<Arrival> latest;
  const bool toFiles = args.has("--audio-out") || args.has("--record");
  animator::synth::AudioEngine engine(cfg.engine, performer, synth, sr, latest, toFiles ? &chunks : nullptr);

  animator::io::Recorder recorder(animator::io::RecorderConfig{sr, cfg.engine.clockResyncSeconds, 1.0}, chunks, notes);
  if (auto a = args.get("--audio-out")) recorder.openViolin(*a);
  if (auto r = args.get("--record")) recorder.openDuet(*r, duet::audio::readMono(*args.get("--record-piano"), sr));
  if (auto n = args.get("--notes")) recorder.openNotes(*n);

  // The stage window (on this, the main thread, as GLFW wants): each frame shows the avatar where
  // the violin sounds now, extrapolated from the audio engine's last buffer. Opened before any
  // thread starts, so a missing display is an error with nothing running.
  std::unique_ptr<animator::render::Renderer> stage;
  std::unique_ptr<animator::avatar::Avatar> avatar;
  std::unique_ptr<animator::render::MotionSource> motionSource;
  std::unique_ptr<animator::motion::IkSolver> ik;
  const bool wantVmc = args.has("--vmc");
  if (args.has("--window") || wantVmc) {
    avatar = std::make_unique<animator::avatar::Avatar>(args.has("--avatar") ? animator::avatar::loadGltf(*args.get("--avatar"), boneMap)
                                                                             : animator::avatar::makeDefaultAvatar());
    std::optional<animator::motion::PoseSequence> poses;
    if (!bundle.manifest().motion.empty()) poses = animator::motion::readPoseCsv(bundle.file(bundle.manifest().motion));
    motionSource = std::make_unique<animator::render::MotionSource>(midi, bundle.manifest().roles.violinTrack, poses);
    ik = std::make_unique<animator::motion::IkSolver>(avatar->rig);
  }
  if (args.has("--window")) {
    animator::render::RendererConfig rc;
    const std::string size = args.value("--window-size", "1280x720");
    if (std::sscanf(size.c_str(), "%dx%d", &rc.width, &rc.height) != 2 || rc.width < 16 || rc.height < 16)
      throw duet::UsageError("--window-size must be WxH, e.g. 1280x720");
    rc.window = true;
    rc.vsync = true;
    rc.title = "Duet: " + bundle.manifest().title;
    stage = std::make_unique<animator::render::Renderer>(rc, *avatar);
    duet::log::info("stage window open (" + stage->glRenderer() + ")");
  }
  // Network: decode, keep the live clock, publish the newest packet.
  boost::asio::io_context io;
  auto [host, port] = duet::cli::parseEndpoint(args.value("--listen", "127.0.0.1:9870"), "--listen");
  const bool allowNetwork = args.has("--allow-network");
  const std::string multicastIf = args.value("--multicast-if", "127.0.0.1");
  if (args.has("--multicast-if"))
    protocol::udp::requireOnMachine(multicastIf, allowNetwork, "--multicast-if", "--allow-network");
  const auto listenAt = protocol::udp::resolve(io, host, port);
  protocol::udp::requireOnMachine(listenAt, multicastIf, allowNetwork, "--listen", "--allow-network");
  std::unique_ptr<animator::vmc::VmcSender> vmc;
  const double vmcFps = args.number("--vmc-fps", 60.0);
  if (!(vmcFps >= 1 && vmcFps <= 240)) throw duet::UsageError("--vmc-fps must be in [1, 240]");
  if (auto v = args.get("--vmc")) {
    auto [vhost, vport] = duet::cli::parseEndpoint(*v, "--vmc");
    if (vport == 0) throw duet::UsageError("--vmc '" + *v + "': port 0 is not a destination (VMC apps listen on 39539)");
    const auto to = protocol::udp::resolve(io, vhost, vport);
    protocol::udp::requireOnMachine(to, multicastIf, allowNetwork, "--vmc", "--allow-network");
    vmc = std::make_unique<animator::vmc::VmcSender>(io, to);
  } else if (args.has("--vmc-fps")) {
    throw duet::UsageError("--vmc-fps needs --vmc HOST:PORT");
  }
  animator::synth::ArrivalPublisher publisher(latest);
  std::atomic<double> lastArrivalS{0.0};
  std::atomic<bool> anyPacket{false};
  protocol::udp::Receiver receiver(io, listenAt, [&](const protocol::v1::Position& p, const protocol::udp::Delivery& d) {
    if (publisher.publish(p, d.arrivalS, d.rebased) && d.sessionChanged)
      duet::log::info("tracker session changed: following the new session");
    lastArrivalS = d.arrivalS;
    anyPacket = true;
  }, multicastIf, cfg.gate);
  if (auto k = args.get("--key")) receiver.setKey(protocol::v1::Key::load(*k));
  const auto bound = receiver.localEndpoint();
  if (auto pf = args.get("--port-file")) std::ofstream(*pf) << bound.port() << "\n";
  receiver.start();
  Faults faults;
  std::thread net([&] { faults.guard("network", [&] { io.run(); }); });

  // Audio: the device's callback, or a paced thread with the same engine.
  std::atomic<bool> audioStop{false};
  std::atomic<std::uint64_t> pacedBuffers{0}, pacedLate{0};
  std::thread paced;
  deferred.target = &engine;
  auto startPaced = [&] {
    paced = std::thread([&] { faults.guard("audio", [&] {
      const int period = std::max(16, static_cast<int>(cfg.pacedPeriodSeconds * sr));
      const double periodS = double(period) / sr;
      std::vector<float> buf(static_cast<std::size_t>(period) * 2);
      const auto step = std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(periodS));
      auto next = std::chrono::steady_clock::now();
      while (!audioStop) {
        // As a device with two buffers: the one rendered now is heard when the current one
        // ends, on a steady sample clock. A late wake-up is an underflow, heard late.
        // Woken more than a period late: the device would have played silence meanwhile, so
        // the next buffer is heard a period from now (no catching up in a burst).
        const auto now = std::chrono::steady_clock::now();
        if (now > next + step) {
          next = now;
          pacedLate.fetch_add(1, std::memory_order_relaxed);
        }
        pacedBuffers.fetch_add(1, std::memory_order_relaxed);
        const double heardIn = seconds(next) + periodS - seconds(now);
        deferred.render(buf.data(), static_cast<unsigned long>(period), 2, std::max(0.0, heardIn), true);
        next += step;
        std::this_thread::sleep_until(next);
      }
    }); });
  };
  if (device) {
    device->start();
    duet::log::info("playing on '" + device->deviceName() + "' at " + std::to_string(sr) + " Hz, output latency " +
                    std::to_string(std::lround(device->outputLatency() * 1000)) + " ms");
  } else {
    startPaced();
  }
  duet::log::info("listening on " + bound.address().to_string() + ":" + std::to_string(bound.port()) +
                  ", soundfont " + soundfont.string());
  const auto recordingStart = std::chrono::steady_clock::now();
  auto recordingWall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - recordingStart).count(); };
  std::thread drain([&] { faults.guard("recorder", [&] {
    while (!audioStop) {
      recorder.drain(recordingWall());
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    recorder.drain(recordingWall());
  }); });

  animator::synth::Heard heard;
  std::uint64_t stageFrames = 0;
  auto nextFrame = std::chrono::steady_clock::now();
  const auto framePeriod = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(stage ? 1.0 / 60 : 1.0 / vmcFps));
  const auto startedAt = std::chrono::steady_clock::now();
  bool windowClosed = false;
  std::uint64_t lastCallbacks = 0;
  auto lastCallbackAt = std::chrono::steady_clock::now();
  while (!stopRequested()) {
    if (device && !deferred.deviceLost.load()) {
      // A device that stops calling back has gone (unplugged, its server died): the violin goes
      // on for the files, the window and VMC on a paced thread, and the end says so.
      const auto cb = device->callbacks();
      const auto now = std::chrono::steady_clock::now();
      if (cb != lastCallbacks) {
        lastCallbacks = cb;
        lastCallbackAt = now;
      } else if (now - lastCallbackAt > std::chrono::milliseconds(500)) {
        duet::log::error("the audio device '" + device->deviceName() +
                         "' stopped calling back (gone?): the violin goes on in the recordings, the window and VMC");
        deferred.deviceLost = true;
        startPaced();
      }
    }
    if (stage && stage->windowClosed()) {
      // The picture is gone; the violin is not: report it and play on.
      duet::log::warn("the stage window was closed: the violin plays on (Ctrl-C stops the animator)");
      stage.reset();
      windowClosed = true;
    }
    if (stage || vmc) {
      // Where the violin sounds now, the body that plays it, and its instruments.
      engine.heard(heard);
      const double now = engine.liveNow();
      const double ref = heard.playing ? heard.refS + heard.tempo * std::max(0.0, now - heard.liveS) : heard.refS;
      const auto f = motionSource->at(ref);
      const auto& pose = ik->solve(f.pose);
      const auto instruments = animator::render::bindInstruments(pose, *avatar, f.string);
      if (stage) {
        stage->draw(pose, instruments);
        stage->pollEvents();
        ++stageFrames;
      }
      if (vmc)
        vmc->send(animator::vmc::frame(avatar->rig, pose, animator::vmc::Instruments{instruments.violin, instruments.bow},
                                       seconds(std::chrono::steady_clock::now()) - seconds(startedAt)));
      // 60 frames a second at most with a window (a display without vsync would otherwise
      // take a whole core), --vmc-fps without one.
      nextFrame = std::max(nextFrame + framePeriod, std::chrono::steady_clock::now() - std::chrono::milliseconds(50));
      std::this_thread::sleep_until(nextFrame);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (idleExit > 0 && anyPacket && seconds(std::chrono::steady_clock::now()) - lastArrivalS.load() > idleExit) break;
  }
  // Release every note, let the tails ring out on the same timeline, then stop. Stopped by a
  // signal, the tails are cut short (a stop within a second), and a second signal ends at once.
  engine.requestStop();
  const bool bySignal = stopRequested();
  const int signalsAtStop = g_signals.load();
  const double tail = engine.started() ? (bySignal ? std::min(cfg.tailSeconds, kSignalTailSeconds) : cfg.tailSeconds) : 0.0;
  for (const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(tail);
       std::chrono::steady_clock::now() < until && g_signals.load() == signalsAtStop;)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  audioStop = true;
  recorder.requestAbort();
  receiver.stop();
  io.stop();
  if (paced.joinable()) paced.join();
  if (device && !deferred.deviceLost) device->stop();
  drain.join();
  recorder.close();
  net.join();
  nlohmann::json counters = receiver.counters().toJson();
  counters["notes_started"] = performer.player().notesStarted();
  counters["seeks"] = performer.player().seeks();
  counters["resyncs"] = performer.follower().resyncs();
  counters["clock_resyncs"] = engine.clockResyncs();
  counters["lead_ms"] = engine.lastLeadS() * 1000;
  counters["chunks_dropped"] = engine.chunksDropped();
  counters["notes_dropped"] = performer.notesDropped();
  counters["timeline_slips"] = recorder.slips();
  counters["timeline_shift_ms"] = recorder.shiftS() * 1000;
  counters["timeline_gaps_cut"] = recorder.gapsCut();
  counters["sounding_at_end"] = performer.player().sounding();
  counters["audio_out_s"] = double(recorder.written()) / sr;
  counters["notes_logged"] = recorder.notesLogged();
  nlohmann::json recordingErrors = nlohmann::json::array();
  for (const auto& f : recorder.failures()) recordingErrors.push_back(f.path + ": " + f.reason);
  counters["recording_failed"] = !recorder.failures().empty();
  counters["recording_errors"] = recordingErrors;
  const auto threadFaults = faults.list();
  counters["faults"] = threadFaults;
  counters["stopped_by"] = bySignal ? "signal" : "idle";
  if (args.has("--window")) {
    counters["stage_frames"] = stageFrames;
    counters["window_closed"] = windowClosed;
  }
  if (vmc) {
    counters["vmc_frames"] = vmc->frames();
    counters["vmc_failures"] = vmc->failures();
  }
  if (!device || deferred.deviceLost) {
    counters["paced_buffers"] = pacedBuffers.load();
    counters["paced_late"] = pacedLate.load();  // woken over a buffer late: a device would have underflowed
  }
  {
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    counters["max_rss_mb"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
  }
  if (device) {
    counters["device"] = device->deviceName();
    counters["device_underflows"] = device->underflows();
    counters["device_callbacks"] = device->callbacks();
    counters["device_lost"] = deferred.deviceLost.load();
  }
  std::cout << counters.dump() << std::endl;
  if (deferred.deviceLost) {
    // A device whose server died cannot be closed (PortAudio waits for it for ever): leave it to
    // the process's exit.
    (void)device.release();
    (void)pa.release();
  }
  // The show went on, but something was lost (a recording, a thread, the device): the exit code says so.
  return recorder.failures().empty() && threadFaults.empty() && !deferred.deviceLost ? 0 : 1;
}
}  // namespace

int main(int argc, char** argv) {
  duet::log::setProgramName("duet-animator");
  try {
    return run(argc, argv);
  } catch (const duet::UsageError& e) {
    duet::log::error(e.what());
    return 2;
  } catch (const std::exception& e) {
    duet::log::error(e.what());
    return 1;
  }
}
