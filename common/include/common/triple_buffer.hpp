#pragma once
// Triple buffer: one writer publishes the latest value, one reader takes the latest value,
// neither ever waits. write() and read() are realtime-safe (no allocation, no locks).
#include <atomic>
#include <cstdint>
#include <type_traits>

namespace duet {

template <typename T>
class TripleBuffer {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  // Writer thread only.
  void write(const T& value) noexcept {
    m_slots[m_back] = value;
    // Swap the back slot with the middle one and mark it fresh.
    const std::uint32_t prev = m_middle.exchange(m_back | kFresh, std::memory_order_acq_rel);
    m_back = prev & kIndex;
  }
  // Reader thread only. Returns true when a value newer than the last read was taken.
  bool read(T& out) noexcept {
    if (m_middle.load(std::memory_order_acquire) & kFresh) {
      const std::uint32_t prev = m_middle.exchange(m_front, std::memory_order_acq_rel);
      m_front = prev & kIndex;
      out = m_slots[m_front];
      m_hasValue = true;
      return true;
    }
    if (m_hasValue) out = m_slots[m_front];
    return false;
  }
  bool hasValue() const noexcept { return m_hasValue; }

 private:
  static constexpr std::uint32_t kFresh = 4;
  static constexpr std::uint32_t kIndex = 3;
  T m_slots[3]{};
  std::uint32_t m_back = 0;
  std::uint32_t m_front = 1;
  bool m_hasValue = false;
  alignas(64) std::atomic<std::uint32_t> m_middle{2};
};

}  // namespace duet
