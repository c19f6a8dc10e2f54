#include "protocol/v1/codec.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

namespace protocol::v1 {

std::string_view toString(TrackerState s) {
  switch (s) {
    case TrackerState::kWaiting: return "waiting";
    case TrackerState::kTracking: return "tracking";
    case TrackerState::kLost: return "lost";
  }
  return "?";
}

std::string_view toString(Reject r) {
  static constexpr std::string_view kNames[] = {"none",         "oversized",   "not_json",
                                                "not_object",   "foreign",     "bad_version",
                                                "unknown_type", "missing_field", "bad_type",
                                                "out_of_range", "unauthenticated", "implausible"};
  static_assert(std::size(kNames) == kRejectCount);
  const auto i = static_cast<std::size_t>(r);
  return i < std::size(kNames) ? kNames[i] : "?";
}

namespace {
std::string validSession(const std::array<char, kSessionIdLength + 1>& session) {
  for (std::size_t i = 0; i < kSessionIdLength; ++i) {
    const char c = session[i];
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return "session must be 16 lowercase hex characters";
  }
  if (session[kSessionIdLength] != '\0') return "session must be 16 lowercase hex characters";
  return {};
}
}  // namespace

std::string validate(const Position& p) {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(p.liveS) || p.liveS < 0) return "live_s must be finite and >= 0";
  if (!finite(p.rehearsalS) || p.rehearsalS < 0) return "rehearsal_s must be finite and >= 0";
  if (!finite(p.refS) || p.refS < 0) return "ref_s must be finite and >= 0";
  if (!finite(p.refBeats) || p.refBeats < 0) return "ref_beats must be finite and >= 0";
  if (!finite(p.tempoRatio) || p.tempoRatio < 0 || p.tempoRatio > 16) return "tempo_ratio must be in [0, 16]";
  if (!finite(p.tempoBpm) || p.tempoBpm < 0 || p.tempoBpm > 2000) return "tempo_bpm must be in [0, 2000]";
  if (!finite(p.confidence) || p.confidence < 0 || p.confidence > 1) return "confidence must be in [0, 1]";
  if (!finite(p.latencyS) || p.latencyS < 0 || p.latencyS > 10) return "latency_s must be in [0, 10]";
  if (!std::isnan(p.inputDb) && !(p.inputDb >= -200 && p.inputDb <= 20)) return "input_db must be in [-200, 20]";
  return validSession(p.session);
}

std::string validate(const Cue& c) {
  if (!std::isfinite(c.refS) || c.refS < 0 || c.refS > 1e6) return "ref_s must be in [0, 1e6]";
  if (c.bar < 0 || c.bar > 100000) return "bar must be in [0, 100000]";
  return validSession(c.session);
}

std::string encode(const Position& p) {
  if (auto err = validate(p); !err.empty()) throw std::invalid_argument("encode: " + err);
  // Fixed field order and %.6f precision (1 us), so goldens are byte-stable.
  char buf[kMaxMessageSize];
  const int n = std::snprintf(
      buf, sizeof buf,
      "{\"v\":\"duet/1\",\"type\":\"position\",\"seq\":%llu,\"session\":\"%s\",\"sent_ns\":%lld,"
      "\"live_s\":%.6f,\"rehearsal_s\":%.6f,\"ref_s\":%.6f,\"ref_beats\":%.6f,"
      "\"tempo_ratio\":%.6f,\"tempo_bpm\":%.4f,\"state\":\"%s\",\"confidence\":%.4f",
      static_cast<unsigned long long>(p.seq), p.session.data(), static_cast<long long>(p.sentNs),
      p.liveS, p.rehearsalS, p.refS, p.refBeats, p.tempoRatio, p.tempoBpm,
      std::string(toString(p.state)).c_str(), p.confidence);
  if (n < 0 || static_cast<std::size_t>(n) >= sizeof buf) throw std::length_error("encode: packet too large");
  int m = n;
  // Optional fields are written only when set, so packets without them stay byte-identical.
  if (p.latencyS > 0) m += std::snprintf(buf + m, sizeof buf - static_cast<std::size_t>(m), ",\"latency_s\":%.6f", p.latencyS);
  if (!std::isnan(p.inputDb)) m += std::snprintf(buf + m, sizeof buf - static_cast<std::size_t>(m), ",\"input_db\":%.2f", p.inputDb);
  if (m < 0 || static_cast<std::size_t>(m) + 1 >= sizeof buf) throw std::length_error("encode: packet too large");
  buf[m++] = '}';
  return std::string(buf, static_cast<std::size_t>(m));
}

namespace {
DecodeResult fail(Reject r, std::string msg) {
  DecodeResult d;
  d.reject = r;
  d.message = std::move(msg);
  return d;
}
}  // namespace

namespace {
// The envelope every duet/1 message shares: size, JSON, object, version, type. Fills `j`.
template <class Result>
bool envelope(std::string_view datagram, const char* wanted, nlohmann::json& j, Result& out) {
  auto failWith = [&](Reject r, std::string msg) {
    out.reject = r;
    out.message = std::move(msg);
    return false;
  };
  if (datagram.size() > kMaxMessageSize)
    return failWith(Reject::kOversized, "datagram of " + std::to_string(datagram.size()) + " bytes exceeds " +
                                            std::to_string(kMaxMessageSize));
  // What cannot be JSON is refused before the parser (which builds an error message even when it
  // does not throw): a flood of random bytes or truncated packets costs nanoseconds each. A JSON
  // text starts with a value and ends with that value's last character; whitespace aside.
  {
    auto ws = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
    std::size_t a = 0, b = datagram.size();
    while (a < b && ws(datagram[a])) ++a;
    while (b > a && ws(datagram[b - 1])) --b;
    if (a == b) return failWith(Reject::kNotJson, "datagram is not valid JSON");
    const char first = datagram[a], last = datagram[b - 1];
    const bool digit = (first >= '0' && first <= '9') || first == '-';
    const bool plausible = (first == '{' && last == '}') || (first == '[' && last == ']') ||
                           (first == '"' && last == '"' && b - a >= 2) || (digit && last >= '0' && last <= '9') ||
                           (first == 't' && last == 'e') || (first == 'f' && last == 'e') || (first == 'n' && last == 'l');
    if (!plausible) return failWith(Reject::kNotJson, "datagram is not valid JSON");
  }
  j = nlohmann::json::parse(datagram.begin(), datagram.end(), nullptr, false);
  if (j.is_discarded()) return failWith(Reject::kNotJson, "datagram is not valid JSON");
  if (!j.is_object()) return failWith(Reject::kNotObject, "packet is not a JSON object");
  auto v = j.find("v");
  if (v == j.end() || !v->is_string()) return failWith(Reject::kForeign, "no \"v\" version field: not a duet packet");
  const auto& ver = v->get_ref<const std::string&>();
  if (ver.rfind("duet/", 0) != 0) return failWith(Reject::kForeign, "version \"" + ver + "\" is not a duet protocol");
  {
    const char* first = ver.data() + 5;
    const char* last = ver.data() + ver.size();
    int major = -1;
    auto [ptr, ec] = std::from_chars(first, last, major);
    if (ec != std::errc() || (ptr != last && *ptr != '.'))
      return failWith(Reject::kForeign, "version \"" + ver + "\" is malformed");
    if (major != kMajor)
      return failWith(Reject::kBadVersion, "protocol version \"" + ver + "\" is not supported (this end speaks duet/1)");
  }
  auto type = j.find("type");
  if (type == j.end()) return failWith(Reject::kMissingField, "missing field \"type\"");
  if (!type->is_string()) return failWith(Reject::kBadType, "field \"type\" must be a string");
  if (type->get_ref<const std::string&>() != wanted)
    return failWith(Reject::kUnknownType, "unknown packet type \"" + type->get<std::string>() + "\"");
  return true;
}

// The sender's session id field.
bool sessionField(const nlohmann::json& j, std::array<char, kSessionIdLength + 1>& out, Reject& r, std::string& msg) {
  auto it = j.find("session");
  if (it == j.end()) return r = Reject::kMissingField, msg = "missing field \"session\"", false;
  if (!it->is_string()) return r = Reject::kBadType, msg = "field \"session\" must be a string", false;
  const auto& s = it->get_ref<const std::string&>();
  if (s.size() != kSessionIdLength) return r = Reject::kOutOfRange, msg = "session must be 16 lowercase hex characters", false;
  std::copy(s.begin(), s.end(), out.begin());
  out[kSessionIdLength] = '\0';
  return true;
}
}  // namespace

DecodeResult decode(std::string_view datagram) {
  nlohmann::json j;
  {
    DecodeResult e;
    if (!envelope(datagram, "position", j, e)) return e;
  }
  DecodeResult d;
  Position& p = d.position;
  auto number = [&](const char* key, double& out) -> bool {
    auto it = j.find(key);
    if (it == j.end()) {
      d = fail(Reject::kMissingField, std::string("missing field \"") + key + "\"");
      return false;
    }
    if (!it->is_number()) {
      d = fail(Reject::kBadType, std::string("field \"") + key + "\" must be a number");
      return false;
    }
    out = it->get<double>();
    return true;
  };
  auto integer = [&](const char* key, auto& out, bool allowNegative) -> bool {
    auto it = j.find(key);
    if (it == j.end()) {
      d = fail(Reject::kMissingField, std::string("missing field \"") + key + "\"");
      return false;
    }
    if (!it->is_number_integer() || (!allowNegative && it->is_number_integer() && !it->is_number_unsigned())) {
      d = fail(it->is_number() ? Reject::kOutOfRange : Reject::kBadType,
               std::string("field \"") + key + "\" must be a " + (allowNegative ? "" : "non-negative ") + "integer");
      return false;
    }
    out = it->get<std::remove_reference_t<decltype(out)>>();
    return true;
  };
  if (!integer("seq", p.seq, false)) return d;
  if (!integer("sent_ns", p.sentNs, true)) return d;
  {
    Reject r{};
    std::string msg;
    if (!sessionField(j, p.session, r, msg)) return fail(r, msg);
  }
  if (!number("live_s", p.liveS) || !number("rehearsal_s", p.rehearsalS) || !number("ref_s", p.refS) ||
      !number("ref_beats", p.refBeats) || !number("tempo_ratio", p.tempoRatio) ||
      !number("tempo_bpm", p.tempoBpm) || !number("confidence", p.confidence))
    return d;
  {
    auto it = j.find("state");
    if (it == j.end()) return fail(Reject::kMissingField, "missing field \"state\"");
    if (!it->is_string()) return fail(Reject::kBadType, "field \"state\" must be a string");
    const auto& s = it->get_ref<const std::string&>();
    if (s == "waiting") p.state = TrackerState::kWaiting;
    else if (s == "tracking") p.state = TrackerState::kTracking;
    else if (s == "lost") p.state = TrackerState::kLost;
    else return fail(Reject::kOutOfRange, "state \"" + s + "\" is not waiting, tracking or lost");
  }
  if (auto it = j.find("latency_s"); it != j.end()) {  // optional
    if (!it->is_number()) return fail(Reject::kBadType, "field \"latency_s\" must be a number");
    p.latencyS = it->get<double>();
  }
  if (auto it = j.find("input_db"); it != j.end()) {  // optional (duet/1.2)
    if (!it->is_number()) return fail(Reject::kBadType, "field \"input_db\" must be a number");
    p.inputDb = it->get<double>();
  }
  if (auto err = validate(p); !err.empty()) return fail(Reject::kOutOfRange, err);
  return d;
}

std::string encode(const Cue& c) {
  if (auto err = validate(c); !err.empty()) throw std::invalid_argument("encode: " + err);
  char buf[kMaxMessageSize];
  const int n = std::snprintf(buf, sizeof buf,
                              "{\"v\":\"duet/1.2\",\"type\":\"cue\",\"seq\":%llu,\"session\":\"%s\",\"sent_ns\":%lld,"
                              "\"ref_s\":%.6f,\"bar\":%d}",
                              static_cast<unsigned long long>(c.seq), c.session.data(), static_cast<long long>(c.sentNs),
                              c.refS, c.bar);
  if (n < 0 || static_cast<std::size_t>(n) >= sizeof buf) throw std::length_error("encode: cue too large");
  return std::string(buf, static_cast<std::size_t>(n));
}

CueResult decodeCue(std::string_view datagram) {
  CueResult d;
  nlohmann::json j;
  if (!envelope(datagram, "cue", j, d)) return d;
  auto failCue = [](Reject r, std::string msg) {
    CueResult f;
    f.reject = r;
    f.message = std::move(msg);
    return f;
  };
  Cue& c = d.cue;
  auto seq = j.find("seq");
  if (seq == j.end()) return failCue(Reject::kMissingField, "missing field \"seq\"");
  if (!seq->is_number_unsigned()) return failCue(seq->is_number() ? Reject::kOutOfRange : Reject::kBadType, "field \"seq\" must be a non-negative integer");
  c.seq = seq->get<std::uint64_t>();
  auto sent = j.find("sent_ns");
  if (sent == j.end()) return failCue(Reject::kMissingField, "missing field \"sent_ns\"");
  if (!sent->is_number_integer()) return failCue(Reject::kBadType, "field \"sent_ns\" must be an integer");
  c.sentNs = sent->get<std::int64_t>();
  {
    Reject r{};
    std::string msg;
    if (!sessionField(j, c.session, r, msg)) return failCue(r, msg);
  }
  auto ref = j.find("ref_s");
  if (ref == j.end()) return failCue(Reject::kMissingField, "missing field \"ref_s\"");
  if (!ref->is_number()) return failCue(Reject::kBadType, "field \"ref_s\" must be a number");
  c.refS = ref->get<double>();
  if (auto bar = j.find("bar"); bar != j.end()) {
    if (!bar->is_number_integer()) return failCue(Reject::kBadType, "field \"bar\" must be an integer");
    const auto b = bar->get<std::int64_t>();
    if (b < 0 || b > 100000) return failCue(Reject::kOutOfRange, "bar must be in [0, 100000]");
    c.bar = static_cast<int>(b);
  }
  if (auto err = validate(c); !err.empty()) return failCue(Reject::kOutOfRange, err);
  return d;
}

std::array<char, kSessionIdLength + 1> makeSessionId() {
  std::random_device rd;
  std::mt19937_64 gen((static_cast<std::uint64_t>(rd()) << 32) ^ rd());
  const std::uint64_t v = gen();
  std::array<char, kSessionIdLength + 1> id{};
  std::snprintf(id.data(), id.size(), "%016llx", static_cast<unsigned long long>(v));
  return id;
}

}  // namespace protocol::v1
