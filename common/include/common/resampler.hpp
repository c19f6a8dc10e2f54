#pragma once
// Rational polyphase resampler (a Kaiser-windowed sinc), streaming and allocation-free after
// construction. It converts the input files and the live device to the tracker's analysis rate.
//
// libsamplerate's sinc converters are general (any, even varying, ratio) and were 70% of an
// offline tracking run from a 48 kHz file; the ratios met in practice (44.1, 48, 96 kHz to
// 22.05 kHz: 1/2, 147/320, 147/640) are fixed and rational, and a polyphase filter computes
// each output as one short dot product. Ratios that need more than kMaxPhases phases are
// refused by supports(); callers fall back to libsamplerate for those.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace duet::audio {

struct ResamplerConfig {
  // Band edges as fractions of the lower Nyquist frequency (of the input or the output rate):
  // flat to passband, at least attenuationDb down from stopband. The tracker's features end
  // at 10.5 kHz of a 22.05 kHz analysis; what aliases from just above 11.025 kHz lands above
  // them.
  double passband = 0.86;
  double stopband = 1.09;
  double attenuationDb = 70;
};

class Resampler {
 public:
  static constexpr int kMaxPhases = 4096;
  static bool supports(int fromRate, int toRate);

  // Throws duet::Error for non-positive rates or a ratio supports() refuses.
  Resampler(int fromRate, int toRate, const ResamplerConfig& cfg = {});

  // Consumes n input samples and writes the outputs they complete to out, which must hold
  // maxOutput(n) samples; returns how many were written. Realtime-safe (no allocation).
  std::size_t process(const float* in, std::size_t n, float* out) noexcept;
  std::size_t maxOutput(std::size_t n) const { return static_cast<std::size_t>((n * std::uint64_t(m_L)) / m_M + 2); }

  // Output sample k stands for input time k / toRate - delaySeconds(): the filter's group delay.
  double delaySeconds() const { return m_delayOut / m_toRate; }
  double delayOutputSamples() const { return m_delayOut; }
  int up() const { return m_L; }
  int down() const { return m_M; }
  int tapsPerPhase() const { return m_K; }
  void reset() noexcept;

 private:
  static constexpr std::size_t kChunk = 2048;
  int m_L = 1, m_M = 1, m_K = 1;
  double m_toRate = 1, m_delayOut = 0;
  std::vector<float> m_taps;  // phase p: taps m_taps[p*K .. p*K+K), oldest input first
  std::vector<float> m_buf;   // the last K-1 inputs, then up to kChunk new ones
  std::uint64_t m_in = 0;     // inputs consumed
  std::uint64_t m_idx = 0;    // the input the next output ends on: floor(k M / L)
  std::uint64_t m_phase = 0;  // and its filter phase: k M mod L
};

// The whole signal converted and aligned: the group delay is removed, and the length is
// round(n * toRate / fromRate). libsamplerate for ratios the polyphase filter refuses.
std::vector<float> resampleAligned(const std::vector<float>& in, int fromRate, int toRate);

}  // namespace duet::audio
