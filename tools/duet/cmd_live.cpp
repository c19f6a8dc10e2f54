// duet relay, play: the network and the sound card, for tests and rehearsals.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <thread>
#include <fstream>
#include <iostream>
#include <optional>
#include <nlohmann/json.hpp>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/config.hpp"
#include "common/device/device.hpp"
#include "common/jack/midi.hpp"
#include "common/midi.hpp"
#include "common/data_dir.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "animator/motion/body.hpp"
#include "animator/render/renderer.hpp"
#include "duet/eval.hpp"
#include "duet/eval_tracking.hpp"
#include "duet/eval_motion.hpp"
#include "animator/motion/audio_model.hpp"
#include "animator/motion/generator.hpp"
#include "duet/motion_data.hpp"
#include "duet/pose_video.hpp"
#include "duet/prepare.hpp"
#include "duet/relay.hpp"
#include "duet/render.hpp"
#include "plot/plot.hpp"
#include "duet/room.hpp"
#include "protocol/v1/messages.hpp"

#include "commands.hpp"
#include "common/app.hpp"

namespace duet::commands {
using duet::cli::Option;

namespace {
std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }
}  // namespace

int cmdRelay(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--listen", "HOST:PORT", "where to receive (default 127.0.0.1:0)"},
      {"--forward", "HOST:PORT", "where to send (required)"},
      {"--loss", "P", "drop each datagram with probability P (0..1)"},
      {"--burst", "P:LEN", "enter a burst of losses with probability P per datagram, LEN datagrams long on average"},
      {"--gap", "START:SECONDS", "drop everything for SECONDS from START s after the first datagram"},
      {"--delay", "SECONDS", "hold every datagram this long"},
      {"--jitter", "SECONDS", "plus a uniform random 0..SECONDS (reorders when > the packet interval)"},
      {"--duplicate", "P", "send a datagram twice with probability P"},
      {"--seed", "N", "random seed (default 1)"},
      {"--port-file", "FILE", "write the bound port here"},
      {"--idle-exit", "SECONDS", "stop when nothing came for this long after the first datagram"},
      {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet relay", "Usage: duet relay --forward HOST:PORT [--listen HOST:PORT] [--loss 0.2] [--gap 20:1] ...\n"
                                  "A fault-injecting UDP relay, for tests and benchmarks.", opts, argc, argv, 2);
  duet::tools::FaultConfig f;
  auto prob = [&](const char* name, double& out) {
    out = a.number(name, out);
    if (!(out >= 0 && out <= 1)) throw duet::UsageError(std::string(name) + " must be in [0, 1]");
  };
  auto pair = [&](const char* name, double& x, double& y) {
    const auto v = a.get(name);
    if (!v) return;
    const auto colon = v->find(':');
    try {
      if (colon == std::string::npos) throw std::invalid_argument(*v);
      x = std::stod(v->substr(0, colon));
      y = std::stod(v->substr(colon + 1));
    } catch (const std::exception&) {
      throw duet::UsageError(std::string(name) + " expects A:B, got '" + *v + "'");
    }
    if (!(x >= 0 && y >= 0)) throw duet::UsageError(std::string(name) + " values must be >= 0");
  };
  prob("--loss", f.loss);
  prob("--duplicate", f.duplicate);
  pair("--burst", f.burstStart, f.burstLength);
  if (f.burstStart > 1) throw duet::UsageError("--burst probability must be in [0, 1]");
  pair("--gap", f.gapStart, f.gapSeconds);
  f.delaySeconds = a.number("--delay", 0.0);
  f.jitterSeconds = a.number("--jitter", 0.0);
  if (!(f.delaySeconds >= 0 && f.delaySeconds <= 10 && f.jitterSeconds >= 0 && f.jitterSeconds <= 10))
    throw duet::UsageError("--delay and --jitter must be in [0, 10] seconds");
  f.seed = static_cast<std::uint64_t>(a.number("--seed", 1.0));
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  const auto st = duet::tools::runRelay(a.value("--listen", "127.0.0.1:0"), a.require("--forward"), f,
                                        a.value("--port-file", ""), g_stop, a.number("--idle-exit", 0.0));
  std::cout << nlohmann::json{{"received", st.received}, {"forwarded", st.forwarded}, {"dropped", st.dropped},
                              {"duplicated", st.duplicated}}.dump()
            << std::endl;
  return 0;
}

// duet play --midi: a performance MIDI file to a JACK MIDI port, every event at its frame (a
// MIDI keyboard stand-in for duet-tracker --midi-in, and for tests).
int playMidi(const std::string& file, const std::string& client, const std::optional<std::string>& connect) {
  const auto midi = duet::midi::read(file);
  std::vector<std::pair<double, duet::jack::MidiEvent>> events;
  for (const auto& t : midi.tracks)
    for (const auto& e : t.events) {
      duet::jack::MidiEvent m;
      m.size = static_cast<std::uint8_t>(duet::midi::channelBytes(e, m.data));
      if (m.size == 0) continue;
      events.emplace_back(e.seconds, m);
    }
  std::stable_sort(events.begin(), events.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  if (events.empty()) throw duet::Error(file + ": no MIDI events to play");
  duet::jack::MidiPortsConfig jc;
  jc.client = client;
  jc.outPort = "midi_out";
  duet::jack::MidiPorts ports(jc);
  if (connect) ports.connect(ports.outPortName(), *connect);
  const double rate = ports.sampleRate();
  // A quarter second from now, so the first events are not late.
  const std::uint64_t start = ports.now() + static_cast<std::uint64_t>(0.25 * rate);
  std::cerr << "play: " << file << " (" << events.size() << " events, " << events.back().first << " s) from "
            << ports.outPortName() << (connect ? " to " + *connect : std::string()) << "\n";
  std::size_t next = 0;
  while (next < events.size() && !ports.shutdown()) {
    // Queue what falls within the next second, then wait a little.
    const std::uint64_t horizon = ports.now() + static_cast<std::uint64_t>(rate);
    while (next < events.size()) {
      auto e = events[next].second;
      e.frame = start + static_cast<std::uint64_t>(std::llround(events[next].first * rate));
      if (e.frame > horizon || !ports.send(e)) break;
      ++next;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  while (ports.pending() > 0 && !ports.shutdown()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  if (ports.shutdown()) throw duet::Error("play: the JACK server shut down");
  std::cerr << "play: sent " << ports.sent() << " events (" << ports.late() << " late)\n";
  return 0;
}

int cmdPlay(int argc, char** argv) {
  const std::vector<Option> opts = {{"--input", "FILE", "audio file to play"},
                                    {"--midi", "FILE", "or a MIDI file, to a JACK MIDI port of our own (CLIENT:midi_out)"},
                                    {"--connect", "PORT", "with --midi: connect to this JACK MIDI input (e.g. duet-tracker:midi_in)"},
                                    {"--device", "NAME", "output device: 'default' (default) or part of its name"},
                                    {"--client", "NAME", "JACK client name (default duet-play)"},
                                    {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet play", "Usage: duet play --input live.wav [--device NAME] | --midi perf.mid [--connect PORT]",
                                       opts, argc, argv, 2);
  if (a.get("--midi") && a.get("--input")) throw duet::UsageError("--input and --midi exclude each other");
  if (auto m = a.get("--midi")) return playMidi(*m, a.value("--client", "duet-play"), a.get("--connect"));
  if (a.get("--connect")) throw duet::UsageError("--connect is for --midi (JACK MIDI); audio goes to --device");
  auto b = duet::audio::read(a.require("--input"));
  duet::device::PortAudioSession pa(a.value("--client", "duet-play"));
  const std::string dev = a.value("--device", "default");
  // Play at the device's own rate (a JACK server runs at one rate for every client).
  const int idx = pa.find(dev, false);
  for (const auto& d : pa.devices())
    if (d.index == idx && static_cast<int>(d.defaultRate) != b.sampleRate) {
      const int rate = static_cast<int>(d.defaultRate);
      duet::audio::Buffer r{rate, b.channels, {}};
      for (int c = 0; c < b.channels; ++c) {
        std::vector<float> ch(b.frames());
        for (std::size_t i = 0; i < ch.size(); ++i) ch[i] = b.samples[i * b.channels + c];
        const auto rc = duet::audio::resample(ch, b.sampleRate, rate);
        if (r.samples.empty()) r.samples.assign(rc.size() * b.channels, 0.0f);
        for (std::size_t i = 0; i < rc.size() && i * b.channels + c < r.samples.size(); ++i) r.samples[i * b.channels + c] = rc[i];
      }
      b = std::move(r);
    }
  duet::device::FilePlayer player(pa, dev, b.samples, b.channels, b.sampleRate);
  std::cerr << "play: " << a.require("--input") << " (" << b.seconds() << " s) to '" << player.deviceName() << "'\n";
  player.start();
  while (!player.finished()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  return 0;
}

}  // namespace duet::commands
