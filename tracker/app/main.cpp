// duet-tracker: follows a live piano against a prepared bundle and sends duet/1 position
// packets every 20 ms. Option parsing and wiring only: the run is tracker::io::Session
// (tracker/io). See README.md and configs/README.md.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "common/app.hpp"
#include "common/config.hpp"
#include "common/device/device.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "protocol/v1/messages.hpp"
#include "tracker/io/session.hpp"

namespace {
namespace fs = std::filesystem;
using tracker::io::SessionOptions;

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

struct Extra {
  std::string session, config;
  bool realtime = false, dumpConfig = false, dumpSession = false, listDevices = false, quiet = false;
};

// Every option binds through a callback or into `o`/`x`, so parsing again on top of a session
// file's values applies exactly the flags that were given.
void declare(CLI::App& app, SessionOptions& o, Extra& x) {
  auto path = [&app](const char* name, std::optional<fs::path>& v, const char* help) {
    return app.add_option_function<std::string>(name, [&v](const std::string& s) { v = s; }, help)->type_name("FILE");
  };
  app.add_option("--session", x.session, "a session file: everything of the performance (flags override it)")
      ->check(duet::app::existingFile())->type_name("FILE");
  app.add_flag("--dump-session", x.dumpSession, "print the effective session (a session file) and exit");
  app.add_option_function<std::string>("--bundle", [&o](const std::string& s) { o.bundle = s; },
                                       "piece bundle made by 'duet prepare' (required)")->type_name("DIR");
  auto* input = path("--input", o.input, "live audio file (WAV/FLAC/OGG), played as if live");
  auto* device = app.add_option_function<std::string>("--device", [&o](const std::string& s) { o.device = s; },
                                                      "live audio from a PortAudio input device: 'default' or part of its name")
                     ->type_name("NAME");
  auto* midiFile = path("--midi-file", o.midiFile, "a performance MIDI file, played as if live (the symbolic tracker; --offline: as fast as possible)");
  auto* midiIn = app.add_option_function<std::string>("--midi-in", [&o](const std::string& s) { o.midiIn = s == "-" ? "" : s; },
                                                      "follow a MIDI keyboard: JACK MIDI port duet-tracker:midi_in, connected from this "
                                                      "port (e.g. system:midi_capture_1; '-': connect it yourself)")
                     ->type_name("PORT");
  app.add_option_function<int>("--midi-channel", [&o](int c) { o.midiChannel = c - 1; },
                               "with --midi-file/--midi-in: follow this channel only, 1..16 (default: all)")
      ->check(duet::app::inRange(1, 16))->type_name("N");
  auto* jack = app.add_flag("--jack", o.jack, "live audio from a native JACK client: port duet-tracker:piano_in");
  app.add_option_function<std::string>("--connect", [&o](const std::string& s) { o.connect = s; },
                                       "with --jack: connect piano_in from this port (the input channel: e.g. system:capture_1)")
      ->type_name("PORT");
  for (auto* a : {input, device, midiFile, midiIn, jack})
    for (auto* b : {input, device, midiFile, midiIn, jack})
      if (a != b) a->excludes(b);
  app.add_flag("--list-devices", x.listDevices, "list the audio devices PortAudio sees and exit");
  app.add_option("--duration", o.durationSeconds, "with --device: stop after this much audio (default: until SIGINT)")
      ->check(duet::app::inRange(0.0, 1e7))->type_name("SECONDS");
  auto* offline = app.add_flag("--offline", o.offline, "process the input as fast as the CPU allows (decoded on a second thread)");
  app.add_flag("--realtime", x.realtime, "process the input at the live pace (default with --input)")->excludes(offline);
  app.add_option("--lead-in", o.leadInSeconds, "silence before the input starts, 0..600 (default 0)")
      ->check(duet::app::inRange(0.0, 600.0))->type_name("SECONDS");
  path("--trace", o.trace, "write one CSV row per frame (live_s,rehearsal_s,reference_s,tempo,state,...)");
  app.add_option("--send", o.send, "send packets to this address (repeatable; a multicast group reaches several animators)")
      ->type_name("HOST:PORT");
  path("--key", o.key, "sign every packet with this shared key (HMAC-SHA256; give the animator the same)");
  app.add_option("--osc", o.osc, "also send the position as OSC (Max, Pure Data, SuperCollider; repeatable)")
      ->type_name("HOST:PORT");
  app.add_option_function<std::string>("--multicast-if", [&o](const std::string& s) { o.multicastIf = s; },
                                       "interface address multicast goes out of (default 127.0.0.1: this machine only)")
      ->type_name("ADDR");
  app.add_option_function<std::string>("--control", [&o](const std::string& s) { o.control = s; },
                                       "listen here for an operator's cues (duet-animator --tracker-control; signed with --key)")
      ->type_name("HOST:PORT");
  app.add_flag("--allow-network", o.allowNetwork, "allow --send/--osc/--multicast-if/--control beyond loopback (other machines)");
  app.add_option("--threads", o.threads, "threads for the online-DTW trackers, 1..16 (default 1: measured fastest, see tracker/README.md)")
      ->check(duet::app::inRange(1, 16))->type_name("N");
  app.add_option("--config", x.config, "tracker config JSON (see configs/tracker.json)")->type_name("FILE");
  app.add_flag("--dump-config", x.dumpConfig, "print the effective config and exit");
  app.add_flag("--quiet", x.quiet, "only warnings and errors on stderr; no status line");
}

std::string statusText(const tracker::io::Status& s) {
  char line[160];
  std::snprintf(line, sizeof line, "%-8s bar %d beat %.1f  %3.0f bpm  confidence %.2f  input %.0f dB  (live %.1f s)",
                tracker::toString(s.state), s.bar, s.beat, s.bpm, s.confidence, s.levelDb, s.liveS);
  return line;
}

int run(int argc, char** argv) {
  CLI::App app{"duet-tracker: follows a live pianist against a rehearsed recording (or the score) and sends a\n"
               "duet/1 position packet every 20 ms over UDP.",
               "duet-tracker"};
  duet::app::configure(app, std::string("duet-tracker ") + duet::kVersion + " (protocol " +
                                std::string(protocol::v1::kVersion) + ")");
  SessionOptions o;
  Extra x;
  declare(app, o, x);
  duet::app::forbidRepeats(app);
  duet::app::parseWithSession(app, argc, argv, o, x.session, tracker::io::readSessionFile);
  // The input on the command line replaces the session file's, whichever kind it is.
  auto keepOnly = [&](const char* flag) {
    if (app.count(flag) == 0) return;
    if (std::string(flag) != "--input") o.input.reset();
    if (std::string(flag) != "--device") o.device.reset();
    if (std::string(flag) != "--midi-file") o.midiFile.reset();
    if (std::string(flag) != "--midi-in") o.midiIn.reset();
    if (std::string(flag) != "--jack") o.jack = false;
  };
  for (const char* f : {"--input", "--device", "--midi-file", "--midi-in", "--jack"}) keepOnly(f);
  if (x.realtime) o.offline = false;
  if (x.quiet) duet::log::setLevel(duet::log::Level::kWarn);
  if (!x.config.empty()) o.config = duet::config::loadSection<tracker::TrackerConfig>(x.config, "tracker");
  if (x.dumpConfig) {
    std::cout << nlohmann::json{{"tracker", tracker::toJson(o.config)}}.dump(2) << "\n";
    return 0;
  }
  if (x.dumpSession) {
    std::cout << tracker::io::sessionJson(o).dump(2) << "\n";
    return 0;
  }
  if (x.listDevices) {
    duet::device::PortAudioSession("duet-tracker").list(std::cout);
    return 0;
  }
  if (o.bundle.empty()) throw duet::UsageError("--bundle is required (or \"bundle\" in the session file)");
  tracker::io::Session session(o);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  duet::StatusLine status(!x.quiet);
  const auto summary = session.run(g_stop, [&](const tracker::io::Status& s) { status.update(statusText(s)); });
  status.finish();
  std::cout << summary.dump() << std::endl;
  // The input went away (a JACK server that shut down): the run ended, but not as asked.
  for (const char* k : {"midi", "jack"})
    if (summary.contains(k) && summary[k].value("input_lost", false)) return 1;
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  return duet::app::runMain("duet-tracker", [&] { return run(argc, argv); });
}
