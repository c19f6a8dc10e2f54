#pragma once
// Per-session sequence bookkeeping for a receiver: counts packets lost by sequence gaps, drops
// duplicates and stale (reordered) packets, and follows a sender that restarts (new session id)
// at once. Pure and single-threaded.
//
// Example: seq 0,1,2,5 -> accept all, lost = 2; then 4 -> stale (dropped); then session B seq 0
// -> accepted, sessions = 2; then a late (or replayed) packet of session A -> stale: a sender never
// goes back to a session it left, so the receiver does not either (the last 8 are remembered).
#include <cstdint>
#include <cstring>

#include "protocol/v1/messages.hpp"

namespace protocol::v1 {

class SequenceTracker {
 public:
  enum class Verdict { kAccept, kStale, kDuplicate };
  Verdict observe(const Position& p) noexcept {
    if (!m_have || std::memcmp(p.session.data(), m_session.data(), m_session.size()) != 0) {
      for (const auto& old : m_previous)
        if (std::memcmp(p.session.data(), old.data(), old.size()) == 0) {
          ++m_stale;
          return Verdict::kStale;
        }
      if (m_have) {
        ++m_sessionChanges;
        m_previous[m_nextPrevious++ % m_previous.size()] = m_session;
      }
      m_session = p.session;
      m_have = true;
      m_last = p.seq;
      return Verdict::kAccept;
    }
    if (p.seq == m_last) {
      ++m_duplicates;
      return Verdict::kDuplicate;
    }
    if (p.seq < m_last) {
      ++m_stale;
      return Verdict::kStale;
    }
    m_lost += p.seq - m_last - 1;
    m_last = p.seq;
    return Verdict::kAccept;
  }
  std::uint64_t lost() const { return m_lost; }
  std::uint64_t stale() const { return m_stale; }
  std::uint64_t duplicates() const { return m_duplicates; }
  std::uint64_t sessionChanges() const { return m_sessionChanges; }

 private:
  std::array<char, kSessionIdLength + 1> m_session{};
  std::array<std::array<char, kSessionIdLength + 1>, 8> m_previous{};  // sessions left behind
  std::size_t m_nextPrevious = 0;
  bool m_have = false;
  std::uint64_t m_last = 0;
  std::uint64_t m_lost = 0, m_stale = 0, m_duplicates = 0, m_sessionChanges = 0;
};

}  // namespace protocol::v1
