#pragma once
// The console's commands as data: parsing and checking a command (from the HTTP API, the page or
// OSC), the token, and the rate limit. Pure: no sockets, no threads (tests call it directly).
//
//   {"cmd": "hold"} | {"cmd": "resume"} | {"cmd": "jump", "bar": 57} | {"cmd": "mute"} |
//   {"cmd": "unmute"} | {"cmd": "volume", "value": 0.8} | {"cmd": "lead", "ms": -5} |
//   {"cmd": "panic"}
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "animator/synth/controls.hpp"
#include "common/midi.hpp"

namespace animator::console {

struct Command {
  synth::Control control;  // what the audio thread is given (a jump's bar as reference seconds)
  int bar = 0;             // a jump's bar as asked
  std::string describe() const;  // "jump to bar 57 (62.40 s)", "lead -5 ms", "hold"
};

struct Parsed {
  bool ok = false;
  std::string error;  // names the problem: "'bar' must be a whole number in [1, 96]"
  Command command;
};

// The bars a jump may name and their reference times, from the bundle's score.
class Bars {
 public:
  explicit Bars(const duet::midi::File& score);
  int count() const { return m_count; }
  double seconds(int bar) const;  // bar 1 = 0 s
  std::pair<int, double> at(double seconds) const { return m_score.barBeatAtSeconds(seconds); }

 private:
  const duet::midi::File& m_score;
  int m_count = 1;
};

Parsed parseCommand(const nlohmann::json& body, const Bars& bars);
Parsed parseCommand(std::string_view body, const Bars& bars);  // not JSON: an error too

// A fresh token: 32 lowercase hex characters from the system's random source.
std::string makeToken();
// Constant-time comparison (a wrong token takes as long whatever its prefix).
bool tokenMatches(std::string_view given, std::string_view token) noexcept;
// "Bearer T" -> "T"; anything else -> "".
std::string_view bearer(std::string_view authorization) noexcept;

// A token bucket: `rate` commands a second, `burst` at once. Times in seconds, passed in.
class RateLimit {
 public:
  RateLimit(double rate, double burst) : m_rate(rate), m_burst(burst), m_tokens(burst) {}
  bool allow(double nowS) noexcept;

 private:
  double m_rate, m_burst, m_tokens;
  double m_last = -1;
};

}  // namespace animator::console
