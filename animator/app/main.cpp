// duet-animator: receives duet/1 position packets and plays the violin part with FluidSynth at
// the pianist's place, to an audio device and/or files, with the violinist in a window or over
// VMC. Option parsing and wiring only: the show is animator::io::Session (animator/io), the
// offline concert video animator::io::renderConcert. See README.md and configs/README.md.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "animator/io/concert.hpp"
#include "animator/io/session.hpp"
#include "animator/io/session_file.hpp"
#include "animator/synth/synth.hpp"
#include "common/app.hpp"
#include "common/bundle.hpp"
#include "common/config.hpp"
#include "common/device/device.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "protocol/v1/messages.hpp"

namespace {
namespace fs = std::filesystem;
using animator::io::SessionOptions;

// SIGINT/SIGTERM: the first stops the show (the tails ring briefly), a second ends at once.
std::atomic<int> g_signals{0};
void onSignal(int) { g_signals.fetch_add(1); }
constexpr double kSignalTailSeconds = 0.25;  // after a signal the tails ring at most this long

// The options that are not the live session's.
struct Extra {
  std::string session, config, soundfont, windowSize, videoSize = "1280x720";
  bool dumpConfig = false, dumpSession = false, listDevices = false, quiet = false;
  // --from-trace: the concert rendered offline.
  std::string fromTrace, videoOut, motionOut;
  double fps = 30;
};

// Every option binds into `o` or `x` through a callback, so parsing again on top of a session
// file's values applies exactly the flags that were given.
void declare(CLI::App& app, SessionOptions& o, Extra& x) {
  auto path = [&app](const char* name, std::optional<fs::path>& v, const char* type, const char* help) {
    return app.add_option_function<std::string>(name, [&v](const std::string& s) { v = s; }, help)->type_name(type);
  };
  auto text = [&app](const char* name, std::optional<std::string>& v, const char* type, const char* help) {
    return app.add_option_function<std::string>(name, [&v](const std::string& s) { v = s; }, help)->type_name(type);
  };
  app.add_option("--session", x.session, "a session file: everything of the performance (flags override it)")
      ->check(duet::app::existingFile())->type_name("FILE");
  app.add_flag("--dump-session", x.dumpSession, "print the effective session (a session file) and exit");
  app.add_option_function<std::string>("--bundle", [&o](const std::string& s) { o.bundle = s; },
                                       "piece bundle made by 'duet prepare' (required)")->type_name("DIR");
  app.add_option("--listen", o.listen, "address to receive packets on (default 127.0.0.1:9870), or a multicast group")
      ->type_name("HOST:PORT");
  text("--multicast-if", o.multicastIf, "ADDR", "interface address to join a multicast group on (default 127.0.0.1)");
  app.add_flag("--allow-network", o.allowNetwork, "allow --listen/--multicast-if/--vmc/--console/--osc-control/--tracker-control beyond loopback (other machines)");
  text("--console", o.console, "HOST:PORT", "serve the operator's console (a web page, HTTP API, WebSocket) here; prints its URL");
  text("--console-token", o.consoleToken, "TOKEN", "the console's command token (default: a random one, in the printed URL)");
  path("--console-url-file", o.consoleUrlFile, "FILE", "write the console's URL (with the token) here once it listens");
  text("--osc-control", o.oscControl, "HOST:PORT", "take the console's commands as OSC messages here (/duet/hold, /duet/jump i, ...)");
  text("--tracker-control", o.trackerControl, "HOST:PORT", "send the operator's jumps as cues to duet-tracker --control there");
  app.add_flag("--jack", o.jack, "play through a native JACK client: ports duet-animator:violin_out_L/R (instead of --device)");
  app.add_option("--connect", o.connect, "with --jack: connect violin_out_L (and _R) to this port (repeat for the right; e.g. system:playback_1)")
      ->type_name("PORT");
  text("--midi-out", o.midiOut, "PORT", "also send the violin as MIDI from JACK port duet-animator:violin_midi, connected to this "
       "port ('-': connect it yourself); output.midiLatencyMs declares the synth's latency");
  text("--vmc", o.vmc, "HOST:PORT", "send the violinist's pose to VTuber software (VMC protocol; usually port 39539)");
  app.add_option("--vmc-fps", o.vmcFps, "VMC frames per second, 1..240 (default 60; needs --vmc)")
      ->check(duet::app::inRange(1.0, 240.0))->type_name("N");
  path("--key", o.key, "FILE", "accept only packets signed with this shared key (HMAC-SHA256)");
  text("--device", o.device, "NAME|default", "play the violin on this PortAudio output device");
  path("--audio-out", o.audioOut, "FILE", "write the violin as heard, on the live timeline (WAV)");
  path("--record", o.record, "FILE", "write the duet as heard: live piano left, violin right (WAV)");
  path("--record-piano", o.recordPiano, "FILE", "the live piano for --record or --from-trace: the file the tracker plays");
  path("--notes", o.notes, "FILE", "log every violin note as it sounds (CSV: live_s,ref_s,channel,key,velocity)");
  auto* trace = app.add_option("--from-trace", x.fromTrace, "offline: render the concert from a tracker trace (no network)")
                    ->check(duet::app::existingFile())->type_name("CSV");
  auto* video = app.add_option("--video-out", x.videoOut, "with --from-trace: the concert as an MP4 (H.264, audio muxed with ffmpeg)")
                    ->type_name("FILE");
  trace->needs(video);
  video->needs(trace);
  app.add_option("--video-size", x.videoSize, "video size (default 1280x720)")->type_name("WxH")->needs(trace);
  app.add_option("--motion-out", x.motionOut, "with --from-trace: the pose of every video frame (pose CSV, live timeline)")
      ->type_name("CSV")->needs(trace);
  app.add_option("--fps", x.fps, "video frames per second, 1..240 (default 30)")->check(duet::app::inRange(1.0, 240.0))->type_name("N")->needs(trace);
  path("--avatar", o.avatar, "FILE", "a glTF/VRM avatar instead of the project's own");
  path("--bone-map", o.boneMap, "JSON", "for an avatar not named as VRM's humanoid: {\"hips\": \"NodeName\", ...}");
  app.add_flag("--window", o.window, "show the violinist in a window (the stage), following the sound");
  app.add_option("--window-size", x.windowSize, "window size (default 1280x720)")->type_name("WxH");
  app.add_option("--soundfont", x.soundfont, "soundfont file, or fluid / timgm / musescore / csound")->type_name("FILE|NAME");
  path("--port-file", o.portFile, "FILE", "write the bound UDP port here once listening (for --listen ...:0)");
  app.add_option("--idle-exit", o.idleExitSeconds, "stop when no packet came for this long after the first one")
      ->check(duet::app::inRange(0.0, 1e6))->type_name("SECONDS");
  app.add_option("--config", x.config, "animator config JSON (see configs/animator.json)")->type_name("FILE");
  app.add_flag("--dump-config", x.dumpConfig, "print the effective config and exit");
  app.add_flag("--list-devices", x.listDevices, "print the audio devices PortAudio sees and exit");
  app.add_flag("--quiet", x.quiet, "only warnings and errors on stderr; no status line");
}

int renderFromTrace(const SessionOptions& o, const Extra& x) {
  animator::io::ConcertOptions co;
  co.trace = x.fromTrace;
  co.videoOut = x.videoOut;
  std::tie(co.width, co.height) = duet::app::parseSize(x.videoSize, "--video-size", 16, 7680, true);
  co.fps = x.fps;
  co.piano = o.recordPiano;
  co.avatar = o.avatar;
  if (o.boneMap) co.boneMap = animator::avatar::readBoneMap(*o.boneMap);
  if (!x.motionOut.empty()) co.motionOut = x.motionOut;
  co.notesOut = o.notes;
  co.follower = o.config.follower;
  co.player = o.config.player;
  co.synth = o.config.synth;
  co.stage = o.config.stage;
  co.hands = o.config.hands;
  co.tailSeconds = o.config.tailSeconds;
  co.soundfont = animator::synth::resolveSoundfont(o.config.soundfont);
  const auto rep = animator::io::renderConcert(co, duet::bundle::Bundle::open(o.bundle));
  std::cout << nlohmann::json{{"video", co.videoOut.string()}, {"frames", rep.frames}, {"seconds", rep.seconds},
                              {"violin_notes", rep.notes}, {"muxed", rep.muxed},
                              {"realtime_factor", rep.wallSeconds > 0 ? rep.seconds / rep.wallSeconds : 0.0},
                              {"renderer", rep.renderer}}.dump()
            << std::endl;
  return 0;
}

std::string statusText(const animator::io::Session::Status& s) {
  char line[200];
  std::snprintf(line, sizeof line, "%s bar %d beat %.1f  x%.2f  packets %llu ok, %llu rejected  lead %.0f ms  notes %llu",
                s.sinceLastPacketS < 0 ? "waiting" : s.playing ? "playing" : "holding", s.bar, s.beat, s.tempo,
                static_cast<unsigned long long>(s.accepted), static_cast<unsigned long long>(s.rejected), s.leadMs,
                static_cast<unsigned long long>(s.notes));
  return line;
}

int run(int argc, char** argv) {
  CLI::App app{"duet-animator: receives duet/1 position packets and plays the violin part with FluidSynth at the\n"
               "pianist's position and tempo, ahead by the output latency so that notes sound on time.",
               "duet-animator"};
  duet::app::configure(app, std::string("duet-animator ") + duet::kVersion + " (protocol " + std::string(protocol::v1::kVersion) + ")");
  SessionOptions o;
  Extra x;
  declare(app, o, x);
  duet::app::forbidRepeats(app);
  duet::app::parseWithSession(app, argc, argv, o, x.session, animator::io::readSessionFile);
  if (x.quiet) duet::log::setLevel(duet::log::Level::kWarn);
  // (After the session file: its "vmc" counts.)
  if (app.count("--vmc-fps") > 0 && !o.vmc) throw duet::UsageError("--vmc-fps needs --vmc HOST:PORT");
  if (!x.config.empty()) o.config = duet::config::loadSection<animator::io::Config>(x.config, "animator");
  if (!x.soundfont.empty()) o.config.soundfont = x.soundfont;
  if (!x.windowSize.empty())
    std::tie(o.windowWidth, o.windowHeight) = duet::app::parseSize(x.windowSize, "--window-size", 16, 7680);
  if (x.dumpConfig) {
    std::cout << toJson(o.config).dump(2) << "\n";
    return 0;
  }
  if (x.dumpSession) {
    std::cout << animator::io::sessionJson(o).dump(2) << "\n";
    return 0;
  }
  if (x.listDevices) {
    duet::device::PortAudioSession("duet-animator").list(std::cout);
    return 0;
  }
  if (o.bundle.empty()) throw duet::UsageError("--bundle is required (or \"bundle\" in the session file)");
  // A file size limit (ulimit -f, a quota) is a failed write, not death by SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  if (!x.fromTrace.empty()) return renderFromTrace(o, x);

  // The live show: from here on a signal is a request to stop (one during setup stops the show
  // as soon as it begins).
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  animator::io::Session session(o);
  session.start();
  duet::StatusLine status(!x.quiet);
  session.run([] { return g_signals.load() > 0; },
              [&](const animator::io::Session::Status& s) { status.update(statusText(s)); });
  status.finish();
  const bool bySignal = g_signals.load() > 0;
  const int signalsAtStop = g_signals.load();
  session.stop(bySignal ? std::min(o.config.tailSeconds, kSignalTailSeconds) : o.config.tailSeconds,
               [signalsAtStop] { return g_signals.load() != signalsAtStop; });
  auto counters = session.counters();
  counters["stopped_by"] = bySignal ? "signal" : "idle";
  std::cout << counters.dump() << std::endl;
  // The show went on, but something was lost (a recording, a thread, the device): the exit code says so.
  return session.ok() ? 0 : 1;
}
}  // namespace

int main(int argc, char** argv) {
  return duet::app::runMain("duet-animator", [&] { return run(argc, argv); });
}
