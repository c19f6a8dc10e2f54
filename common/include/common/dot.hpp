#pragma once
// A float dot product in eight independent partial sums, as one 8-lane vector (GCC / Clang
// vector extensions). The summation order is fixed, so the result is the same on every build
// and every CPU: without AVX the compiler splits the vector into two 4-lane halves (SSE on
// x86-64, NEON on ARM), with AVX it is one register, and the lanes add up in the same order.
// A single running sum is one long dependency chain, and the compiler may not vectorise it
// without reordering (that was most of the tracker's and the resampler's time).
//
// DUET_SIMD_CLONES on a hot function compiles it twice on x86-64, for AVX2 and for the
// baseline, and picks one when the program loads (GCC function multiversioning). The
// dot products inlined into it then use 8-lane registers where the CPU has them. No FMA: the
// AVX2 clone multiplies and adds separately, so both clones give bit-identical results.
#include <cstring>

// GCC only: Clang (14, Debian 12) emits no ifunc under the plain name for a clone called from
// another translation unit, so its builds (the fuzzers) link the baseline code.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(DUET_NO_SIMD_CLONES)
#define DUET_SIMD_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DUET_SIMD_CLONES
#endif

namespace duet {

inline float dot(const float* a, const float* b, int n) noexcept {
  using v8 = float __attribute__((vector_size(32)));
  v8 s = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    v8 x, y;
    std::memcpy(&x, a + i, sizeof x);
    std::memcpy(&y, b + i, sizeof y);
    s += x * y;
  }
  float acc[8];
  std::memcpy(acc, &s, sizeof s);
  for (int k = 0; i < n && k < 8; ++i, ++k) acc[k] += a[i] * b[i];  // k < 8 always (n - i < 8)
  return ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
}

}  // namespace duet

#include <cstddef>
#include <cstdint>

namespace duet {

// Unit vectors quantised to 16-bit fixed point (Q15: a component x is round(x * 32767)), rows
// padded with zeros to a multiple of 16 components. Their dot products are integer sums, exact
// in any order, so the AVX2, SSE2 and plain paths below give identical results on every CPU,
// and a row takes half the memory of floats: the tracker's windows (three trackers, 5 s ahead,
// 248 dimensions: 0.8 MB of floats a frame) then fit in a core's L2 cache.
// No overflow: for unit vectors the sum of |a_i b_i| is at most 1 (Cauchy-Schwarz), 32767^2 < 2^31.
constexpr float kQ15 = 32767.f;
constexpr int quantStride(int dims) { return (dims + 15) / 16 * 16; }
// Writes quantStride(dims) values: the components (clamped to [-1, 1]), then zeros.
void quantize(const float* v, int dims, std::int16_t* out) noexcept;
// out[j] = clamp(1 - dot(live, row j) / 32767^2, 0, 1) for j in [lo, hi); rows `stride` apart
// (stride = quantStride(dims)).
void quantCosts(const std::int16_t* live, const std::int16_t* rows, int stride, std::size_t lo, std::size_t hi,
                float* out) noexcept;
// The same in plain C++ (what the vector paths are tested against).
void quantCostsPlain(const std::int16_t* live, const std::int16_t* rows, int stride, std::size_t lo, std::size_t hi,
                     float* out) noexcept;
// Two references in one pass: out[j] = min(cost(live, a_j), cost(live, b_j) + penalty), each cost
// as quantCosts gives it (the live row is read once for both).
void quantCostsMin(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                   std::size_t hi, float penalty, float* out) noexcept;
void quantCostsMinPlain(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                        std::size_t hi, float penalty, float* out) noexcept;

}  // namespace duet
