#pragma once
// The receiver's judgement of decoded packets: sequence bookkeeping (loss, duplicates, stale and
// reordered packets, tracker restarts) and plausibility. A packet can be well-formed and in range
// and still be wrong: `live_s = 1e12`, `seq = 2^62`, a session id nobody is running, a position
// 50 s away from where the pianist was 20 ms ago. Such a packet comes from a buggy sender or a
// stranger on the network; the gate never lets one packet move the stream it follows.
//
// The gate follows one *track*: a session, its last accepted packet, and the receive clock's
// relation to its live time (offset = arrival - (live_s + latency_s) of the packets that
// travelled fastest: a low quantile of the last 512, FastestOffset, so that a few lying packets
// cannot set it). A packet of the track's session is consistent when
//   - its live time is where the receive clock puts it: no more than liveAheadSeconds ahead of
//     arrival - offset (e.g. 0.05 s), no more than liveBehindSeconds behind it (e.g. 2 s);
//   - it does not go back in live time (by more than liveAheadSeconds) against a lower seq;
//   - its seq is not far ahead: gap <= seqSlack + maxPacketsPerSecond * (receive time since the
//     last accepted packet), e.g. 8 + 200 * 0.02 s = 12 after one hop, 208 after a 1 s outage;
//   - while tracking, its position is within positionJumpSeconds (+ half the live time since the
//     last packet, for tempo drift) of the last packet extrapolated at its tempo, its tempo
//     within a factor tempoStepRatio of the last one (up to 1 s apart), and a tracker that has
//     found the music does not go back to waiting.
// An inconsistent packet is rejected as `implausible` (counted by rule). It may be the first of
// a real change (the tracker re-found the pianist elsewhere, its input clock slipped, it
// restarted): it becomes a *candidate* track, and when confirmPackets consecutive packets
// (spanning confirmSeconds of receive time) agree with it and none agrees with the current
// track in between, the candidate becomes the track (`jumps_followed`). A packet consistent with
// the current track drops the candidate, so a forged packet between real ones is never confirmed.
// A new session id is a change too: it is followed at once when the current session has been
// silent for sessionSilenceSeconds (a tracker that restarted), otherwise it must be confirmed.
// A session left behind is remembered with its last seq: its old packets (replays) are stale.
// Every packet, even the first of a session, whose live time is beyond maxLiveSeconds (1e9 s) is
// implausible: there is no stream to judge the first packet against, but no stream is that old.
//
// Worked example (defaults, packets every 20 ms): seq 100..102 accepted; a packet seq 103 with
// live_s 1e12 -> implausible (live_ahead), candidate; seq 103 (real) -> accepted, the candidate
// dropped; seq 2^62 -> implausible (seq_jump); 104 -> accepted. The real tracker re-finds the
// pianist 30 s further: packets 105, 106 -> implausible (position_jump), 107 (40 ms after 105) ->
// accepted, the track moved (jumps_followed = 1).
//
// Without a key, someone who sends a stream of consistent forged packets faster than the tracker
// can still steer the receiver: the gate stops single packets and bursts that contradict the
// stream; only --key stops a determined sender (see protocol/README.md).
//
// Pure and single-threaded: arrival times are passed in (seconds of any monotonic clock).
#include <array>
#include <nlohmann/json.hpp>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/config.hpp"
#include "protocol/v1/clock_offset.hpp"
#include "protocol/v1/messages.hpp"

namespace protocol::v1 {

// A sender's `latency_s` above this is not believed (no audio input is that slow): it counts as 0
// in the receive clock's offset, here and in the animator's LiveClock.
inline constexpr double kMaxBelievedLatencyS = 0.5;

struct GateConfig {
  double liveAheadSeconds = 0.05;       // a live time this far ahead of the receive clock's is implausible
  double liveBehindSeconds = 2.0;       // ... this far behind it (a packet that late is useless anyway)
  double maxPacketsPerSecond = 200;     // seq may run ahead by this per second of receive time ...
  double seqSlack = 8;                  // ... plus this many
  double positionJumpSeconds = 0.25;    // reference seconds away from the extrapolated position; below the
                                        // follower's resyncSeconds (0.4), so a packet let through never makes the violin seek
  double tempoStepRatio = 2.0;          // tempo may change by at most this factor between packets
  int confirmPackets = 3;               // consecutive agreeing packets that confirm a change ...
  double confirmSeconds = 0.03;         // ... spanning at least this much receive time
  double sessionSilenceSeconds = 0.25;  // a new session is followed at once after this silence
  double maxLiveSeconds = 1e9;          // no input stream has run this long (31 years): any packet beyond is implausible
};
// Named problems (empty = valid).
std::vector<std::string> validate(const GateConfig& c);
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, GateConfig& c);
void readConfig(duet::config::Reader& r, GateConfig& c);
nlohmann::json toJson(const GateConfig& c);  // every key with its value (--dump-config)

// Why a packet was judged implausible.
enum class Rule : std::uint8_t {
  kNone = 0,
  kLiveAhead,          // live time ahead of the receive clock's
  kLiveBehind,         // live time far behind it
  kTimeBack,           // live time went back against a higher seq
  kSeqJump,            // seq far ahead of what the elapsed time allows
  kPositionJump,       // position far from the extrapolated one
  kTempoJump,          // tempo changed by more than tempoStepRatio
  kStateOrder,          // tracking or lost, then waiting again
  kSessionUnconfirmed, // a new session while the current one is still sending
  kLiveAbsurd,         // a live time beyond maxLiveSeconds (checked on every packet, the first too)
  kCount
};
inline constexpr std::size_t kRuleCount = static_cast<std::size_t>(Rule::kCount);
std::string_view toString(Rule r);  // "live_ahead", "seq_jump", ...

class Gate {
 public:
  enum class Verdict : std::uint8_t { kAccept, kStale, kDuplicate, kImplausible };
  struct Judgement {
    Verdict verdict = Verdict::kAccept;
    Rule rule = Rule::kNone;        // for kImplausible
    bool sessionChanged = false;    // kAccept: this packet starts a new session
    bool jumpFollowed = false;      // kAccept: this packet confirmed a change of track
  };

  explicit Gate(const GateConfig& cfg = {}) : m_cfg(cfg) {}
  // Judges one decoded, in-range packet that arrived at `arrivalS`. noexcept, no allocation.
  Judgement observe(const Position& p, double arrivalS) noexcept;

  const GateConfig& config() const { return m_cfg; }
  std::uint64_t lost() const { return m_lost; }  // by seq gaps between accepted packets
  std::uint64_t stale() const { return m_stale; }
  std::uint64_t duplicates() const { return m_duplicates; }
  std::uint64_t sessionChanges() const { return m_sessionChanges; }
  std::uint64_t jumpsFollowed() const { return m_jumpsFollowed; }
  std::uint64_t implausible() const;
  std::uint64_t implausible(Rule r) const { return m_implausible[static_cast<std::size_t>(r)]; }

 private:
  using SessionId = std::array<char, kSessionIdLength + 1>;
  struct Track {
    bool valid = false;
    Position last{};
    double lastArrival = 0;
    double firstArrival = 0;
    int packets = 0;
    FastestOffset clock;  // the receive clock against the track's live time
  };
  struct LeftSession {
    SessionId id{};
    std::uint64_t lastSeq = 0;
  };
  static double offsetOf(const Position& p, double arrival) noexcept;
  Rule judge(const Track& t, const Position& p, double arrival) const noexcept;
  void extend(Track& t, const Position& p, double arrival) noexcept;
  void startTrack(Track& t, const Position& p, double arrival) noexcept;
  Judgement reject(Rule r) noexcept;
  Judgement candidate(const Position& p, double arrival, Rule why) noexcept;
  void leave(const Track& t) noexcept;
  const LeftSession* left(const SessionId& id) const noexcept;

  GateConfig m_cfg;
  Track m_track, m_candidate;
  std::array<LeftSession, 8> m_left{};  // sessions left behind
  std::size_t m_leftCount = 0, m_nextLeft = 0;
  std::uint64_t m_lost = 0, m_stale = 0, m_duplicates = 0, m_sessionChanges = 0, m_jumpsFollowed = 0;
  std::array<std::uint64_t, kRuleCount> m_implausible{};
};

}  // namespace protocol::v1
