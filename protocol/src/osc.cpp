#include "protocol/osc.hpp"

#include <cstring>

namespace protocol::osc {
namespace {
void bigEndian(std::vector<std::uint8_t>& out, std::uint32_t bits) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<std::uint8_t>(bits >> shift));
}
void padded(std::vector<std::uint8_t>& out, const std::string& s) {
  out.insert(out.end(), s.begin(), s.end());
  out.push_back(0);
  while (out.size() % 4) out.push_back(0);
}
}  // namespace

std::vector<std::uint8_t> message(const std::string& address, const std::vector<Arg>& args) {
  std::vector<std::uint8_t> out;
  padded(out, address);
  std::string tags = ",";
  for (const auto& a : args) tags += a.type;
  padded(out, tags);
  for (const auto& a : args) {
    if (a.type == 'f') {
      std::uint32_t bits;
      std::memcpy(&bits, &a.f, 4);
      bigEndian(out, bits);
    } else if (a.type == 'i') {
      bigEndian(out, static_cast<std::uint32_t>(a.i));
    } else {
      padded(out, a.s);
    }
  }
  return out;
}

std::vector<std::uint8_t> bundle(const std::vector<std::vector<std::uint8_t>>& messages) {
  std::vector<std::uint8_t> out;
  padded(out, "#bundle");
  bigEndian(out, 0);
  bigEndian(out, 1);  // time tag 1: immediately
  for (const auto& m : messages) {
    bigEndian(out, static_cast<std::uint32_t>(m.size()));
    out.insert(out.end(), m.begin(), m.end());
  }
  return out;
}

std::vector<std::vector<std::uint8_t>> positionMessages(const v1::Position& p) {
  auto f = [](double v) { return Arg{'f', static_cast<float>(v), {}}; };
  return {message("/duet/position", {f(p.refBeats), f(p.refS)}),
          message("/duet/tempo", {f(p.tempoBpm), f(p.tempoRatio)}),
          message("/duet/confidence", {f(p.confidence)}),
          message("/duet/state", {Arg{'s', 0, std::string(v1::toString(p.state))}}),
          message("/duet/live", {f(p.liveS)})};
}

}  // namespace protocol::osc
