// duet-animator: receives duet/1 position packets and plays the violin part with FluidSynth at
// the pianist's place. See README.md and configs/README.md.
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <csignal>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "animator/synth/performer.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/triple_buffer.hpp"
#include "common/version.hpp"
#include "protocol/udp/udp.hpp"

namespace {
using Clock = std::chrono::steady_clock;
std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

const std::vector<duet::cli::Option> kOptions = {
    {"--bundle", "DIR", "piece bundle made by 'duet prepare' (required)"},
    {"--listen", "HOST:PORT", "address to receive packets on (default 127.0.0.1:9870)"},
    {"--audio-out", "FILE", "write the violin as produced, on the live timeline (WAV)"},
    {"--soundfont", "FILE|NAME", "soundfont file, or fluid / timgm / musescore"},
    {"--port-file", "FILE", "write the bound UDP port here once listening (for --listen ...:0)"},
    {"--idle-exit", "SECONDS", "stop when no packet came for this long after the first one"},
    {"--config", "FILE", "animator config JSON (see configs/animator.json)"},
    {"--dump-config", "", "print the effective config and exit"},
    {"--quiet", "", "only warnings and errors on stderr"},
    {"--version", "", "print the version and the protocol version"},
    {"--help", "", "show this help"},
};

struct Config {
  animator::FollowerConfig follower;
  animator::ScorePlayerConfig player;
  animator::synth::SynthConfig synth;
  std::string soundfont;
  double blockSeconds = 0.0015;  // ~64 samples at 44.1 kHz: event timing resolution
  double tailSeconds = 1.5;      // release tail written after the last note
};

void readConfig(duet::config::Reader& r, Config& c) {
  auto f = r.child("follower");
  animator::readConfig(f, c.follower);
  auto p = r.child("player");
  p.number("maxGapSeconds", c.player.maxGapSeconds, 0.01, 60);
  p.finish();
  auto s = r.child("synth");
  s.integer("sampleRate", c.synth.sampleRate, 8000, 192000);
  s.number("gain", c.synth.gain, 0, 10);
  s.boolean("reverb", c.synth.reverb);
  s.string("soundfont", c.soundfont);
  s.number("blockSeconds", c.blockSeconds, 0.0005, 0.05);
  s.number("tailSeconds", c.tailSeconds, 0, 30);
  s.finish();
  r.finish();
}

nlohmann::json toJson(const Config& c) {
  return {{"animator",
           {{"follower",
             {{"correctionSeconds", c.follower.correctionSeconds},
              {"resyncSeconds", c.follower.resyncSeconds},
              {"holdSeconds", c.follower.holdSeconds},
              {"maxRateRatio", c.follower.maxRateRatio}}},
            {"player", {{"maxGapSeconds", c.player.maxGapSeconds}}},
            {"synth",
             {{"sampleRate", c.synth.sampleRate},
              {"gain", c.synth.gain},
              {"reverb", c.synth.reverb},
              {"soundfont", c.soundfont},
              {"blockSeconds", c.blockSeconds},
              {"tailSeconds", c.tailSeconds}}}}}};
}

struct Arrival {
  protocol::v1::Position packet;
  double localS;
};

double seconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

int run(int argc, char** argv) {
  duet::cli::Args args(argc, argv, kOptions);
  if (args.has("--help")) {
    std::cout << duet::cli::usage(
        "duet-animator: receives duet/1 position packets and plays the violin part with\n"
        "FluidSynth at the pianist's position and tempo.\n\n"
        "Usage: duet-animator --bundle DIR [--listen HOST:PORT] [--audio-out violin.wav]",
        kOptions);
    return 0;
  }
  if (args.has("--version")) {
    std::cout << "duet-animator " << duet::kVersion << " (protocol " << protocol::v1::kVersion << ")\n";
    return 0;
  }
  if (args.has("--quiet")) duet::log::setLevel(duet::log::Level::kWarn);
  if (!args.positional().empty()) throw duet::UsageError("unexpected argument '" + args.positional()[0] + "'");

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

  const auto bundle = duet::bundle::Bundle::open(args.require("--bundle"));
  const auto midi = duet::midi::read(bundle.file(bundle.manifest().midi));
  std::vector<int> parts;
  if (bundle.manifest().roles.violinTrack >= 0) parts.push_back(bundle.manifest().roles.violinTrack);
  else duet::log::warn("the bundle has no violin part: the animator will stay silent");
  const auto soundfont = animator::synth::resolveSoundfont(cfg.soundfont);

  animator::synth::Synth synth(cfg.synth, soundfont);
  animator::synth::Performer performer(cfg.follower, cfg.player,
                                       animator::ScorePlayer::eventsOf(midi, parts), synth);

  // Network: the receiver thread decodes into a triple buffer; this thread renders.
  boost::asio::io_context io;
  auto [host, port] = duet::cli::parseEndpoint(args.value("--listen", "127.0.0.1:9870"), "--listen");
  duet::TripleBuffer<Arrival> latest;
  std::atomic<double> lastArrivalS{0.0};
  protocol::udp::Receiver receiver(io, protocol::udp::resolve(io, host, port), [&](const protocol::v1::Position& p) {
    const auto now = Clock::now();
    latest.write(Arrival{p, seconds(now)});
    lastArrivalS = seconds(now);
  });
  const auto bound = receiver.localEndpoint();
  if (auto pf = args.get("--port-file")) {
    std::ofstream(*pf) << bound.port() << "\n";
  }
  std::unique_ptr<duet::audio::StreamWriter> out;
  if (auto a = args.get("--audio-out")) out = std::make_unique<duet::audio::StreamWriter>(*a, cfg.synth.sampleRate, 2);
  receiver.start();
  std::thread net([&] { io.run(); });
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  duet::log::info("listening on " + bound.address().to_string() + ":" + std::to_string(bound.port()) +
                  ", soundfont " + soundfont.string());

  const int sr = cfg.synth.sampleRate;
  const int block = std::max(16, static_cast<int>(cfg.blockSeconds * sr));
  std::vector<float> buf(static_cast<std::size_t>(block) * 2);
  animator::LiveClock clock;
  std::uint64_t cursor = 0;  // next output sample on the live timeline
  bool started = false;
  Arrival a{};
  while (!g_stop) {
    if (latest.read(a)) {
      if (clock.observe(a.packet, a.localS) && started)
        duet::log::info("tracker session changed: following the new session");
      performer.onPacket(a.packet);
      if (!started) {
        started = true;
        // Nothing sounded before the first packet: silence up to its live time.
        cursor = static_cast<std::uint64_t>(a.packet.liveS * sr);
        if (out) out->writeSilence(cursor);
      }
    }
    if (started) {
      const double nowLive = clock.liveAt(seconds(Clock::now()));
      while ((cursor + block) <= nowLive * sr) {
        performer.renderBlock(double(cursor) / sr, buf.data(), block);
        if (out) out->writeFrames(buf.data(), static_cast<std::size_t>(block));
        cursor += static_cast<std::uint64_t>(block);
      }
      if (idleExit > 0) {
        if (seconds(Clock::now()) - lastArrivalS.load() > idleExit) break;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  // Release everything and let the tails ring out, on the same timeline.
  performer.stop();
  if (out) {
    const int tail = static_cast<int>(cfg.tailSeconds * sr);
    for (int done = 0; done < tail; done += block) {
      synth.render(buf.data(), block);
      out->writeFrames(buf.data(), static_cast<std::size_t>(block));
    }
    out->close();
  }
  receiver.stop();
  io.stop();
  net.join();
  nlohmann::json counters = receiver.counters().toJson();
  counters["notes_started"] = performer.player().notesStarted();
  counters["seeks"] = performer.player().seeks();
  counters["resyncs"] = performer.follower().resyncs();
  counters["audio_out_s"] = out ? double(out->framesWritten()) / sr : 0.0;
  std::cout << counters.dump() << std::endl;
  return 0;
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
