#pragma once
// Counts C++ heap allocations (global operator new) on the calling thread, for zero-allocation
// tests of realtime paths. Allocations through malloc in C libraries are not seen.
#include <cstddef>

namespace duet::test {
std::size_t allocationsOnThisThread();
}
