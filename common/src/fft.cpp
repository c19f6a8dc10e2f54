#include "common/fft.hpp"

#include <fftw3.h>

#include <mutex>
#include <string>

#include "common/error.hpp"

namespace duet::fft {
namespace {
std::mutex& plannerMutex() {  // FFTW's planner (plan, destroy) is not thread-safe
  static std::mutex m;
  return m;
}
fftwf_complex* asFftw(std::complex<float>* p) { return reinterpret_cast<fftwf_complex*>(p); }
}  // namespace

RealFft::RealFft(int n, bool withInverse) : m_n(n) {
  if (n < 2) throw duet::Error("FFT size must be at least 2, not " + std::to_string(n));
  std::lock_guard lock(plannerMutex());
  m_in = fftwf_alloc_real(static_cast<std::size_t>(n));
  m_out = reinterpret_cast<std::complex<float>*>(fftwf_alloc_complex(static_cast<std::size_t>(bins())));
  if (m_in && m_out) {
    m_forward = fftwf_plan_dft_r2c_1d(n, m_in, asFftw(m_out), FFTW_ESTIMATE);
    if (withInverse) m_inverse = fftwf_plan_dft_c2r_1d(n, asFftw(m_out), m_in, FFTW_ESTIMATE);
  }
  if (!m_forward || (withInverse && !m_inverse)) {
    if (m_forward) fftwf_destroy_plan(static_cast<fftwf_plan>(m_forward));
    if (m_inverse) fftwf_destroy_plan(static_cast<fftwf_plan>(m_inverse));
    fftwf_free(m_in);
    fftwf_free(m_out);
    throw duet::Error("FFTW could not make a plan of size " + std::to_string(n));
  }
}

RealFft::~RealFft() {
  std::lock_guard lock(plannerMutex());
  fftwf_destroy_plan(static_cast<fftwf_plan>(m_forward));
  if (m_inverse) fftwf_destroy_plan(static_cast<fftwf_plan>(m_inverse));
  fftwf_free(m_in);
  fftwf_free(m_out);
}

void RealFft::forward() noexcept { fftwf_execute(static_cast<fftwf_plan>(m_forward)); }

void RealFft::inverse() noexcept {
  if (m_inverse) fftwf_execute(static_cast<fftwf_plan>(m_inverse));
}

}  // namespace duet::fft
