#include "common/dot.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace duet {

void quantize(const float* v, int dims, std::int16_t* out) noexcept {
  const int stride = quantStride(dims);
  for (int i = 0; i < dims; ++i) {
    const float y = std::clamp(v[i], -1.f, 1.f) * kQ15;  // to nearest, halves away from zero
    out[i] = static_cast<std::int16_t>(y >= 0.f ? int(y + 0.5f) : -int(-y + 0.5f));
  }
  for (int i = dims; i < stride; ++i) out[i] = 0;
}

namespace {

constexpr float kInvQ15Squared = 1.f / (kQ15 * kQ15);

inline float costOf(std::int32_t s) noexcept {
  const float c = 1.f - float(s) * kInvQ15Squared;
  return c < 0.f ? 0.f : (c > 1.f ? 1.f : c);
}


#if defined(__x86_64__)
// pmaddwd: 16-bit products summed in pairs into 32-bit lanes.
void costsSse2(const std::int16_t* live, const std::int16_t* rows, int stride, std::size_t lo, std::size_t hi,
               float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) {
    const std::int16_t* r = rows + j * static_cast<std::size_t>(stride);
    __m128i acc0 = _mm_setzero_si128(), acc1 = _mm_setzero_si128();
    for (int i = 0; i < stride; i += 16) {
      const __m128i a0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(live + i));
      const __m128i a1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(live + i + 8));
      const __m128i b0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + i));
      const __m128i b1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + i + 8));
      acc0 = _mm_add_epi32(acc0, _mm_madd_epi16(a0, b0));
      acc1 = _mm_add_epi32(acc1, _mm_madd_epi16(a1, b1));
    }
    __m128i acc = _mm_add_epi32(acc0, acc1);
    acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, 0x4E));
    acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, 0xB1));
    out[j] = costOf(_mm_cvtsi128_si32(acc));
  }
}

__attribute__((target("avx2"))) void costsAvx2(const std::int16_t* live, const std::int16_t* rows, int stride,
                                                std::size_t lo, std::size_t hi, float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) {
    const std::int16_t* r = rows + j * static_cast<std::size_t>(stride);
    __m256i acc = _mm256_setzero_si256();
    for (int i = 0; i < stride; i += 16) {
      const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(live + i));
      const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + i));
      acc = _mm256_add_epi32(acc, _mm256_madd_epi16(a, b));
    }
    __m128i s = _mm_add_epi32(_mm256_castsi256_si128(acc), _mm256_extracti128_si256(acc, 1));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xB1));
    out[j] = costOf(_mm_cvtsi128_si32(s));
  }
}

__attribute__((target("avx2"))) void costsMinAvx2(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b,
                                                   int stride, std::size_t lo, std::size_t hi, float penalty,
                                                   float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) {
    const std::int16_t* ra = a + j * static_cast<std::size_t>(stride);
    const std::int16_t* rb = b + j * static_cast<std::size_t>(stride);
    __m256i accA = _mm256_setzero_si256(), accB = _mm256_setzero_si256();
    for (int i = 0; i < stride; i += 16) {
      const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(live + i));
      accA = _mm256_add_epi32(accA, _mm256_madd_epi16(x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ra + i))));
      accB = _mm256_add_epi32(accB, _mm256_madd_epi16(x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rb + i))));
    }
    __m128i sa = _mm_add_epi32(_mm256_castsi256_si128(accA), _mm256_extracti128_si256(accA, 1));
    __m128i sb = _mm_add_epi32(_mm256_castsi256_si128(accB), _mm256_extracti128_si256(accB, 1));
    sa = _mm_add_epi32(sa, _mm_shuffle_epi32(sa, 0x4E));
    sb = _mm_add_epi32(sb, _mm_shuffle_epi32(sb, 0x4E));
    sa = _mm_add_epi32(sa, _mm_shuffle_epi32(sa, 0xB1));
    sb = _mm_add_epi32(sb, _mm_shuffle_epi32(sb, 0xB1));
    out[j] = std::min(costOf(_mm_cvtsi128_si32(sa)), costOf(_mm_cvtsi128_si32(sb)) + penalty);
  }
}
#endif

using CostsMinFn = void (*)(const std::int16_t*, const std::int16_t*, const std::int16_t*, int, std::size_t, std::size_t,
                            float, float*) noexcept;

using CostsFn = void (*)(const std::int16_t*, const std::int16_t*, int, std::size_t, std::size_t, float*) noexcept;

CostsFn pickCosts() noexcept {
#if defined(__x86_64__)
  __builtin_cpu_init();  // this runs as a static initialiser
  if (__builtin_cpu_supports("avx2")) return &costsAvx2;
  return &costsSse2;
#else
  return &quantCostsPlain;
#endif
}

const CostsFn kCosts = pickCosts();

void costsMinTwoPasses(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                       std::size_t hi, float penalty, float* out) noexcept;

CostsMinFn pickCostsMin() noexcept {
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) return &costsMinAvx2;
#endif
  return &costsMinTwoPasses;
}

const CostsMinFn kCostsMin = pickCostsMin();

}  // namespace

void quantCostsPlain(const std::int16_t* live, const std::int16_t* rows, int stride, std::size_t lo, std::size_t hi,
                     float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) {
    const std::int16_t* r = rows + j * static_cast<std::size_t>(stride);
    std::int32_t s = 0;
    for (int i = 0; i < stride; ++i) s += std::int32_t(live[i]) * std::int32_t(r[i]);
    out[j] = costOf(s);
  }
}

void quantCosts(const std::int16_t* live, const std::int16_t* rows, int stride, std::size_t lo, std::size_t hi,
                float* out) noexcept {
  kCosts(live, rows, stride, lo, hi, out);
}

namespace {
// Both references row by row through a single-reference path.
void minOfSingleRows(CostsFn costs, const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride,
                     std::size_t lo, std::size_t hi, float penalty, float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) {
    float ca = 0, cb = 0;
    costs(live, a + j * static_cast<std::size_t>(stride), stride, 0, 1, &ca);
    costs(live, b + j * static_cast<std::size_t>(stride), stride, 0, 1, &cb);
    out[j] = std::min(ca, cb + penalty);
  }
}
// Without AVX2: each row through the single-row path of this CPU.
void costsMinTwoPasses(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                       std::size_t hi, float penalty, float* out) noexcept {
  minOfSingleRows(kCosts, live, a, b, stride, lo, hi, penalty, out);
}
}  // namespace

void quantCostsMinPlain(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                        std::size_t hi, float penalty, float* out) noexcept {
  minOfSingleRows(&quantCostsPlain, live, a, b, stride, lo, hi, penalty, out);
}

void quantCostsMin(const std::int16_t* live, const std::int16_t* a, const std::int16_t* b, int stride, std::size_t lo,
                   std::size_t hi, float penalty, float* out) noexcept {
  kCostsMin(live, a, b, stride, lo, hi, penalty, out);
}

}  // namespace duet
