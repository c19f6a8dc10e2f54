// The operator's console: commands as data, the token and the rate limit; the violin obeying
// them (the performer, through FluidSynth); the HTTP API, the page and the WebSocket over real
// sockets (Boost.Beast clients), bad tokens, bad commands and floods; OSC through liblo.
#include <gtest/gtest.h>
#include <lo/lo.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include "animator/console/command.hpp"
#include "animator/console/osc_control.hpp"
#include "animator/console/server.hpp"
#include "animator/synth/midi_out.hpp"
#include "animator/synth/performer.hpp"
#include "common/midi.hpp"
#include "midi_builder.hpp"
#include "packets.hpp"
#include "score_events.hpp"

using namespace animator;
using namespace animator::console;
using synth::ControlKind;
namespace beast = boost::beast;
namespace http = beast::http;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

namespace {
// 16 bars of 4/4 at 120 bpm: bar b starts at 2 (b - 1) seconds.
const duet::midi::File& score() {
  static const duet::midi::File f = duet::midi::parse(duet::test::smallDuet(16, 120), "duet.mid");
  return f;
}
const Bars& bars() {
  static const Bars b(score());
  return b;
}
Parsed parse(const char* body) { return parseCommand(std::string_view(body), bars()); }
}  // namespace

TEST(ConsoleCommand, ParsesEveryCommandAndConvertsABarToItsTime) {
  EXPECT_EQ(bars().count(), 16);
  EXPECT_NEAR(bars().seconds(5), 8.0, 1e-9);
  for (const auto& [body, kind] : std::vector<std::pair<const char*, ControlKind>>{
           {R"({"cmd":"hold"})", ControlKind::kHold}, {R"({"cmd":"resume"})", ControlKind::kResume},
           {R"({"cmd":"mute"})", ControlKind::kMute}, {R"({"cmd":"unmute"})", ControlKind::kUnmute},
           {R"({"cmd":"panic"})", ControlKind::kPanic}}) {
    const auto p = parse(body);
    ASSERT_TRUE(p.ok) << body << ": " << p.error;
    EXPECT_EQ(p.command.control.kind, kind);
  }
  auto jump = parse(R"({"cmd":"jump","bar":5})");
  ASSERT_TRUE(jump.ok);
  EXPECT_EQ(jump.command.control.kind, ControlKind::kJump);
  EXPECT_EQ(jump.command.bar, 5);
  EXPECT_NEAR(jump.command.control.value, 8.0, 1e-9);
  EXPECT_EQ(jump.command.describe(), "jump to bar 5 (8.00 s)");
  auto vol = parse(R"({"cmd":"volume","value":0.5})");
  ASSERT_TRUE(vol.ok);
  EXPECT_DOUBLE_EQ(vol.command.control.value, 0.5);
  auto lead = parse(R"({"cmd":"lead","ms":-5})");
  ASSERT_TRUE(lead.ok);
  EXPECT_DOUBLE_EQ(lead.command.control.value, -0.005);
  EXPECT_EQ(lead.command.describe(), "lead -5.0 ms");
}

TEST(ConsoleCommand, RefusesBadCommandsNamingTheProblem) {
  const std::vector<std::pair<const char*, const char*>> bad = {
      {"hold", "not JSON"},
      {"[1,2]", "JSON object"},
      {R"({"command":"hold"})", "'cmd' is missing"},
      {R"({"cmd":7})", "'cmd' is missing"},
      {R"({"cmd":"explode"})", "unknown command 'explode'"},
      {R"({"cmd":"jump"})", "'bar' is missing"},
      {R"({"cmd":"jump","bar":"5"})", "'bar' must be a number"},
      {R"({"cmd":"jump","bar":0})", "'bar' must be in [1, 16]"},
      {R"({"cmd":"jump","bar":17})", "'bar' must be in [1, 16]"},
      {R"({"cmd":"jump","bar":2.5})", "whole number"},
      {R"({"cmd":"volume","value":3})", "'value' must be in [0, 2]"},
      {R"({"cmd":"volume","value":-0.1})", "'value' must be in [0, 2]"},
      {R"({"cmd":"lead","ms":1e9})", "'ms' must be in [-500, 500]"},
      {R"({"cmd":"lead"})", "'ms' is missing"},
  };
  for (const auto& [body, message] : bad) {
    const auto p = parse(body);
    EXPECT_FALSE(p.ok) << body;
    EXPECT_NE(p.error.find(message), std::string::npos) << body << " -> " << p.error;
  }
}

TEST(ConsoleToken, IsRandomComparedInConstantTimeAndReadFromABearerHeader) {
  const auto a = makeToken(), b = makeToken();
  EXPECT_EQ(a.size(), 32u);
  EXPECT_EQ(a.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(a, b);
  EXPECT_TRUE(tokenMatches(a, a));
  EXPECT_FALSE(tokenMatches(b, a));
  EXPECT_FALSE(tokenMatches(a.substr(0, 31), a));
  EXPECT_FALSE(tokenMatches(a + "x", a));
  EXPECT_FALSE(tokenMatches("", a));
  EXPECT_FALSE(tokenMatches("", ""));  // no token configured: nothing matches
  EXPECT_EQ(bearer("Bearer abc"), "abc");
  EXPECT_EQ(bearer("bearer abc"), "");
  EXPECT_EQ(bearer("Bearer "), "");
  EXPECT_EQ(bearer("Basic abc"), "");
}

TEST(ConsoleRateLimit, AllowsTheBurstThenTheRate) {
  RateLimit r(2.0, 3.0);
  EXPECT_TRUE(r.allow(0.0));
  EXPECT_TRUE(r.allow(0.0));
  EXPECT_TRUE(r.allow(0.0));
  EXPECT_FALSE(r.allow(0.0));
  EXPECT_FALSE(r.allow(0.2));  // 0.4 of a token back
  EXPECT_TRUE(r.allow(0.6));   // 1.2
  EXPECT_FALSE(r.allow(0.6));
  EXPECT_TRUE(r.allow(100.0));  // refilled, but never beyond the burst
  EXPECT_TRUE(r.allow(100.0));
  EXPECT_TRUE(r.allow(100.0));
  EXPECT_FALSE(r.allow(100.0));
}

// ---------------------------------------------------------------------------------------------
// The violin obeys: a Performer with FluidSynth, packets at tempo 1 (ref = live), rendered in
// 2 ms blocks; notes every 0.25 s from 0.5 s on.
namespace {
struct Violin {
  synth::Synth synth{[] {
                       synth::SynthConfig c;
                       c.sampleRate = 48000;
                       return c;
                     }(),
                     synth::defaultSoundfont()};
  synth::Performer perf;
  duet::SpscRing<synth::SoundedNote> log{1024};
  std::vector<synth::SoundedNote> heard;
  double live = 0;
  std::uint64_t seq = 0;
  double lastPeak = 0;
  Violin() : perf(FollowerConfig{}, ScorePlayerConfig{}, notes(), synth) { perf.setNoteLog(&log); }
  static std::vector<ScoreEvent> notes() {
    std::vector<double> refs;
    for (double t = 0.5; t < 30; t += 0.25) refs.push_back(t);
    return duet::test::violinPart(refs, 0.2, [](std::size_t i) { return 60 + int(i % 12); });
  }
  // Plays until live time `until`, the pianist at refOf(live).
  template <class RefOf>
  void play(double until, RefOf refOf) {
    std::vector<float> buf(2 * 96);
    lastPeak = 0;
    for (; live < until; live += 0.002) {
      if (std::fmod(live + 1e-9, 0.02) < 0.002) perf.onPacket(duet::test::packet(++seq, live, refOf(live), 1.0));
      perf.renderBlock(live + 0.002, buf.data(), 96);
      for (float v : buf) lastPeak = std::max(lastPeak, double(std::abs(v)));
      synth::SoundedNote n;
      while (log.pop(&n, 1) == 1) heard.push_back(n);
    }
  }
  void play(double until) { play(until, [](double t) { return t; }); }
  std::size_t notesBetween(double a, double b) const {
    std::size_t n = 0;
    for (const auto& x : heard) n += x.liveS > a && x.liveS <= b;
    return n;
  }
};
}  // namespace

TEST(ConsoleControls, HoldStopsEveryNoteAndResumePlaysOnFromWhereThePianistIs) {
  Violin v;
  v.play(3.0);
  EXPECT_GE(v.notesBetween(2.0, 3.0), 3u);
  v.perf.apply({ControlKind::kHold, 0});
  v.play(5.0);
  EXPECT_EQ(v.notesBetween(3.01, 5.0), 0u);
  EXPECT_EQ(v.perf.player().sounding(), 0);
  EXPECT_TRUE(v.perf.controls().held);
  const std::size_t before = v.heard.size();
  v.perf.apply({ControlKind::kResume, 0});
  v.play(5.3);
  // No burst of the notes passed while held: the next note is the one at 5.25 s.
  ASSERT_GT(v.heard.size(), before);
  EXPECT_EQ(v.heard.size() - before, 1u);
  EXPECT_NEAR(v.heard[before].refS, 5.25, 1e-6);
  EXPECT_EQ(v.perf.controls().applied[static_cast<int>(ControlKind::kHold)], 1u);
}

TEST(ConsoleControls, AJumpGoesThereAndWaitsForThePianistToArrive) {
  Violin v;
  v.play(2.0);
  // Jump ahead to 10 s: silence until the pianist's place gets there.
  v.perf.apply({ControlKind::kJump, 10.0});
  EXPECT_TRUE(v.perf.controls().waiting);
  v.play(9.9);
  EXPECT_EQ(v.notesBetween(2.01, 9.9), 0u);
  v.play(10.6);
  EXPECT_FALSE(v.perf.controls().waiting);
  ASSERT_GE(v.notesBetween(9.9, 10.6), 2u);
  // The pianist restarts at 4 s (the tracker, cued, says so): a jump there plays from there.
  v.perf.apply({ControlKind::kJump, 4.0});
  const std::size_t before = v.heard.size();
  v.play(11.5, [](double t) { return t < 10.6 ? t : 4.0 + (t - 10.6); });
  ASSERT_GT(v.heard.size(), before);
  EXPECT_NEAR(v.heard[before].refS, 4.0, 1e-6);
  EXPECT_FALSE(v.perf.controls().waiting);
}

TEST(ConsoleControls, MuteAndVolumeRampTheOutputAndPanicSilencesAtOnce) {
  Violin v;
  v.play(2.0);
  EXPECT_GT(v.lastPeak, 1e-3);
  v.perf.apply({ControlKind::kMute, 0});
  v.play(2.05);  // the 10 ms ramp
  v.play(3.0);
  EXPECT_EQ(v.lastPeak, 0.0);
  EXPECT_GE(v.notesBetween(2.05, 3.0), 3u);  // notes go on underneath
  v.perf.apply({ControlKind::kUnmute, 0});
  v.play(4.0);
  EXPECT_GT(v.lastPeak, 1e-3);
  v.perf.apply({ControlKind::kVolume, 3.0});  // clamped
  EXPECT_DOUBLE_EQ(v.perf.controls().volume, 2.0);
  v.perf.apply({ControlKind::kVolume, 0.0});
  v.play(4.05);
  v.play(4.5);
  EXPECT_EQ(v.lastPeak, 0.0);
  v.perf.apply({ControlKind::kVolume, 1.0});
  v.play(5.1);
  ASSERT_GT(v.synth.activeVoices(), 0);
  v.perf.apply({ControlKind::kPanic, 0});
  EXPECT_EQ(v.perf.player().sounding(), 0);
  v.play(5.104);  // FluidSynth frees the voices at its next block (64 samples)
  v.play(5.2);    // no note is due before 5.25 s
  EXPECT_EQ(v.synth.activeVoices(), 0);
  EXPECT_LT(v.lastPeak, 1e-4);
  v.play(6.0);
  EXPECT_GE(v.notesBetween(5.1, 6.0), 3u);  // and the violin plays on
  for (int i = 0; i < 400; ++i) v.perf.apply({ControlKind::kLead, 0.005});
  EXPECT_DOUBLE_EQ(v.perf.controls().leadNudgeS, 0.5);
}

// --midi-out: the Performer's MIDI tap through the scheduler (no JACK here: a frame clock of our
// own). Every note the audio path sounds is one note-on, at the block's live time less the
// declared latency; a hold, a jump, a panic and the end release everything sounding.
TEST(ConsoleControls, TheMidiTapSendsEveryNoteOnceAndReleasesOnHoldJumpPanicAndStop) {
  Violin v;
  duet::SpscRing<synth::MidiOutEvent> tap(8192);
  v.perf.setMidiTap(&tap);
  synth::MidiScheduler sched(0.010);
  const double rate = 48000;
  std::vector<synth::ScheduledMidi> out;
  // The output clock: frame = live time x rate + 1000 (any origin); "now" is the block just rendered.
  auto drain = [&] {
    synth::MidiOutEvent e;
    while (tap.pop(&e, 1) == 1) {
      const double now = e.liveS - 0.030;  // the engine renders 30 ms ahead
      sched.take(e, now, static_cast<std::uint64_t>(std::llround(now * rate)) + 1000, rate,
                 [&](const synth::ScheduledMidi& m) { out.push_back(m); });
    }
  };
  auto ons = [&] {
    std::size_t n = 0;
    for (const auto& m : out) n += (m.data[0] & 0xF0) == 0x90 && m.data[2] > 0;
    return n;
  };
  v.play(3.0);
  drain();
  EXPECT_EQ(ons(), v.heard.size());
  EXPECT_GE(ons(), 9u);
  // Each note-on 10 ms before the live time it is heard at, to the frame.
  std::size_t k = 0;
  for (const auto& m : out) {
    if ((m.data[0] & 0xF0) != 0x90 || m.data[2] == 0) continue;
    const double heardAt = v.heard[k++].liveS;
    EXPECT_EQ(m.frame, static_cast<std::uint64_t>(std::llround((heardAt - 0.030) * rate)) + 1000 +
                           static_cast<std::uint64_t>(std::llround(0.020 * rate)));
  }
  EXPECT_EQ(sched.late(), 0u);
  v.perf.apply({ControlKind::kHold, 0});
  v.play(3.5);
  drain();
  EXPECT_EQ(sched.sounding(), 0) << "a hold left notes sounding";
  v.perf.apply({ControlKind::kResume, 0});
  v.play(4.5);
  v.perf.apply({ControlKind::kJump, 8.0});
  v.play(8.6);
  drain();
  EXPECT_GT(sched.released() + sched.noteOffs(), 0u);
  v.perf.apply({ControlKind::kPanic, 0});
  v.play(8.61);
  drain();
  EXPECT_EQ(sched.sounding(), 0) << "a panic left notes sounding";
  v.play(9.6);
  v.perf.stop();
  drain();
  EXPECT_EQ(sched.sounding(), 0) << "the end left notes sounding";
  EXPECT_EQ(sched.noteOns(), sched.noteOffs());
  EXPECT_EQ(ons(), v.heard.size());
  EXPECT_EQ(v.perf.midiDropped(), 0u);
  // A late event goes out at once and is counted; a note-off for a released note is not sent.
  const std::size_t before = out.size();
  sched.take(synth::MidiOutEvent{1.0, 3, {0x80, 60, 0}}, 2.0, 5000, rate, [&](const synth::ScheduledMidi& m) { out.push_back(m); });
  EXPECT_EQ(out.size(), before);
  sched.take(synth::MidiOutEvent{1.0, 3, {0x90, 61, 80}}, 2.0, 5000, rate, [&](const synth::ScheduledMidi& m) { out.push_back(m); });
  ASSERT_EQ(out.size(), before + 1);
  EXPECT_EQ(out.back().frame, 5000u);
  EXPECT_EQ(sched.late(), 1u);
}

// ---------------------------------------------------------------------------------------------
// The server over real sockets.
namespace {
struct Reply {
  int status = 0;
  std::string body;
  std::string type;
};

Reply request(unsigned short port, http::verb verb, const std::string& target, const std::string& body = "",
              const std::string& auth = "") {
  asio::io_context io;
  beast::tcp_stream stream(io);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1");
  if (!auth.empty()) req.set(http::field::authorization, auth);
  if (!body.empty()) {
    req.body() = body;
    req.set(http::field::content_type, "application/json");
  }
  req.prepare_payload();
  http::write(stream, req);
  beast::flat_buffer buf;
  http::response<http::string_body> res;
  beast::error_code ec;
  http::read(stream, buf, res, ec);
  if (ec) return {};
  return {static_cast<int>(res.result_int()), res.body(), std::string(res[http::field::content_type])};
}

struct Console {
  std::mutex mutex;
  std::vector<Command> received;
  int answer = 200;
  std::unique_ptr<Server> server;
  explicit Console(ConsoleConfig cfg = {}) {
    server = std::make_unique<Server>(
        cfg, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0), "secret-token-123", bars(),
        R"({"title":"test","bars":[[1,0.0]],"piano":[],"violin":[],"key_range":[60,72]})",
        [this](const Command& c, const std::string&) {
          std::lock_guard<std::mutex> lock(mutex);
          received.push_back(c);
          return std::pair<int, std::string>(answer, answer == 200 ? c.describe() : "the violin is not running");
        });
    server->publish({{"state", "tracking"}, {"bar", 3}});
    server->start();
  }
  unsigned short port() const { return server->port(); }
  std::size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return received.size();
  }
};
const std::string kAuth = "Bearer secret-token-123";
}  // namespace

TEST(ConsoleServer, ServesThePageTheStatusAndThePieceWithoutAToken) {
  Console c;
  const auto page = request(c.port(), http::verb::get, "/?token=whatever");
  EXPECT_EQ(page.status, 200);
  EXPECT_NE(page.type.find("text/html"), std::string::npos);
  EXPECT_NE(page.body.find("Duet console"), std::string::npos);
  EXPECT_EQ(page.body.find("http://"), std::string::npos) << "the page loads nothing from elsewhere";
  const auto status = request(c.port(), http::verb::get, "/api/status");
  EXPECT_EQ(status.status, 200);
  EXPECT_EQ(nlohmann::json::parse(status.body)["bar"], 3);
  c.server->publish({{"state", "lost"}, {"bar", 4}});
  EXPECT_EQ(nlohmann::json::parse(request(c.port(), http::verb::get, "/api/status").body)["bar"], 4);
  EXPECT_EQ(nlohmann::json::parse(request(c.port(), http::verb::get, "/api/piece").body)["title"], "test");
  const auto missing = request(c.port(), http::verb::get, "/etc/passwd");
  EXPECT_EQ(missing.status, 404);
  EXPECT_NE(missing.body.find("no such page"), std::string::npos);
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/status", "{}").status, 405);
  EXPECT_EQ(request(c.port(), http::verb::get, "/api/command").status, 405);
  EXPECT_EQ(c.count(), 0u);
}

TEST(ConsoleServer, CommandsNeedTheTokenAndAGoodBody) {
  Console c;
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/command", R"({"cmd":"hold"})").status, 401);
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/command", R"({"cmd":"hold"})", "Bearer wrong").status, 401);
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/command", R"({"cmd":"hold"})", "secret-token-123").status, 401);
  EXPECT_EQ(c.count(), 0u);
  const auto bad = request(c.port(), http::verb::post, "/api/command", R"({"cmd":"jump","bar":99})", kAuth);
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(nlohmann::json::parse(bad.body)["error"].get<std::string>().find("'bar' must be in [1, 16]"), std::string::npos);
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/command", "not json", kAuth).status, 400);
  const auto ok = request(c.port(), http::verb::post, "/api/command", R"({"cmd":"jump","bar":5})", kAuth);
  EXPECT_EQ(ok.status, 200);
  EXPECT_EQ(nlohmann::json::parse(ok.body)["done"], "jump to bar 5 (8.00 s)");
  ASSERT_EQ(c.count(), 1u);
  EXPECT_EQ(c.received[0].control.kind, ControlKind::kJump);
  c.answer = 503;
  EXPECT_EQ(request(c.port(), http::verb::post, "/api/command", R"({"cmd":"hold"})", kAuth).status, 503);
  const auto counters = c.server->counters();
  EXPECT_EQ(counters["refused"]["unauthorized"], 3);
  EXPECT_EQ(counters["refused"]["bad_command"], 2);
  EXPECT_EQ(counters["refused"]["unavailable"], 1);
  EXPECT_EQ(counters["commands"]["jump"], 1);
}

TEST(ConsoleServer, RefusesTooLargeRequestsAndTooManyCommands) {
  ConsoleConfig cfg;
  cfg.commandsPerSecond = 0.1;
  cfg.commandBurst = 3;
  Console c(cfg);
  const auto big = request(c.port(), http::verb::post, "/api/command", std::string(100000, ' '), kAuth);
  EXPECT_EQ(big.status, 413);
  int ok = 0, limited = 0;
  for (int i = 0; i < 6; ++i) {
    const int s = request(c.port(), http::verb::post, "/api/command", R"({"cmd":"mute"})", kAuth).status;
    ok += s == 200;
    limited += s == 429;
  }
  EXPECT_EQ(ok, 3);
  EXPECT_EQ(limited, 3);
}

TEST(ConsoleServer, PushesTheStateOverAWebSocketAndBoundsTheClients) {
  ConsoleConfig cfg;
  cfg.pushHz = 20;
  cfg.maxClients = 2;
  Console c(cfg);
  namespace websocket = beast::websocket;
  asio::io_context io;
  auto open = [&](websocket::stream<tcp::socket>& ws) {
    ws.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), c.port()));
    beast::error_code ec;
    ws.handshake("127.0.0.1", "/ws", ec);
    return !ec;
  };
  websocket::stream<tcp::socket> a(io), b(io), third(io);
  ASSERT_TRUE(open(a));
  ASSERT_TRUE(open(b));
  EXPECT_FALSE(open(third)) << "a third client is refused (maxClients 2)";
  // Pushes, at the rate, carrying what was published last.
  const auto start = std::chrono::steady_clock::now();
  int messages = 0;
  std::string last;
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(1)) {
    beast::flat_buffer buf;
    a.read(buf);
    last = beast::buffers_to_string(buf.data());
    ++messages;
    if (messages == 5) c.server->publish({{"state", "tracking"}, {"bar", 42}});
  }
  EXPECT_GE(messages, 12);  // 20 a second, on a loaded machine
  EXPECT_EQ(nlohmann::json::parse(last)["bar"], 42);
  EXPECT_EQ(c.server->counters()["clients"], 2);
  a.close(websocket::close_code::normal);
  b.close(websocket::close_code::normal);
  for (int i = 0; i < 100 && c.server->counters()["clients"] != 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(c.server->counters()["clients"], 0);
  EXPECT_EQ(c.server->counters()["refused"]["too_many_clients"], 1);
}

TEST(ConsoleServer, AFloodOfConnectionsAndRequestsLeavesItServing) {
  ConsoleConfig cfg;
  cfg.maxConnections = 32;
  cfg.idleSeconds = 1.0;
  Console c(cfg);
  // 200 connections held open at once: beyond 32 they are closed at once.
  asio::io_context io;
  std::vector<std::unique_ptr<tcp::socket>> held;
  for (int i = 0; i < 200; ++i) {
    auto s = std::make_unique<tcp::socket>(io);
    beast::error_code ec;
    s->connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), c.port()), ec);
    if (!ec) held.push_back(std::move(s));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GE(c.server->counters()["refused"]["too_many_connections"].get<int>(), 100);
  EXPECT_LE(c.server->counters()["connections"].get<int>(), 32);
  held.clear();  // they go; the idle ones would go by themselves after idleSeconds
  for (int i = 0; i < 100 && c.server->counters()["connections"] != 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  // Then 8 clients x 100 requests, good and bad mixed.
  std::vector<std::thread> clients;
  std::atomic<int> answered{0};
  for (int k = 0; k < 8; ++k)
    clients.emplace_back([&, k] {
      for (int i = 0; i < 100; ++i) {
        const auto r = (i + k) % 3 == 0 ? request(c.port(), http::verb::post, "/api/command", "{\"cmd\":", kAuth)
                                        : request(c.port(), http::verb::get, "/api/status");
        answered += r.status == 200 || r.status == 400;
      }
    });
  for (auto& t : clients) t.join();
  EXPECT_EQ(answered.load(), 800);
  EXPECT_EQ(request(c.port(), http::verb::get, "/api/status").status, 200);
  EXPECT_EQ(c.count(), 0u);
}

// ---------------------------------------------------------------------------------------------
namespace {
std::vector<char> osc(const char* path, const char* types = "", double value = 0) {
  lo_message m = lo_message_new();
  for (const char* t = types; *t; ++t) {
    if (*t == 'i') lo_message_add_int32(m, static_cast<int>(value));
    if (*t == 'f') lo_message_add_float(m, static_cast<float>(value));
    if (*t == 'd') lo_message_add_double(m, value);
    if (*t == 's') lo_message_add_string(m, "five");
  }
  std::size_t size = 0;
  void* data = lo_message_serialise(m, path, nullptr, &size);
  std::vector<char> out(static_cast<char*>(data), static_cast<char*>(data) + size);
  free(data);
  lo_message_free(m);
  return out;
}
Parsed oscParse(const std::vector<char>& d) { return OscControl::parse(d.data(), d.size(), bars()); }
}  // namespace

TEST(ConsoleOsc, ParsesTheCommandsAndRefusesTheRest) {
  EXPECT_EQ(oscParse(osc("/duet/hold")).command.control.kind, ControlKind::kHold);
  EXPECT_EQ(oscParse(osc("/duet/panic")).command.control.kind, ControlKind::kPanic);
  auto j = oscParse(osc("/duet/jump", "i", 5));
  ASSERT_TRUE(j.ok) << j.error;
  EXPECT_NEAR(j.command.control.value, 8.0, 1e-9);
  EXPECT_TRUE(oscParse(osc("/duet/jump", "f", 5)).ok);  // TouchOSC sends floats
  auto v = oscParse(osc("/duet/volume", "d", 0.25));
  ASSERT_TRUE(v.ok);
  EXPECT_DOUBLE_EQ(v.command.control.value, 0.25);
  EXPECT_NEAR(oscParse(osc("/duet/lead", "f", -10)).command.control.value, -0.010, 1e-9);
  EXPECT_NE(oscParse(osc("/duet/jump")).error.find("needs a number"), std::string::npos);
  EXPECT_NE(oscParse(osc("/duet/jump", "s")).error.find("needs a number"), std::string::npos);
  EXPECT_NE(oscParse(osc("/duet/jump", "i", 99)).error.find("[1, 16]"), std::string::npos);
  EXPECT_NE(oscParse(osc("/duet/explode")).error.find("unknown OSC address"), std::string::npos);
  const std::vector<char> junk = {'h', 'e', 'l', 'l', 'o', '!', '!', '!'};
  EXPECT_FALSE(oscParse(junk).ok);
  EXPECT_FALSE(OscControl::parse(junk.data(), 2, bars()).ok);
}

TEST(ConsoleOsc, TakesCommandsFromARealSocket) {
  std::mutex mutex;
  std::vector<Command> got;
  OscControl ctl(asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), 0), bars(),
                 [&](const Command& c, const std::string&) {
                   std::lock_guard<std::mutex> lock(mutex);
                   got.push_back(c);
                   return std::pair<int, std::string>(200, c.describe());
                 });
  ctl.start();
  lo_address to = lo_address_new("127.0.0.1", std::to_string(ctl.port()).c_str());
  lo_send(to, "/duet/hold", "");
  lo_send(to, "/duet/nothing", "");
  lo_send(to, "/duet/jump", "i", 3);
  lo_address_free(to);
  for (int i = 0; i < 200; ++i) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (got.size() >= 2 && ctl.counters()["received"] == 3) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ctl.stop();
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].control.kind, ControlKind::kHold);
  EXPECT_EQ(got[1].bar, 3);
  EXPECT_EQ(ctl.counters()["rejected"], 1);
}
