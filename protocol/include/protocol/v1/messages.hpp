#pragma once
// Protocol duet/1: one JSON object per UDP datagram. See protocol/README.md for the schema.
#include <array>
#include <cstdint>
#include <limits>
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
  // Optional (duet/1.2): the tracker's input level, dBFS of the frame's samples, in [-200, 20].
  // NaN = not sent; not written.
  double inputDb = std::numeric_limits<double>::quiet_NaN();
};

// A cue (duet/1.2), from the animator (its operator) to the tracker: the pianist is at `refS`
// now (a restart at bar 57, a cut taken). The tracker starts a tracker there at once instead of
// waiting for its estimator. Absolute, so a lost cue costs only the cue; resent cues are told
// apart by seq (per sender session, +1 per cue).
struct Cue {
  std::uint64_t seq = 0;
  std::array<char, kSessionIdLength + 1> session{};  // the animator's run
  std::int64_t sentNs = 0;                           // sender's system clock, ns since the epoch
  double refS = 0;                                   // reference seconds, >= 0
  int bar = 0;                                       // the bar as the operator named it (0: none)
};

}  // namespace protocol::v1
