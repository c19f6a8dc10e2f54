#pragma once
// A float dot product in eight independent partial sums, as two 4-lane vectors (GCC / Clang
// vector extensions: SSE on x86-64, NEON on ARM, plain code elsewhere). The summation order is
// fixed, so the result is the same on every build; a single running sum is one long dependency
// chain, and the compiler may not vectorise it without reordering (that was most of the
// tracker's and the resampler's time).
#include <cstring>

namespace duet {

inline float dot(const float* a, const float* b, int n) noexcept {
  using v4 = float __attribute__((vector_size(16)));
  v4 s0 = {0.f, 0.f, 0.f, 0.f}, s1 = {0.f, 0.f, 0.f, 0.f};
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    v4 a0, a1, b0, b1;
    std::memcpy(&a0, a + i, sizeof a0);
    std::memcpy(&a1, a + i + 4, sizeof a1);
    std::memcpy(&b0, b + i, sizeof b0);
    std::memcpy(&b1, b + i + 4, sizeof b1);
    s0 += a0 * b0;
    s1 += a1 * b1;
  }
  float acc[8];
  std::memcpy(acc, &s0, sizeof s0);
  std::memcpy(acc + 4, &s1, sizeof s1);
  for (int k = 0; i < n; ++i, ++k) acc[k] += a[i] * b[i];
  return ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
}

}  // namespace duet
