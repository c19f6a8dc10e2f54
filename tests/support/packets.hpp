#pragma once
// A duet/1 position packet for tests, with the fields a follower reads.
#include <cstdint>
#include <cstring>

#include "protocol/v1/messages.hpp"

namespace duet::test {
inline protocol::v1::Position packet(std::uint64_t seq, double live, double ref, double tempo,
                                     protocol::v1::TrackerState s = protocol::v1::TrackerState::kTracking,
                                     const char* session = "00000000000000aa") {
  protocol::v1::Position p;
  p.seq = seq;
  std::memcpy(p.session.data(), session, 16);
  p.liveS = live;
  p.refS = ref;
  p.tempoRatio = tempo;
  p.state = s;
  p.confidence = 0.9;
  return p;
}
}  // namespace duet::test
