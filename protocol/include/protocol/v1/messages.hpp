#pragma once
// Protocol duet/1: one JSON object per UDP datagram. See protocol/README.md for the schema.
#include <array>
#include <cstdint>
#include <string_view>

namespace protocol::v1 {

inline constexpr std::string_view kVersion = "duet/1";
inline constexpr int kMajor = 1;
inline constexpr std::size_t kMaxMessageSize = 1200;  // bytes; fits any Ethernet/Wi-Fi MTU
inline constexpr std::size_t kSessionIdLength = 16;   // hex characters

enum class TrackerState : std::uint8_t { kWaiting, kTracking, kLost };
std::string_view toString(TrackerState s);

// A position packet: everything the animator needs, absolute (no deltas), so a lost packet costs
// nothing. Trivially copyable, so it can cross threads through a TripleBuffer.
struct Position {
  std::uint64_t seq = 0;                       // per session, +1 per packet
  std::array<char, kSessionIdLength + 1> session{};  // NUL-terminated hex id of the sender run
  std::int64_t sentNs = 0;                     // sender's system clock, ns since the UNIX epoch
  double liveS = 0;                            // live time t: seconds since the input stream began
  double rehearsalS = 0;                       // estimated rehearsal position r(t)
  double refS = 0;                             // reference position tau(t), seconds
  double refBeats = 0;                         // reference position in beats (quarter notes)
  double tempoRatio = 1;                       // d tau / d t (1 = the score's tempo)
  double tempoBpm = 0;                         // quarter-note bpm the pianist is playing at
  TrackerState state = TrackerState::kWaiting;
  double confidence = 0;                       // 0..1
  // Optional (duet/1.1): seconds from the live instant live_s to sending this packet, as far as
  // the sender knows (its input device's latency + processing). 0 = unknown or none; not written.
  double latencyS = 0;
};

}  // namespace protocol::v1
