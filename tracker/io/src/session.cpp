#include "tracker/io/session.hpp"

#include <algorithm>
#include <boost/asio/io_context.hpp>
#include <cmath>
#include <thread>

#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/config.hpp"
#include "common/device/device.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/midi.hpp"
#include "protocol/udp/cue.hpp"
#include "protocol/udp/udp.hpp"
#include "tracker/io/runner.hpp"
#include "tracker/io/thread_pool.hpp"

namespace tracker::io {
namespace fs = std::filesystem;

namespace {
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}
}  // namespace

struct Session::Impl {
  SessionOptions opt;
  duet::bundle::Bundle bundle;
  Piece piece;
  duet::midi::File score;
  boost::asio::io_context io;
  std::unique_ptr<protocol::udp::Sender> sender;
  std::unique_ptr<TraceWriter> trace;
  std::unique_ptr<ThreadPoolExecutor> pool;
  std::unique_ptr<Tracker> tracker;
  // Cues: a socket on its own io_context and thread (the tracking thread never waits for it).
  boost::asio::io_context controlIo;
  std::unique_ptr<protocol::udp::CueReceiver> cues;
  duet::TripleBuffer<protocol::v1::Cue> cueSlot;
  explicit Impl(const SessionOptions& o)
      : opt(o), bundle(duet::bundle::Bundle::open(o.bundle)), piece(Piece::load(bundle)),
        score(duet::midi::read(bundle.file(bundle.manifest().midi))) {}
};

Session::Session(const SessionOptions& o) {
  if (o.device && o.input) throw duet::UsageError("--device and --input exclude each other");
  if (!o.device && !o.input) throw duet::UsageError("missing required option '--input' or '--device' (see --help)");
  if (o.offline && o.device) throw duet::UsageError("--offline is for --input files: a device plays at its own pace");
  if (o.durationSeconds < 0) throw duet::UsageError("--duration must be >= 0");
  if (o.leadInSeconds < 0 || o.leadInSeconds > 600) throw duet::UsageError("--lead-in must be in [0, 600] seconds");
  if (o.threads < 1 || o.threads > 16) throw duet::UsageError("--threads must be 1..16");
  if (o.key && o.send.empty() && !o.control) throw duet::UsageError("--key signs packets: add --send HOST:PORT");
  m = std::make_unique<Impl>(o);
  auto& s = *m;
  // Sockets before audio: a bad address fails fast.
  const bool allow = o.allowNetwork;
  const std::string multicastIf = o.multicastIf.value_or("127.0.0.1");
  if (o.multicastIf) protocol::udp::requireOnMachine(multicastIf, allow, "--multicast-if", "--allow-network");
  auto resolveAll = [&](const std::vector<std::string>& list, const char* what) {
    std::vector<boost::asio::ip::udp::endpoint> out;
    for (const auto& t : list) {
      auto [host, port] = duet::cli::parseEndpoint(t, what);
      if (port == 0) throw duet::UsageError(std::string(what) + " '" + t + "': port 0 is not a destination");
      out.push_back(protocol::udp::resolve(s.io, host, port));
      protocol::udp::requireOnMachine(out.back(), multicastIf, allow, what, "--allow-network");
    }
    return out;
  };
  auto targets = resolveAll(o.send, "--send");
  auto oscTargets = resolveAll(o.osc, "--osc");
  if (!targets.empty() || !oscTargets.empty())
    s.sender = std::make_unique<protocol::udp::Sender>(s.io, targets, multicastIf, oscTargets);
  if (o.key && s.sender) s.sender->setKey(protocol::v1::Key::load(*o.key));
  if (o.control) {
    auto [host, port] = duet::cli::parseEndpoint(*o.control, "--control");
    const auto at = protocol::udp::resolve(s.controlIo, host, port);
    protocol::udp::requireOnMachine(at, multicastIf, allow, "--control", "--allow-network");
    s.cues = std::make_unique<protocol::udp::CueReceiver>(s.controlIo, at, [&s](const protocol::v1::Cue& c) { s.cueSlot.write(c); });
    if (o.key) s.cues->setKey(protocol::v1::Key::load(*o.key));
  }
  if (o.trace) s.trace = std::make_unique<TraceWriter>(*o.trace);
  s.pool = std::make_unique<ThreadPoolExecutor>(o.threads);
  s.tracker = std::make_unique<Tracker>(o.config, s.piece, s.pool.get());
}

Session::~Session() = default;

nlohmann::json Session::run(const std::atomic<bool>& stop, const std::function<void(const Status&)>& onStatus) {
  auto& s = *m;
  const auto& o = s.opt;
  const int rate = s.piece.features.sampleRate;
  Runner runner(*s.tracker, s.trace.get(), s.sender.get());
  std::thread control;
  if (s.cues) {
    runner.setCues(&s.cueSlot);
    s.cues->start();
    const auto at = s.cues->localEndpoint();
    duet::log::info("listening for cues on " + at.address().to_string() + ":" + std::to_string(at.port()));
    control = std::thread([&s] {
      try {
        s.controlIo.run();
      } catch (const std::exception& e) {
        duet::log::error(std::string("control thread: ") + e.what());
      }
    });
  }
  struct Joiner {
    Impl& s;
    std::thread& t;
    ~Joiner() {
      if (!t.joinable()) return;
      s.controlIo.stop();
      t.join();
    }
  } joiner{s, control};
  if (onStatus) {
    const int every = std::max(1, static_cast<int>(std::lround(0.25 * rate / s.piece.features.hopSamples)));
    runner.setObserver(
        [&s, &onStatus](const Estimate& e) {
          Status st;
          st.liveS = e.liveS;
          std::tie(st.bar, st.beat) = s.score.barBeatAtSeconds(e.refS);
          st.bpm = e.tempoBpm;
          st.state = e.state;
          st.confidence = e.confidence;
          st.levelDb = e.levelDb;
          onStatus(st);
        },
        every);
  }
  RunStats stats;
  if (o.device) {
    duet::device::PortAudioSession pa("duet-tracker");
    duet::device::DeviceInput input(pa, *o.device, rate);
    duet::log::info("live tracking from '" + input.deviceName() + "' (" + std::to_string(int(input.deviceRate())) +
                    " Hz) against " + s.bundle.dir().string());
    stats = runner.runDevice(input, stop, o.durationSeconds);
  } else {
    const std::string input = o.input->string();
    const auto leadIn = static_cast<std::size_t>(o.leadInSeconds * rate);
    if (o.offline) {
      // Decoded on a second thread while it is tracked.
      duet::audio::MonoReader reader(input, rate);
      duet::log::info("offline tracking of " + input + " (" + std::to_string(static_cast<long>(reader.headerSeconds())) +
                      " s) against " + s.bundle.dir().string());
      stats = runner.runOffline(reader, leadIn, stop);
      if (stats.frames == 0 && !stop) throw duet::Error(input + ": audio is shorter than one frame");
    } else {
      auto samples = duet::audio::readMono(input, rate);
      samples.insert(samples.begin(), leadIn, 0.0f);
      if (samples.size() < static_cast<std::size_t>(s.piece.features.hopSamples))
        throw duet::Error(input + ": audio is shorter than one frame");
      duet::log::info("real-time tracking of " + input + " (" + std::to_string(samples.size() / rate) + " s) against " +
                      s.bundle.dir().string());
      stats = runner.runRealtime(samples, stop);
    }
  }
  const auto& last = s.tracker->last();
  nlohmann::json cueCounters;
  if (s.cues) {
    cueCounters = s.cues->counters();
    cueCounters["applied"] = s.tracker->cues();
  }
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
      {"final_state", toString(last.state)},
      {"final_reference_s", last.refS},
  };
  if (s.cues) summary["cues"] = cueCounters;
  return summary;
}

void readSessionFile(const fs::path& file, SessionOptions& o) {
  using namespace duet::config;
  const auto json = loadJsonFile(file);
  const fs::path base = file.parent_path();
  Errors errors;
  Reader root(&json, "", errors.sink());
  int version = 1;
  root.integer("session", version, 1, 1);
  std::optional<fs::path> bundle;
  if (!o.bundle.empty()) bundle = o.bundle;
  path(root, "bundle", bundle, base);
  if (bundle) o.bundle = *bundle;
  path(root, "key", o.key, base);
  (void)root.raw("animator");  // the animator's to check
  auto t = root.child("tracker");
  configValue(t, "config", base, [&o](Reader& cr) {
    auto section = cr.child("tracker");
    readConfig(section, o.config);
  });
  path(t, "input", o.input, base);
  text(t, "device", o.device);
  t.boolean("offline", o.offline);
  t.number("duration", o.durationSeconds, 0, 1e7);
  t.number("leadIn", o.leadInSeconds, 0, 600);
  path(t, "trace", o.trace, base);
  t.strings("send", o.send);
  t.strings("osc", o.osc);
  text(t, "multicastIf", o.multicastIf);
  t.boolean("allowNetwork", o.allowNetwork);
  t.integer("threads", o.threads, 1, 16);
  text(t, "control", o.control);
  t.finish();
  root.finish();
  errors.throwIfErrors(file.string());
}

nlohmann::json sessionJson(const SessionOptions& o) {
  auto p = [](const std::optional<fs::path>& v) { return nlohmann::json(v ? v->string() : std::string()); };
  auto t = [](const std::optional<std::string>& v) { return nlohmann::json(v.value_or("")); };
  return {{"session", 1},
          {"bundle", o.bundle.string()},
          {"key", p(o.key)},
          {"tracker",
           {{"config", nlohmann::json{{"tracker", toJson(o.config)}}},
            {"input", p(o.input)},
            {"device", t(o.device)},
            {"offline", o.offline},
            {"duration", o.durationSeconds},
            {"leadIn", o.leadInSeconds},
            {"trace", p(o.trace)},
            {"send", o.send},
            {"osc", o.osc},
            {"multicastIf", t(o.multicastIf)},
            {"allowNetwork", o.allowNetwork},
            {"threads", o.threads},
            {"control", t(o.control)}}}};
}

}  // namespace tracker::io
