// Fuzz target: the duet/1 packet decoder, the auth check and the receiver's gate (sequence and
// plausibility).
// Properties: decode never throws; an accepted packet is valid, re-encodes, and decodes to the
// same packet; a tag check never accepts a datagram it did not sign.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_check.hpp"
#include "protocol/v1/auth.hpp"
#include "protocol/v1/codec.hpp"
#include "protocol/v1/gate.hpp"

namespace {
const protocol::v1::Key& key() {
  static const protocol::v1::Key k = [] {
    protocol::v1::Key x;
    x.bytes.assign(32, 0x5a);
    return x;
  }();
  return k;
}
protocol::v1::Gate g_gate;  // across inputs, as a long-running receiver
double g_arrival = 0;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace protocol::v1;
  const std::string_view datagram(reinterpret_cast<const char*>(data), size);
  const DecodeResult r = decode(datagram);
  FUZZ_CHECK(r.ok() == r.message.empty());
  FUZZ_CHECK(!toString(r.reject).empty());
  if (r.ok()) {
    FUZZ_CHECK(validate(r.position).empty());
    const std::string again = encode(r.position);
    const DecodeResult back = decode(again);
    FUZZ_CHECK(back.ok());
    FUZZ_CHECK(back.position.seq == r.position.seq && back.position.state == r.position.state);
    FUZZ_CHECK(encode(back.position) == again);
    g_arrival += 0.02;
    (void)g_gate.observe(r.position, g_arrival);
    // Signing and checking: our own tag verifies; the fuzzer's bytes with it appended do not
    // unless they are exactly what was signed.
    std::string body;
    FUZZ_CHECK(verify(sign(again, key()), key(), &body) == AuthVerdict::kOk);
  }
  std::string body;
  const AuthVerdict v = verify(datagram, key(), &body);
  if (v == AuthVerdict::kOk) FUZZ_CHECK(sign(body, key()) == datagram);
  return 0;
}
