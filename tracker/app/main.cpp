// duet-tracker: follows a live piano against a prepared bundle and sends duet/1 position
// packets every 20 ms. See README.md and configs/README.md.
#include <algorithm>
#include <cmath>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <csignal>
#include <iostream>
#include <nlohmann/json.hpp>

#include "common/audio_file.hpp"
#include "common/cli.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "protocol/v1/messages.hpp"
#include "tracker/io/runner.hpp"
#include "tracker/io/thread_pool.hpp"

namespace {
std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

const std::vector<duet::cli::Option> kOptions = {
    {"--bundle", "DIR", "piece bundle made by 'duet prepare' (required)"},
    {"--input", "FILE", "live audio file (WAV/FLAC/OGG), played as if live"},
    {"--device", "NAME", "live audio from a PortAudio input device: 'default' or part of its name"},
    {"--list-devices", "", "list the audio devices PortAudio sees and exit"},
    {"--duration", "SECONDS", "with --device: stop after this much audio (default: until SIGINT)"},
    {"--offline", "", "process the input as fast as the CPU allows (decoded on a second thread as it is tracked)"},
    {"--realtime", "", "process the input at the live pace (default with --input)"},
    {"--lead-in", "SECONDS", "silence before the input starts (default 0)"},
    {"--trace", "FILE", "write one CSV row per frame (live_s,rehearsal_s,reference_s,tempo,state,...)"},
    {"--send", "HOST:PORT", "send packets to this address (repeatable; a multicast group reaches several animators)"},
    {"--key", "FILE", "sign every packet with this shared key (HMAC-SHA256; give the animator the same)"},
    {"--osc", "HOST:PORT", "also send the position as OSC (Max, Pure Data, SuperCollider; repeatable)"},
    {"--multicast-if", "ADDR", "interface address multicast goes out of (default 127.0.0.1: this machine only)"},
    {"--allow-network", "", "allow --send/--osc/--multicast-if beyond loopback (other machines)"},
    {"--threads", "N", "threads for the online-DTW trackers, the caller included (default 1: measured fastest, see tracker/README.md)"},
    {"--config", "FILE", "tracker config JSON (see configs/tracker.json)"},
    {"--dump-config", "", "print the effective config and exit"},
    {"--quiet", "", "only warnings and errors on stderr"},
    {"--version", "", "print the version and the protocol version"},
    {"--help", "", "show this help"},
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

int run(int argc, char** argv) {
  duet::cli::Args args(argc, argv, kOptions);
  if (args.has("--help")) {
    std::cout << duet::cli::usage(
        "duet-tracker: follows a live pianist against a rehearsed recording and sends a duet/1\n"
        "position packet every 20 ms over UDP.\n\n"
        "Usage: duet-tracker --bundle DIR (--input FILE [--offline|--realtime] | --device NAME)\n"
        "                    [--trace FILE] [--send HOST:PORT]... [--config FILE]",
        kOptions);
    return 0;
  }
  if (args.has("--version")) {
    std::cout << "duet-tracker " << duet::kVersion << " (protocol " << protocol::v1::kVersion << ")\n";
    return 0;
  }
  if (args.has("--quiet")) duet::log::setLevel(duet::log::Level::kWarn);
  if (!args.positional().empty()) throw duet::UsageError("unexpected argument '" + args.positional()[0] + "'");

  tracker::TrackerConfig cfg;
  duet::config::Errors errors;
  nlohmann::json cfgJson;
  if (auto path = args.get("--config")) cfgJson = duet::config::loadJsonFile(*path);
  {
    duet::config::Reader root(cfgJson.is_null() ? nullptr : &cfgJson, "", errors.sink());
    auto section = root.child("tracker");
    tracker::readConfig(section, cfg);
    root.finish();
  }
  errors.throwIfErrors(args.value("--config", "config"));
  if (args.has("--dump-config")) {
    std::cout << nlohmann::json{{"tracker", tracker::toJson(cfg)}}.dump(2) << "\n";
    return 0;
  }
  if (args.has("--list-devices")) {
    duet::device::PortAudioSession pa("duet-tracker");
    for (const auto& d : pa.devices())
      std::cout << d.index << ": " << d.name << " (" << d.hostApi << ", " << d.inputs << " in, " << d.outputs
                << " out, " << d.defaultRate << " Hz)\n";
    return 0;
  }
  if (args.has("--offline") && args.has("--realtime"))
    throw duet::UsageError("--offline and --realtime exclude each other");
  if (args.has("--device") && args.has("--input")) throw duet::UsageError("--device and --input exclude each other");
  if (!args.has("--device") && !args.has("--input")) throw duet::UsageError("missing required option '--input' or '--device' (see --help)");
  const double duration = args.number("--duration", 0.0);
  if (duration < 0) throw duet::UsageError("--duration must be >= 0");
  const double leadIn = args.number("--lead-in", 0.0);
  if (leadIn < 0 || leadIn > 600) throw duet::UsageError("--lead-in must be in [0, 600] seconds");

  const auto bundle = duet::bundle::Bundle::open(args.require("--bundle"));
  const auto piece = tracker::Piece::load(bundle);

  // Sockets before audio: a bad address fails fast.
  boost::asio::io_context io;
  std::vector<boost::asio::ip::udp::endpoint> targets;
  const bool allowNetwork = args.has("--allow-network");
  const std::string multicastIf = args.value("--multicast-if", "127.0.0.1");
  if (args.has("--multicast-if"))
    protocol::udp::requireOnMachine(multicastIf, allowNetwork, "--multicast-if", "--allow-network");
  for (const auto& s : args.all("--send")) {
    auto [host, port] = duet::cli::parseEndpoint(s, "--send");
    if (port == 0) throw duet::UsageError("--send '" + s + "': port 0 is not a destination");
    targets.push_back(protocol::udp::resolve(io, host, port));
    protocol::udp::requireOnMachine(targets.back(), multicastIf, allowNetwork, "--send", "--allow-network");
  }
  std::vector<boost::asio::ip::udp::endpoint> oscTargets;
  for (const auto& s : args.all("--osc")) {
    auto [host, port] = duet::cli::parseEndpoint(s, "--osc");
    if (port == 0) throw duet::UsageError("--osc '" + s + "': port 0 is not a destination");
    oscTargets.push_back(protocol::udp::resolve(io, host, port));
    protocol::udp::requireOnMachine(oscTargets.back(), multicastIf, allowNetwork, "--osc", "--allow-network");
  }
  std::unique_ptr<protocol::udp::Sender> sender;
  if (!targets.empty() || !oscTargets.empty())
    sender = std::make_unique<protocol::udp::Sender>(io, targets, multicastIf, oscTargets);
  if (auto k = args.get("--key")) {
    if (!sender) throw duet::UsageError("--key signs packets: add --send HOST:PORT");
    sender->setKey(protocol::v1::Key::load(*k));
  }
  std::unique_ptr<tracker::io::TraceWriter> trace;
  if (auto t = args.get("--trace")) trace = std::make_unique<tracker::io::TraceWriter>(*t);

  const double threads = args.number("--threads", 1);
  if (threads < 1 || threads > 16 || threads != std::floor(threads)) throw duet::UsageError("--threads must be 1..16");
  tracker::io::ThreadPoolExecutor pool(static_cast<int>(threads));
  tracker::Tracker trk(cfg, piece, &pool);
  tracker::io::Runner runner(trk, trace.get(), sender.get());
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  tracker::io::RunStats stats;
  if (auto dev = args.get("--device")) {
    duet::device::PortAudioSession pa("duet-tracker");
    duet::device::DeviceInput input(pa, *dev, piece.features.sampleRate);
    duet::log::info("live tracking from '" + input.deviceName() + "' (" + std::to_string(int(input.deviceRate())) +
                    " Hz) against " + bundle.dir().string());
    stats = runner.runDevice(input, g_stop, duration);
  } else {
    const std::string input = args.require("--input");
    const auto leadInSamples = static_cast<std::size_t>(leadIn * piece.features.sampleRate);
    if (args.has("--offline")) {
      // Decoded on a second thread while it is tracked.
      duet::audio::MonoReader reader(input, piece.features.sampleRate);
      duet::log::info("offline tracking of " + input + " (" + std::to_string(static_cast<long>(reader.headerSeconds())) +
                      " s) against " + bundle.dir().string());
      stats = runner.runOffline(reader, leadInSamples, g_stop);
      if (stats.frames == 0 && !g_stop) throw duet::Error(input + ": audio is shorter than one frame");
    } else {
      auto samples = duet::audio::readMono(input, piece.features.sampleRate);
      samples.insert(samples.begin(), leadInSamples, 0.0f);
      if (samples.size() < static_cast<std::size_t>(piece.features.hopSamples))
        throw duet::Error(input + ": audio is shorter than one frame");
      duet::log::info("real-time tracking of " + input + " (" + std::to_string(samples.size() / piece.features.sampleRate) +
                      " s) against " + bundle.dir().string());
      stats = runner.runRealtime(samples, g_stop);
    }
  }
  const auto& last = trk.last();
  nlohmann::json summary = {
      {"frames", stats.frames},
      {"audio_s", stats.audioSeconds},
      {"wall_s", stats.wallSeconds},
      {"realtime_factor", stats.wallSeconds > 0 ? stats.audioSeconds / stats.wallSeconds : 0.0},
      {"compute_us_p50", percentile(stats.computeMicros, 0.5)},
      {"compute_us_p99", percentile(stats.computeMicros, 0.99)},
      {"packets_sent", stats.packetsSent},
      {"send_failures", stats.sendFailures},
      {"ring_overruns", stats.overruns},
      {"final_state", tracker::toString(last.state)},
      {"final_reference_s", last.refS},
  };
  std::cout << summary.dump() << std::endl;
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  duet::log::setProgramName("duet-tracker");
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
