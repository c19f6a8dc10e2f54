#include "animator/console/server.hpp"

#include <array>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <mutex>
#include <optional>
#include <thread>

#include "common/error.hpp"
#include "common/log.hpp"

namespace animator::console {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

void fields(duet::config::Visitor& v, ConsoleConfig& c) {
  v.number("pushHz", c.pushHz, {1, 60}, "state pushes a second to each console page (WebSocket)");
  v.integer("maxConnections", c.maxConnections, 1, 1024, "HTTP and WebSocket connections at once; more are closed at once");
  v.integer("maxClients", c.maxClients, 1, 256, "WebSocket clients at once (of maxConnections); more get 503");
  v.number("idleSeconds", c.idleSeconds, {0.5, 3600}, "an HTTP connection idle this long, or a request unfinished this long, is closed");
  v.integer("maxBodyBytes", c.maxBodyBytes, 64, 1 << 20, "a request's body larger than this gets 413");
  v.number("commandsPerSecond", c.commandsPerSecond, {0.1, 1000}, "commands accepted a second from all clients together; more get 429");
  v.number("commandBurst", c.commandBurst, {1, 10000}, "... of which this many at once");
}

namespace {
enum Refusal : std::size_t { kUnauthorized, kBadCommand, kRateLimited, kUnavailable, kNotFound, kBadMethod, kTooLarge,
                             kBadRequest, kTooManyConnections, kTooManyClients, kRefusalCount };
constexpr std::array<const char*, kRefusalCount> kRefusalNames = {
    "unauthorized", "bad_command", "rate_limited", "unavailable", "not_found", "bad_method", "too_large",
    "bad_request", "too_many_connections", "too_many_clients"};
double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

struct Server::Impl {
  ConsoleConfig cfg;
  std::string token;
  const Bars& bars;
  std::string piece;
  CommandHandler onCommand;
  RateLimit limit;

  mutable std::mutex stateMutex;
  std::shared_ptr<const std::string> state = std::make_shared<const std::string>("{}");

  std::atomic<std::uint64_t> requests{0}, wsPushes{0}, wsSkipped{0};
  std::array<std::atomic<std::uint64_t>, kRefusalCount> refused{};
  std::array<std::atomic<std::uint64_t>, synth::kControlKinds> commands{};
  std::atomic<int> connections{0}, clients{0}, peakClients{0};
  mutable std::mutex faultMutex;
  std::string fault;

  // Last: destroyed first, with the handlers that still hold connections (which count above).
  asio::io_context io;
  tcp::acceptor acceptor{io};
  std::thread thread;
  bool started = false, stopped = false;

  Impl(const ConsoleConfig& c, std::string t, const Bars& b, std::string p, CommandHandler h)
      : cfg(c), token(std::move(t)), bars(b), piece(std::move(p)), onCommand(std::move(h)),
        limit(c.commandsPerSecond, c.commandBurst) {}

  std::shared_ptr<const std::string> latest() const {
    std::lock_guard<std::mutex> lock(stateMutex);
    return state;
  }
  void refuse(Refusal r) { refused[r].fetch_add(1, std::memory_order_relaxed); }
  void accept();
  http::response<http::string_body> handle(const http::request<http::string_body>& req, const std::string& from);
};

namespace {
http::response<http::string_body> reply(const http::request<http::string_body>& req, http::status status,
                                        std::string body, const char* type = "application/json") {
  http::response<http::string_body> res{status, req.version()};
  res.set(http::field::server, "duet-animator");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}
http::response<http::string_body> error(const http::request<http::string_body>& req, http::status status,
                                        const std::string& message) {
  return reply(req, status, nlohmann::json{{"ok", false}, {"error", message}}.dump());
}

class WsConn : public std::enable_shared_from_this<WsConn> {
 public:
  WsConn(tcp::socket socket, Server::Impl& s) : m_ws(std::move(socket)), m_timer(m_ws.get_executor()), m_s(s) {
    m_s.connections.fetch_add(1);
    const int n = m_s.clients.fetch_add(1) + 1;
    int peak = m_s.peakClients.load();
    while (n > peak && !m_s.peakClients.compare_exchange_weak(peak, n)) {
    }
  }
  ~WsConn() {
    m_s.clients.fetch_sub(1);
    m_s.connections.fetch_sub(1);
  }
  void run(http::request<http::string_body> req) {
    beast::get_lowest_layer(m_ws).expires_never();
    m_ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    m_ws.read_message_max(4096);
    m_ws.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec) return;
      self->read();
      self->tick();
    });
  }

 private:
  void read() {
    // The page sends nothing that matters; reading keeps the control frames (ping, close) going.
    m_ws.async_read(m_in, [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      if (ec) {
        self->m_closed = true;
        self->m_timer.cancel();
        return;
      }
      self->m_in.consume(n);
      self->read();
    });
  }
  void tick() {
    m_timer.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / m_s.cfg.pushHz)));
    m_timer.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->m_closed) return;
      if (self->m_writing) {
        self->m_s.wsSkipped.fetch_add(1, std::memory_order_relaxed);  // a slow client: the next one
      } else {
        self->m_out = self->m_s.latest();
        self->m_writing = true;
        self->m_ws.text(true);
        self->m_ws.async_write(asio::buffer(*self->m_out), [self](beast::error_code wec, std::size_t) {
          self->m_writing = false;
          if (wec) {
            self->m_closed = true;
            return;
          }
          self->m_s.wsPushes.fetch_add(1, std::memory_order_relaxed);
        });
      }
      self->tick();
    });
  }
  websocket::stream<beast::tcp_stream> m_ws;
  asio::steady_timer m_timer;
  Server::Impl& m_s;
  beast::flat_buffer m_in;
  std::shared_ptr<const std::string> m_out;
  bool m_writing = false, m_closed = false;
};

class HttpConn : public std::enable_shared_from_this<HttpConn> {
 public:
  HttpConn(tcp::socket socket, Server::Impl& s) : m_stream(std::move(socket)), m_s(s) {
    m_s.connections.fetch_add(1);
    beast::error_code ec;
    const auto peer = m_stream.socket().remote_endpoint(ec);
    m_from = ec ? "?" : peer.address().to_string() + ":" + std::to_string(peer.port());
  }
  ~HttpConn() { m_s.connections.fetch_sub(1); }
  void read() {
    m_parser.emplace();
    m_parser->body_limit(static_cast<std::uint64_t>(m_s.cfg.maxBodyBytes));
    m_parser->header_limit(8192);
    m_stream.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(m_s.cfg.idleSeconds)));
    http::async_read(m_stream, m_buffer, *m_parser, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->onRead(ec);
    });
  }

 private:
  void onRead(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout || ec == asio::error::operation_aborted) {
      close();
      return;
    }
    if (ec) {
      // Too large, or not HTTP: say so once and close.
      http::request<http::string_body> dummy;
      dummy.version(11);
      dummy.keep_alive(false);
      const bool large = ec == http::error::body_limit || ec == http::error::header_limit;
      m_s.refuse(large ? kTooLarge : kBadRequest);
      write(error(dummy, large ? http::status::payload_too_large : http::status::bad_request,
                  large ? "the request is larger than the console takes" : "not an HTTP request: " + ec.message()),
            true);
      return;
    }
    m_s.requests.fetch_add(1, std::memory_order_relaxed);
    auto req = m_parser->release();
    if (websocket::is_upgrade(req)) {
      if (req.target() != "/ws") {
        m_s.refuse(kNotFound);
        write(error(req, http::status::not_found, "the WebSocket is at /ws"), true);
        return;
      }
      if (m_s.clients.load() >= m_s.cfg.maxClients) {
        m_s.refuse(kTooManyClients);
        write(error(req, http::status::service_unavailable, "too many console clients at once"), true);
        return;
      }
      std::make_shared<WsConn>(m_stream.release_socket(), m_s)->run(std::move(req));
      return;
    }
    auto res = m_s.handle(req, m_from);
    const bool last = !res.keep_alive();
    write(std::move(res), last);
  }
  void write(http::response<http::string_body> res, bool last) {
    auto sp = std::make_shared<http::response<http::string_body>>(std::move(res));
    if (last) sp->keep_alive(false);
    http::async_write(m_stream, *sp, [self = shared_from_this(), sp, last](beast::error_code ec, std::size_t) {
      if (ec || last) self->close();
      else self->read();
    });
  }
  void close() {
    beast::error_code ec;
    m_stream.socket().shutdown(tcp::socket::shutdown_send, ec);
  }
  beast::tcp_stream m_stream;
  Server::Impl& m_s;
  beast::flat_buffer m_buffer;
  std::optional<http::request_parser<http::string_body>> m_parser;
  std::string m_from;
};
}  // namespace

void Server::Impl::accept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted) return;
    if (!ec) {
      if (connections.load() >= cfg.maxConnections) {
        refuse(kTooManyConnections);
        beast::error_code ignored;
        socket.close(ignored);
      } else {
        std::make_shared<HttpConn>(std::move(socket), *this)->read();
      }
    }
    accept();
  });
}

http::response<http::string_body> Server::Impl::handle(const http::request<http::string_body>& req,
                                                       const std::string& from) {
  const std::string_view target(req.target().data(), req.target().size());
  const auto path = target.substr(0, target.find('?'));
  const bool get = req.method() == http::verb::get || req.method() == http::verb::head;
  if (path == "/" || path == "/index.html") {
    if (!get) return refuse(kBadMethod), error(req, http::status::method_not_allowed, "GET the page");
    auto res = reply(req, http::status::ok, kConsolePage, "text/html; charset=utf-8");
    res.set("Content-Security-Policy", "default-src 'self'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                                       "connect-src 'self'; img-src 'self' data:");
    return res;
  }
  if (path == "/favicon.ico") return reply(req, http::status::no_content, "", "image/x-icon");
  if (path == "/api/status") {
    if (!get) return refuse(kBadMethod), error(req, http::status::method_not_allowed, "GET /api/status");
    return reply(req, http::status::ok, *latest());
  }
  if (path == "/api/piece") {
    if (!get) return refuse(kBadMethod), error(req, http::status::method_not_allowed, "GET /api/piece");
    return reply(req, http::status::ok, piece);
  }
  if (path == "/api/command") {
    if (req.method() != http::verb::post)
      return refuse(kBadMethod), error(req, http::status::method_not_allowed, "POST a command to /api/command");
    const auto auth = req[http::field::authorization];
    if (!tokenMatches(bearer(std::string_view(auth.data(), auth.size())), token)) {
      refuse(kUnauthorized);
      duet::log::warn("console: a command from " + from + " without the right token was refused");
      auto res = error(req, http::status::unauthorized, "a command needs the console's token: Authorization: Bearer TOKEN");
      res.set(http::field::www_authenticate, "Bearer");
      return res;
    }
    const Parsed p = parseCommand(std::string_view(req.body()), bars);
    if (!p.ok) {
      refuse(kBadCommand);
      return error(req, http::status::bad_request, p.error);
    }
    if (!limit.allow(now())) {
      refuse(kRateLimited);
      return error(req, http::status::too_many_requests, "too many commands: at most " +
                                                             std::to_string(cfg.commandsPerSecond) + " a second");
    }
    const auto [code, message] = onCommand(p.command, from);
    if (code != 200) {
      refuse(kUnavailable);
      return error(req, static_cast<http::status>(code), message);
    }
    commands[static_cast<std::size_t>(p.command.control.kind)].fetch_add(1, std::memory_order_relaxed);
    return reply(req, http::status::ok, nlohmann::json{{"ok", true}, {"done", message}}.dump());
  }
  refuse(kNotFound);
  return error(req, http::status::not_found, "no such page: " + std::string(path.substr(0, 80)) +
                                                 " (/, /api/status, /api/piece, /api/command, /ws)");
}

Server::Server(const ConsoleConfig& cfg, const tcp::endpoint& at, std::string token, const Bars& bars,
               std::string pieceJson, CommandHandler onCommand)
    : m(std::make_unique<Impl>(cfg, std::move(token), bars, std::move(pieceJson), std::move(onCommand))) {
  beast::error_code ec;
  const std::string where = at.address().to_string() + ":" + std::to_string(at.port());
  m->acceptor.open(at.protocol(), ec);
  if (!ec) m->acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) m->acceptor.bind(at, ec);
  if (!ec) m->acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw duet::Error("--console " + where + ": cannot listen: " + ec.message());
}

Server::~Server() { stop(); }

unsigned short Server::port() const { return m->acceptor.local_endpoint().port(); }

void Server::start() {
  if (m->started) return;
  m->started = true;
  m->accept();
  m->thread = std::thread([this] {
    try {
      m->io.run();
    } catch (const std::exception& e) {
      duet::log::error(std::string("console thread: ") + e.what());
      std::lock_guard<std::mutex> lock(m->faultMutex);
      m->fault = e.what();
    }
  });
}

void Server::stop() {
  if (!m || m->stopped) return;
  m->stopped = true;
  m->io.stop();
  if (m->thread.joinable()) m->thread.join();
}

void Server::publish(const nlohmann::json& status) {
  auto s = std::make_shared<const std::string>(status.dump());
  std::lock_guard<std::mutex> lock(m->stateMutex);
  m->state = std::move(s);
}

nlohmann::json Server::counters() const {
  nlohmann::json c;
  c["requests"] = m->requests.load();
  nlohmann::json cmds = nlohmann::json::object(), refused = nlohmann::json::object();
  for (std::size_t k = 0; k < synth::kControlKinds; ++k)
    cmds[std::string(synth::toString(static_cast<synth::ControlKind>(k)))] = m->commands[k].load();
  for (std::size_t r = 0; r < kRefusalCount; ++r) refused[kRefusalNames[r]] = m->refused[r].load();
  c["commands"] = cmds;
  c["refused"] = refused;
  c["ws_pushes"] = m->wsPushes.load();
  c["ws_skipped"] = m->wsSkipped.load();
  c["clients"] = m->clients.load();
  c["peak_clients"] = m->peakClients.load();
  c["connections"] = m->connections.load();
  return c;
}

std::string Server::fault() const {
  std::lock_guard<std::mutex> lock(m->faultMutex);
  return m->fault;
}

}  // namespace animator::console
