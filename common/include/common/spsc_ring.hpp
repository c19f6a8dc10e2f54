#pragma once
// Single-producer single-consumer lock-free ring of trivially copyable items.
// push/pop are wait-free and realtime-safe (no allocation, no locks, no syscalls) once constructed.
// One thread may push and one other thread may pop; capacity is rounded up to a power of two.
#include <atomic>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace duet {

template <typename T>
class SpscRing {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  explicit SpscRing(std::size_t capacity) {
    std::size_t n = 1;
    while (n < capacity + 1) n <<= 1;
    m_buf.resize(n);
    m_mask = n - 1;
  }
  std::size_t capacity() const { return m_mask; }

  // Producer side. Writes up to n items, returns how many fit.
  std::size_t push(const T* items, std::size_t n) noexcept {
    const std::size_t w = m_write.load(std::memory_order_relaxed);
    const std::size_t r = m_read.load(std::memory_order_acquire);
    const std::size_t space = m_mask - ((w - r) & m_mask);
    const std::size_t count = n < space ? n : space;
    for (std::size_t i = 0; i < count; ++i) m_buf[(w + i) & m_mask] = items[i];
    m_write.store((w + count) & m_mask, std::memory_order_release);
    return count;
  }
  bool push(const T& item) noexcept { return push(&item, 1) == 1; }

  // Consumer side. Reads up to n items, returns how many were read.
  std::size_t pop(T* out, std::size_t n) noexcept {
    const std::size_t r = m_read.load(std::memory_order_relaxed);
    const std::size_t w = m_write.load(std::memory_order_acquire);
    const std::size_t avail = (w - r) & m_mask;
    const std::size_t count = n < avail ? n : avail;
    for (std::size_t i = 0; i < count; ++i) out[i] = m_buf[(r + i) & m_mask];
    m_read.store((r + count) & m_mask, std::memory_order_release);
    return count;
  }
  std::size_t available() const noexcept {
    return (m_write.load(std::memory_order_acquire) - m_read.load(std::memory_order_acquire)) & m_mask;
  }

 private:
  std::vector<T> m_buf;
  std::size_t m_mask = 0;
  alignas(64) std::atomic<std::size_t> m_write{0};
  alignas(64) std::atomic<std::size_t> m_read{0};
};

}  // namespace duet
