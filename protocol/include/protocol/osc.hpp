#pragma once
// OSC 1.0 output of the position, for Max (udpreceive), Pure Data (netreceive -u -b + oscparse)
// and SuperCollider (OSCdef): one message per address and frame, every 20 ms.
//
//   /duet/position  f beats  f seconds   the reference position (quarter-note beats; seconds)
//   /duet/tempo     f bpm    f ratio     the pianist's tempo (quarter-note bpm; d ref / d live)
//   /duet/confidence f                   0..1
//   /duet/state     s                    "waiting", "tracking" or "lost"
//   /duet/live      f seconds            the live time of the frame
//
// Pure: bytes out (big-endian float32, strings NUL-padded to 4 bytes).
#include <cstdint>
#include <string>
#include <vector>

#include "protocol/v1/messages.hpp"

namespace protocol::osc {

struct Arg {
  char type;  // 'f' (float32), 'i' (int32) or 's' (string)
  float f = 0;
  std::string s;
  std::int32_t i = 0;
};
std::vector<std::uint8_t> message(const std::string& address, const std::vector<Arg>& args);
// An OSC bundle ("#bundle", time tag 1 = immediately, then each message with its size).
std::vector<std::uint8_t> bundle(const std::vector<std::vector<std::uint8_t>>& messages);
// The five messages of one position.
std::vector<std::vector<std::uint8_t>> positionMessages(const v1::Position& p);

}  // namespace protocol::osc
