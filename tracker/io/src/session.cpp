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
#include "common/jack/audio.hpp"
#include "common/jack/midi.hpp"
#include "tracker/io/runner.hpp"
#include "tracker/symbolic.hpp"
#include "tracker/io/thread_pool.hpp"

namespace tracker::io {
namespace fs = std::filesystem;

namespace {
// What a status line shows of an estimate (bar and beat from the score).
Status statusOf(const Estimate& e, const duet::midi::File& score) {
  Status st;
  st.liveS = e.liveS;
  std::tie(st.bar, st.beat) = score.barBeatAtSeconds(e.refS);
  st.bpm = e.tempoBpm;
  st.state = e.state;
  st.confidence = e.confidence;
  st.levelDb = e.levelDb;
  return st;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}
}  // namespace

struct Session::Impl {
  SessionOptions opt;
  duet::bundle::Bundle bundle;
  // The audio tracker's piece, or (MIDI input) the symbolic tracker's: no features loaded.
  std::unique_ptr<Piece> piece;
  std::unique_ptr<SymbolicPiece> notes;
  duet::midi::File score;
  boost::asio::io_context io;
  std::unique_ptr<protocol::udp::Sender> sender;
  std::unique_ptr<TraceWriter> trace;
  std::unique_ptr<ThreadPoolExecutor> pool;
  std::unique_ptr<Tracker> tracker;
  std::unique_ptr<SymbolicTracker> symbolic;
  std::unique_ptr<duet::jack::MidiPorts> jack;
  // Cues: a socket on its own io_context and thread (the tracking thread never waits for it).
  boost::asio::io_context controlIo;
  std::unique_ptr<protocol::udp::CueReceiver> cues;
  duet::TripleBuffer<protocol::v1::Cue> cueSlot;
  explicit Impl(const SessionOptions& o)
      : opt(o), bundle(duet::bundle::Bundle::open(o.bundle)), score(duet::midi::read(bundle.file(bundle.manifest().midi))) {
    if (o.midiFile || o.midiIn) notes = std::make_unique<SymbolicPiece>(SymbolicPiece::load(bundle));
    else piece = std::make_unique<Piece>(Piece::load(bundle));
  }
};

Session::Session(const SessionOptions& o) {
  const int inputs = int(o.device.has_value()) + int(o.input.has_value()) + int(o.midiFile.has_value()) +
                     int(o.midiIn.has_value()) + int(o.jack);
  if (inputs > 1) throw duet::UsageError("--input, --device, --jack, --midi-file and --midi-in exclude each other: give one");
  if (inputs == 0) throw duet::UsageError("missing required option '--input', '--device', '--jack', '--midi-file' or '--midi-in' (see --help)");
  if (o.connect && !o.jack) throw duet::UsageError("--connect is for --jack (the MIDI input connects with --midi-in PORT)");
  if (o.offline && (o.device || o.midiIn || o.jack)) throw duet::UsageError("--offline is for --input and --midi-file: a live input plays at its own pace");
  if (o.midiChannel < -1 || o.midiChannel > 15) throw duet::UsageError("--midi-channel must be 1..16");
  if (o.midiChannel >= 0 && !o.midiFile && !o.midiIn) throw duet::UsageError("--midi-channel is for --midi-file and --midi-in");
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
  if (s.piece) {
    s.pool = std::make_unique<ThreadPoolExecutor>(o.threads);
    s.tracker = std::make_unique<Tracker>(o.config, *s.piece, s.pool.get());
  } else {
    s.symbolic = std::make_unique<SymbolicTracker>(o.config.symbolic, *s.notes);
  }
  if (o.midiIn) {
    duet::jack::MidiPortsConfig jc;
    jc.client = "duet-tracker";
    jc.inPort = "midi_in";
    s.jack = std::make_unique<duet::jack::MidiPorts>(jc);
    if (!o.midiIn->empty()) s.jack->connect(*o.midiIn, s.jack->inPortName());
  }
}

Session::~Session() = default;

nlohmann::json Session::run(const std::atomic<bool>& stop, const std::function<void(const Status&)>& onStatus) {
  auto& s = *m;
  const auto& o = s.opt;
  std::thread control;
  if (s.cues) {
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
  if (s.symbolic) return runSymbolic(stop, onStatus);
  const int rate = s.piece->features.sampleRate;
  Runner runner(*s.tracker, s.trace.get(), s.sender.get());
  if (s.cues) runner.setCues(&s.cueSlot);
  if (onStatus) {
    const int every = std::max(1, static_cast<int>(std::lround(0.25 * rate / s.piece->features.hopSamples)));
    runner.setObserver(
        [&s, &onStatus](const Estimate& e) { onStatus(statusOf(e, s.score)); },
        every);
  }
  RunStats stats;
  nlohmann::json jackJson;
  if (o.jack) {
    duet::jack::JackInput input(o.connect.value_or(""), rate);
    duet::log::info("live tracking from JACK port " + input.deviceName() + (o.connect ? " <- " + *o.connect : std::string(" (not connected)")) +
                    " (" + std::to_string(int(input.deviceRate())) + " Hz) against " + s.bundle.dir().string());
    stats = runner.runDevice(input, stop, o.durationSeconds);
    if (stats.inputLost) duet::log::error("the JACK server shut down: input lost after " + std::to_string(stats.audioSeconds) + " s");
    jackJson = {{"port", input.deviceName()}, {"rate", input.deviceRate()}, {"xruns", input.xruns()},
                {"input_latency_ms", input.inputLatency() * 1000}, {"input_lost", stats.inputLost}};
  } else if (o.device) {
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
      if (samples.size() < static_cast<std::size_t>(s.piece->features.hopSamples))
        throw duet::Error(input + ": audio is shorter than one frame");
      duet::log::info("real-time tracking of " + input + " (" + std::to_string(samples.size() / rate) + " s) against " +
                      s.bundle.dir().string());
      stats = runner.runRealtime(samples, stop);
    }
  }
  auto summary = summarise(stats, s.tracker->last(), s.tracker->cues());
  if (!jackJson.is_null()) summary["jack"] = jackJson;
  return summary;
}

nlohmann::json Session::summarise(const RunStats& stats, const Estimate& last, std::uint64_t cuesApplied) const {
  auto& s = *m;
  nlohmann::json cueCounters;
  if (s.cues) {
    cueCounters = s.cues->counters();
    cueCounters["applied"] = cuesApplied;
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
  if (s.symbolic) {
    summary["midi"] = {{"notes", stats.notes}, {"events", s.symbolic->events()}};
    if (s.jack)
      summary["midi"].update({{"received", s.jack->received()}, {"dropped", s.jack->dropped()}, {"xruns", s.jack->xruns()},
                              {"input_lost", stats.inputLost}});
  }
  return summary;
}

nlohmann::json Session::runSymbolic(const std::atomic<bool>& stop, const std::function<void(const Status&)>& onStatus) {
  auto& s = *m;
  const auto& o = s.opt;
  SymbolicRunner runner(*s.symbolic, s.trace.get(), s.sender.get());
  if (s.cues) runner.setCues(&s.cueSlot);
  if (onStatus)
    runner.setObserver(
        [&s, &onStatus](const Estimate& e) { onStatus(statusOf(e, s.score)); },
        12);
  RunStats stats;
  if (s.jack) {
    duet::log::info("following MIDI from JACK port " + s.jack->inPortName() +
                    (o.midiIn->empty() ? std::string(" (not connected: jack_connect it)") : " <- " + *o.midiIn) + " against " +
                    s.bundle.dir().string());
    stats = runner.runJack(*s.jack, o.midiChannel, stop, o.durationSeconds);
    if (stats.inputLost) duet::log::error("the JACK server shut down: MIDI input lost after " + std::to_string(stats.audioSeconds) + " s");
  } else {
    const auto file = duet::midi::read(*o.midiFile);
    const auto notes = performanceNotes(file, o.midiChannel);
    if (notes.empty())
      throw duet::Error(o.midiFile->string() + ": no notes to follow" +
                        (o.midiChannel >= 0 ? " on channel " + std::to_string(o.midiChannel + 1) : std::string()));
    duet::log::info(std::string(o.offline ? "offline" : "real-time") + " tracking of " + o.midiFile->string() + " (" +
                    std::to_string(notes.size()) + " notes) against " + s.bundle.dir().string());
    stats = runner.runNotes(notes, o.leadInSeconds, !o.offline, stop);
  }
  return summarise(stats, s.symbolic->last(), s.symbolic->cues());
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
  t.boolean("jack", o.jack);
  text(t, "connect", o.connect);
  path(t, "midiFile", o.midiFile, base);
  // "" or absent: no MIDI input; "-": our port, connected by hand; otherwise the port to connect.
  std::optional<std::string> midiIn;
  text(t, "midiIn", midiIn);
  if (midiIn && !midiIn->empty()) o.midiIn = *midiIn == "-" ? "" : *midiIn;
  if (const auto* ch = t.raw("midiChannel"); ch && !ch->is_null()) {
    int c = 0;
    t.integer("midiChannel", c, 1, 16);
    o.midiChannel = c - 1;
  }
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
            {"jack", o.jack},
            {"connect", t(o.connect)},
            {"midiFile", p(o.midiFile)},
            {"midiIn", o.midiIn ? (o.midiIn->empty() ? "-" : *o.midiIn) : std::string()},
            {"midiChannel", o.midiChannel >= 0 ? nlohmann::json(o.midiChannel + 1) : nlohmann::json(nullptr)},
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
