#pragma once
// Counts, per thread, what an audio callback must never do: allocate or free memory (C and
// C++ heaps alike, in any library) and lock a mutex. Linked only into duet_rt_tests.
#include <cstddef>

namespace duet::rt {
struct Counts {
  std::size_t allocations = 0, frees = 0, locks = 0;
};
void beginAudioSection();  // marks the calling thread
Counts endAudioSection();  // unmarks it and returns what it did meanwhile
bool interposed();
}  // namespace duet::rt
