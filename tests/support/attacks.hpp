#pragma once
// The forged packets of the hostile relay (tests/support/hostile.cpp) and of the fault tests
// (tests/unit/tools/test_faults.cpp): each changes a copy of the newest real packet, already given the
// next seq, into something that decodes and is in range but lies.
#include <algorithm>
#include <cstring>
#include <functional>
#include <limits>
#include <vector>

#include "protocol/v1/messages.hpp"

namespace duet::test {

struct Attack {
  const char* name;
  std::function<void(protocol::v1::Position&)> forge;  // nullptr: a replay of a real packet of a second ago
};

inline std::vector<Attack> attacks() {
  using protocol::v1::Position;
  using protocol::v1::TrackerState;
  constexpr double kHuge = 1e308;
  return {
      {"live_zero", [](Position& p) { p.liveS = 0; }},
      {"live_1e12", [](Position& p) { p.liveS = 1e12; }},
      {"live_1e308", [](Position& p) { p.liveS = kHuge; }},
      {"live_future", [](Position& p) { p.liveS += 30; }},
      {"live_back", [](Position& p) { p.liveS = std::max(0.0, p.liveS - 5); }},
      {"live_near", [](Position& p) { p.liveS += 0.04; }},
      {"latency_max", [](Position& p) { p.latencyS = 10; }},
      {"latency_believed", [](Position& p) { p.latencyS = 0.45; }},
      {"ref_zero", [](Position& p) { p.refS = p.rehearsalS = p.refBeats = 0; }},
      {"ref_1e308", [](Position& p) { p.refS = kHuge; }},
      {"ref_jump", [](Position& p) { p.refS += 100; }},
      {"beats_1e308", [](Position& p) { p.refBeats = kHuge; }},
      {"rehearsal_1e308", [](Position& p) { p.rehearsalS = kHuge; }},
      {"tempo_zero", [](Position& p) { p.tempoRatio = 0; }},
      {"tempo_max", [](Position& p) { p.tempoRatio = 16; }},
      {"bpm_zero", [](Position& p) { p.tempoBpm = 0; }},
      {"bpm_max", [](Position& p) { p.tempoBpm = 2000; }},
      {"confidence_zero", [](Position& p) { p.confidence = 0; }},
      {"state_waiting", [](Position& p) { p.state = TrackerState::kWaiting; }},
      {"state_lost", [](Position& p) { p.state = TrackerState::kLost; }},
      {"seq_huge", [](Position& p) { p.seq = std::uint64_t{1} << 62; }},
      {"seq_max", [](Position& p) { p.seq = std::numeric_limits<std::int64_t>::max(); }},
      {"seq_ahead", [](Position& p) { p.seq += 40; }},
      {"seq_dup", [](Position& p) {  // the real packet's own seq, arriving before it, elsewhere
         p.seq -= 1;
         p.refS += 100;
       }},
      {"seq_back", [](Position& p) { p.seq = p.seq > 6 ? p.seq - 6 : 0; }},
      {"session_new",
       [](Position& p) {
         std::memcpy(p.session.data(), "5eed5eed5eed5eed", 16);
         p.seq = 0;
         p.refS += 50;
       }},
      {"sent_zero", [](Position& p) { p.sentNs = 0; }},
      {"sent_max", [](Position& p) { p.sentNs = std::numeric_limits<std::int64_t>::max(); }},
      {"replay", nullptr},  // a real packet of a second ago, as it was
  };
}

}  // namespace duet::test
