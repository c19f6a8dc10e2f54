#pragma once
// One real FFT for the whole project, so that FFTW's planner, which is not thread-safe, is only
// ever entered under one process-wide lock: every plan is made and destroyed here (the tracker's
// features, the audio-to-body model's log-mel frames and the room simulation all use it, from
// any thread).
//
// RealFft(1024): input() holds 1024 floats, spectrum() 513 complex bins; forward() transforms
// input -> spectrum, inverse() spectrum -> input (unnormalised: a round trip multiplies by n, and
// it overwrites the spectrum). The constructor allocates and plans (FFTW_ESTIMATE: no timing
// runs, the same plan on every machine); forward()/inverse() are noexcept, allocate nothing and
// take no lock: realtime-safe, and thread-safe for distinct objects.
#include <complex>

namespace duet::fft {

class RealFft {
 public:
  // Throws duet::Error when n < 2 or FFTW cannot plan it. `withInverse` plans inverse() too.
  explicit RealFft(int n, bool withInverse = false);
  ~RealFft();
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  int size() const { return m_n; }
  int bins() const { return m_n / 2 + 1; }
  float* input() { return m_in; }
  std::complex<float>* spectrum() { return m_out; }
  const std::complex<float>* spectrum() const { return m_out; }
  void forward() noexcept;
  void inverse() noexcept;  // only with withInverse (otherwise a no-op)

 private:
  int m_n;
  float* m_in = nullptr;
  std::complex<float>* m_out = nullptr;
  void* m_forward = nullptr;
  void* m_inverse = nullptr;
};

}  // namespace duet::fft
