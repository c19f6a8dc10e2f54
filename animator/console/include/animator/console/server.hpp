#pragma once
// The operator's console over HTTP and WebSocket (Boost.Beast), on a thread of its own.
//
//   GET  /               the console page (embedded in the binary: no file, no CDN)
//   GET  /api/status     the newest state as JSON (what publish() was last given)
//   GET  /api/piece      the piece: title, bars, the piano and violin notes (for the piano roll)
//   POST /api/command    {"cmd": ...} (command.hpp), with "Authorization: Bearer TOKEN":
//                        200 {"ok": true, "done": "hold"}; 400 and a message for a bad command;
//                        401 without the token or with a wrong one; 429 beyond the rate limit;
//                        503 when the violin cannot take it (the audio thread is not running)
//   GET  /ws             WebSocket: the state pushed ConsoleConfig::pushHz times a second
//
// Reading needs no token (the page without one is read-only); every command does. Bounded
// everywhere: connections at once (beyond: closed at once), WebSocket clients, request size,
// idle time, commands a second; a client too slow for the pushes misses some (it gets the
// newest next time), so nothing grows with time or with a client's behaviour.
#include <boost/asio/ip/tcp.hpp>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "animator/console/command.hpp"
#include "common/config.hpp"

namespace animator::console {

struct ConsoleConfig {
  double pushHz = 20;            // WebSocket state pushes a second
  int maxConnections = 64;       // HTTP and WebSocket connections at once
  int maxClients = 16;           // of which WebSocket clients
  double idleSeconds = 20;       // an HTTP connection idle (or a request unfinished) this long is closed
  int maxBodyBytes = 4096;       // a request's body
  double commandsPerSecond = 20; // commands accepted a second (all clients), beyond: 429
  double commandBurst = 40;      // ... at once
};
// Its keys, once (common/config.hpp): the animator's "console" section.
void fields(duet::config::Visitor& v, ConsoleConfig& c);

// What to do with a command that passed the token, the parser and the rate limit: apply it and
// say how it went (HTTP status and message). Called on the console's thread.
using CommandHandler = std::function<std::pair<int, std::string>(const Command&, const std::string& from)>;

class Server {
 public:
  // Binds now (throws duet::Error naming the address); serves after start().
  Server(const ConsoleConfig& cfg, const boost::asio::ip::tcp::endpoint& at, std::string token, const Bars& bars,
         std::string pieceJson, CommandHandler onCommand);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  unsigned short port() const;
  void start();
  void stop();  // idempotent; joins the thread
  // The state to serve and push (any thread).
  void publish(const nlohmann::json& status);
  // Requests, commands by name, refusals by reason, clients (any thread).
  nlohmann::json counters() const;
  // Set when the console's thread failed (the show goes on; the final report says so).
  std::string fault() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> m;
};

// The embedded page (console_page.cpp, generated from web/console.html).
extern const char* const kConsolePage;

}  // namespace animator::console
