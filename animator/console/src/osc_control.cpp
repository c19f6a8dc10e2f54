#include "animator/console/osc_control.hpp"

#include <lo/lo.h>

#include <array>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <thread>

#include "common/error.hpp"
#include "common/log.hpp"

namespace animator::console {
namespace asio = boost::asio;
using udp = asio::ip::udp;

namespace {
Parsed failed(std::string what) {
  Parsed p;
  p.error = std::move(what);
  return p;
}
// The first argument as a number (i, h, f or d), or false.
bool numberArg(lo_message msg, double& out) {
  if (lo_message_get_argc(msg) < 1) return false;
  const char* types = lo_message_get_types(msg);
  lo_arg** argv = lo_message_get_argv(msg);
  switch (types[0]) {
    case LO_INT32: out = argv[0]->i; return true;
    case LO_INT64: out = static_cast<double>(argv[0]->h); return true;
    case LO_FLOAT: out = argv[0]->f; return true;
    case LO_DOUBLE: out = argv[0]->d; return true;
    default: return false;
  }
}
}  // namespace

Parsed OscControl::parse(const void* data, std::size_t size, const Bars& bars) {
  if (size < 4 || size > 1024) return failed("not an OSC message (" + std::to_string(size) + " bytes)");
  int result = 0;
  lo_message msg = lo_message_deserialise(const_cast<void*>(data), size, &result);
  if (!msg) return failed("not an OSC message (liblo error " + std::to_string(result) + ")");
  const char* pathPtr = lo_get_path(const_cast<void*>(data), static_cast<ssize_t>(size));
  const std::string path = pathPtr ? pathPtr : "";
  nlohmann::json body;
  static const std::array<const char*, 5> plain = {"hold", "resume", "mute", "unmute", "panic"};
  Parsed out;
  bool known = false;
  for (const char* name : plain)
    if (path == std::string("/duet/") + name) {
      body = {{"cmd", name}};
      known = true;
    }
  double v = 0;
  auto withNumber = [&](const char* name, const char* key) {
    known = true;
    if (!numberArg(msg, v)) {
      out = failed(path + " needs a number (the " + std::string(key) + ")");
      return;
    }
    body = {{"cmd", name}, {key, v}};
  };
  if (path == "/duet/jump") withNumber("jump", "bar");
  else if (path == "/duet/volume") withNumber("volume", "value");
  else if (path == "/duet/lead") withNumber("lead", "ms");
  lo_message_free(msg);
  if (!known) return failed("unknown OSC address '" + path.substr(0, 60) + "' (/duet/hold, /duet/resume, /duet/jump, /duet/mute, "
                            "/duet/unmute, /duet/volume, /duet/lead, /duet/panic)");
  if (!out.error.empty()) return out;
  return parseCommand(body, bars);
}

struct OscControl::Impl {
  const Bars& bars;
  CommandHandler onCommand;
  std::atomic<std::uint64_t> received{0}, accepted{0}, rejected{0};
  double lastWarn = -1;
  asio::io_context io;
  udp::socket socket{io};
  udp::endpoint from;
  std::array<char, 2048> buf{};
  std::thread thread;
  bool started = false, stopped = false;

  Impl(const Bars& b, CommandHandler h) : bars(b), onCommand(std::move(h)) {}
  void receive() {
    socket.async_receive_from(asio::buffer(buf), from, [this](boost::system::error_code ec, std::size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) handle(n);
      receive();
    });
  }
  void handle(std::size_t n) {
    received.fetch_add(1, std::memory_order_relaxed);
    const std::string who = "osc " + from.address().to_string() + ":" + std::to_string(from.port());
    const Parsed p = parse(buf.data(), n, bars);
    if (!p.ok) {
      rejected.fetch_add(1, std::memory_order_relaxed);
      const double now = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
      if (lastWarn < 0 || now - lastWarn >= 1.0) {  // a flood of bad messages is not a flood of log lines
        lastWarn = now;
        duet::log::warn("OSC control: " + p.error + " (from " + who + ")");
      }
      return;
    }
    const auto [code, message] = onCommand(p.command, who);
    if (code == 200) accepted.fetch_add(1, std::memory_order_relaxed);
    else rejected.fetch_add(1, std::memory_order_relaxed);
  }
};

OscControl::OscControl(const udp::endpoint& at, const Bars& bars, CommandHandler onCommand)
    : m(std::make_unique<Impl>(bars, std::move(onCommand))) {
  boost::system::error_code ec;
  m->socket.open(at.protocol(), ec);
  if (!ec) m->socket.bind(at, ec);
  if (ec) throw duet::Error("--osc-control " + at.address().to_string() + ":" + std::to_string(at.port()) +
                            ": cannot listen: " + ec.message());
}

OscControl::~OscControl() { stop(); }

unsigned short OscControl::port() const { return m->socket.local_endpoint().port(); }

void OscControl::start() {
  if (m->started) return;
  m->started = true;
  m->receive();
  m->thread = std::thread([this] {
    try {
      m->io.run();
    } catch (const std::exception& e) {
      duet::log::error(std::string("OSC control thread: ") + e.what());
    }
  });
}

void OscControl::stop() {
  if (!m || m->stopped) return;
  m->stopped = true;
  m->io.stop();
  if (m->thread.joinable()) m->thread.join();
}

nlohmann::json OscControl::counters() const {
  return {{"received", m->received.load()}, {"accepted", m->accepted.load()}, {"rejected", m->rejected.load()}};
}

}  // namespace animator::console
