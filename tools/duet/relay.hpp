#pragma once
// A fault-injecting UDP relay for tests and benchmarks: what a venue's network does to packets.
// FaultPlan (pure, seeded) decides each datagram's fate; runRelay() moves datagrams between two
// sockets by that plan.
//
//  - loss: each datagram is dropped with probability `loss`;
//  - bursts: a two-state (Gilbert) channel: in the bad state every datagram is lost; it is
//    entered with probability burstStart per datagram and lasts burstLength datagrams on average;
//  - gaps: nothing passes during [gapStart, gapStart + gapSeconds) after the first datagram;
//  - delay and jitter: each datagram is held delay + U(0, jitter) seconds, so a jitter larger
//    than the packet interval reorders them;
//  - duplicates: a datagram is sent twice with probability `duplicate`.
#include <atomic>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "common/config.hpp"

namespace duet::tools {

struct FaultConfig {
  double loss = 0;
  double burstStart = 0;
  double burstLength = 5;
  double gapStart = -1, gapSeconds = 0;
  double delaySeconds = 0, jitterSeconds = 0;
  double duplicate = 0;
  std::uint64_t seed = 1;
};

class FaultPlan {
 public:
  explicit FaultPlan(const FaultConfig& cfg);
  // The send times (seconds, same clock as `arrivalS`) of one datagram arriving at `arrivalS`:
  // none when it is lost, two when it is duplicated.
  std::vector<double> fate(double arrivalS);
  std::uint64_t dropped() const { return m_dropped; }
  std::uint64_t duplicated() const { return m_duplicated; }

 private:
  FaultConfig m_cfg;
  std::mt19937_64 m_rng;
  std::uniform_real_distribution<double> m_u{0.0, 1.0};
  bool m_bad = false, m_haveFirst = false;
  double m_first = 0;
  std::uint64_t m_dropped = 0, m_duplicated = 0;
};

struct RelayStats {
  std::uint64_t received = 0, forwarded = 0, dropped = 0, duplicated = 0;
};
// Relays datagrams from `listen` to `forward` (HOST:PORT each) until `stop`; writes the bound
// port to portFile if given. Throws duet::Error when a socket cannot be opened.
RelayStats runRelay(const std::string& listen, const std::string& forward, const FaultConfig& cfg,
                    const std::string& portFile, const std::atomic<bool>& stop, double idleExitS);

}  // namespace duet::tools
