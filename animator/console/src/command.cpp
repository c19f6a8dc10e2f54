#include "animator/console/command.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

namespace animator::console {
using synth::ControlKind;

std::string Command::describe() const {
  char buf[96];
  switch (control.kind) {
    case ControlKind::kJump: std::snprintf(buf, sizeof buf, "jump to bar %d (%.2f s)", bar, control.value); return buf;
    case ControlKind::kVolume: std::snprintf(buf, sizeof buf, "volume %.2f", control.value); return buf;
    case ControlKind::kLead: std::snprintf(buf, sizeof buf, "lead %+.1f ms", control.value * 1000); return buf;
    default: return std::string(synth::toString(control.kind));
  }
}

Bars::Bars(const duet::midi::File& score) : m_score(score) {
  // The last bar that starts before the piece ends.
  m_count = std::max(1, static_cast<int>(std::floor(score.barAtBeats(score.tempo.secondsToBeats(score.durationSeconds)) - 1e-9)));
}

double Bars::seconds(int bar) const { return m_score.tempo.beatsToSeconds(m_score.beatsAtBar(bar)); }

namespace {
Parsed fail(std::string what) {
  Parsed p;
  p.error = std::move(what);
  return p;
}

// A number field in [lo, hi]: the value, or an error naming it.
bool number(const nlohmann::json& body, const char* key, double lo, double hi, double& out, std::string& error) {
  const auto it = body.find(key);
  if (it == body.end()) {
    error = std::string("'") + key + "' is missing";
    return false;
  }
  if (!it->is_number()) {
    error = std::string("'") + key + "' must be a number";
    return false;
  }
  out = it->get<double>();
  if (!std::isfinite(out) || out < lo || out > hi) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "'%s' must be in [%g, %g]", key, lo, hi);
    error = buf;
    return false;
  }
  return true;
}
}  // namespace

Parsed parseCommand(const nlohmann::json& body, const Bars& bars) {
  if (!body.is_object()) return fail("the command must be a JSON object such as {\"cmd\": \"hold\"}");
  const auto it = body.find("cmd");
  if (it == body.end() || !it->is_string())
    return fail("'cmd' is missing: one of hold, resume, jump, mute, unmute, volume, lead, panic");
  const std::string name = it->get<std::string>();
  Parsed p;
  p.ok = true;
  auto& c = p.command;
  std::string error;
  double v = 0;
  if (name == "hold") c.control.kind = ControlKind::kHold;
  else if (name == "resume") c.control.kind = ControlKind::kResume;
  else if (name == "mute") c.control.kind = ControlKind::kMute;
  else if (name == "unmute") c.control.kind = ControlKind::kUnmute;
  else if (name == "panic") c.control.kind = ControlKind::kPanic;
  else if (name == "jump") {
    if (!number(body, "bar", 1, bars.count(), v, error)) return fail("jump: " + error);
    if (v != std::floor(v)) return fail("jump: 'bar' must be a whole number in [1, " + std::to_string(bars.count()) + "]");
    c.control.kind = ControlKind::kJump;
    c.bar = static_cast<int>(v);
    c.control.value = bars.seconds(c.bar);
  } else if (name == "volume") {
    if (!number(body, "value", 0, 2, v, error)) return fail("volume: " + error + " (1 = as rendered)");
    c.control.kind = ControlKind::kVolume;
    c.control.value = v;
  } else if (name == "lead") {
    if (!number(body, "ms", -500, 500, v, error)) return fail("lead: " + error + " (a nudge, added)");
    c.control.kind = ControlKind::kLead;
    c.control.value = v / 1000.0;
  } else {
    return fail("unknown command '" + name.substr(0, 40) + "': one of hold, resume, jump, mute, unmute, volume, lead, panic");
  }
  return p;
}

Parsed parseCommand(std::string_view body, const Bars& bars) {
  const auto j = nlohmann::json::parse(body.begin(), body.end(), nullptr, false);
  if (j.is_discarded()) return fail("the body is not JSON: send {\"cmd\": \"hold\"} and the like");
  return parseCommand(j, bars);
}

std::string makeToken() {
  std::random_device rd;  // the system's random source (/dev/urandom)
  static const char* hex = "0123456789abcdef";
  std::string t;
  for (int i = 0; i < 8; ++i) {
    const std::uint32_t r = rd();
    for (int k = 0; k < 4; ++k) {
      t += hex[(r >> (8 * k)) & 0xf];
    }
  }
  return t;
}

bool tokenMatches(std::string_view given, std::string_view token) noexcept {
  if (token.empty()) return false;
  unsigned diff = given.size() == token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < token.size(); ++i)
    diff |= static_cast<unsigned>(static_cast<unsigned char>(i < given.size() ? given[i] : 0) ^ static_cast<unsigned char>(token[i]));
  return diff == 0;
}

std::string_view bearer(std::string_view a) noexcept {
  constexpr std::string_view kPrefix = "Bearer ";
  if (a.size() <= kPrefix.size() || a.substr(0, kPrefix.size()) != kPrefix) return {};
  return a.substr(kPrefix.size());
}

bool RateLimit::allow(double now) noexcept {
  if (m_last >= 0) m_tokens = std::min(m_burst, m_tokens + std::max(0.0, now - m_last) * m_rate);
  m_last = now;
  if (m_tokens < 1.0) return false;
  m_tokens -= 1.0;
  return true;
}

}  // namespace animator::console
