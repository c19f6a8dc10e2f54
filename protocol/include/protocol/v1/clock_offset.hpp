#pragma once
// The receive clock's offset from a sender's live time, robust to a minority of lying packets:
// offset = arrival - (live_s + latency_s) of the packets that travelled fastest. The smallest
// offset would do on an honest network, but one packet claiming a live time a little ahead sets
// it for good (the violin then plays early), and a few such packets can walk it away. So the
// offset in force is a low quantile (2%) of the last 512 offsets (about 10 s at 50 packets a
// second), never below the second smallest: fewer than one lying packet in fifty cannot move
// it, a network that gets faster or a sender's clock that drifts either way is followed within
// a window, and on a jittery network it sits a little above the very fastest (with 0-30 ms of
// uniform jitter: 0.6 ms).
//
// Example: offsets 10.000 s for 500 packets, then one at 9.960 (40 ms ahead): the offset stays
// 10.000; 11 such packets among the last 512: it moves to 9.960.
//
// Pure, fixed size, no allocation after construction; add() is O(windowPackets).
#include <algorithm>
#include <array>
#include <cstddef>

namespace protocol::v1 {

class FastestOffset {
 public:
  static constexpr std::size_t kWindowPackets = 512;
  static constexpr double kQuantile = 0.02;

  void reset() noexcept { m_count = m_next = 0; }
  void add(double offset) noexcept {
    m_ring[m_next] = offset;
    m_next = (m_next + 1) % kWindowPackets;
    if (m_count < kWindowPackets) ++m_count;
    std::copy(m_ring.begin(), m_ring.begin() + static_cast<std::ptrdiff_t>(m_count), m_scratch.begin());
    const std::size_t k = std::min(m_count - 1, std::max<std::size_t>(1, static_cast<std::size_t>(kQuantile * double(m_count))));
    std::nth_element(m_scratch.begin(), m_scratch.begin() + static_cast<std::ptrdiff_t>(k),
                     m_scratch.begin() + static_cast<std::ptrdiff_t>(m_count));
    m_value = m_scratch[k];
  }
  bool empty() const { return m_count == 0; }
  double value() const { return m_value; }  // valid after the first add()

 private:
  std::array<double, kWindowPackets> m_ring{}, m_scratch{};
  std::size_t m_count = 0, m_next = 0;
  double m_value = 0;
};

}  // namespace protocol::v1
