#include "common/resampler.hpp"

#include <samplerate.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "common/dot.hpp"
#include "common/error.hpp"

namespace duet::audio {

namespace {
double besselI0(double x) {
  double sum = 1, term = 1;
  for (int k = 1; k < 64; ++k) {
    term *= (x / (2 * k)) * (x / (2 * k));
    sum += term;
    if (term < 1e-12 * sum) break;
  }
  return sum;
}

void reduce(int from, int to, int& up, int& down) {
  const int g = std::gcd(from, to);
  up = to / g;
  down = from / g;
}
}  // namespace

bool Resampler::supports(int fromRate, int toRate) {
  if (fromRate <= 0 || toRate <= 0) return false;
  int up = 0, down = 0;
  reduce(fromRate, toRate, up, down);
  return up <= kMaxPhases && down <= 64 * kMaxPhases;
}

Resampler::Resampler(int fromRate, int toRate, const ResamplerConfig& cfg) : m_toRate(toRate) {
  if (fromRate <= 0 || toRate <= 0)
    throw Error("resampler: rates must be positive (" + std::to_string(fromRate) + " -> " + std::to_string(toRate) + ")");
  if (!supports(fromRate, toRate))
    throw Error("resampler: " + std::to_string(fromRate) + " -> " + std::to_string(toRate) +
                " Hz needs more than " + std::to_string(kMaxPhases) + " filter phases");
  if (!(cfg.passband > 0 && cfg.passband < cfg.stopband && cfg.attenuationDb >= 20))
    throw Error("resampler: passband must be below stopband and attenuation at least 20 dB");
  reduce(fromRate, toRate, m_L, m_M);
  // Design at the upsampled rate L * fromRate; band edges relative to the lower Nyquist.
  const double nyqLow = 0.5 * std::min(fromRate, toRate);
  const double pass = cfg.passband * nyqLow, stop = cfg.stopband * nyqLow;
  const double A = cfg.attenuationDb;
  const double beta = A > 50 ? 0.1102 * (A - 8.7) : 0.5842 * std::pow(A - 21, 0.4) + 0.07886 * (A - 21);
  // Kaiser's length estimate, in input samples (taps per phase).
  const double transition = (stop - pass) / fromRate;  // cycles per input sample
  // The centre sits on a whole output sample (a multiple of M upsampled samples), so the delay
  // is a whole number of output samples and an aligned conversion has no fractional offset; the
  // few taps that costs are added back (M / L input samples).
  const int kaiser = static_cast<int>(std::ceil((A - 8) / (2.285 * 2 * M_PI * transition))) + 1;
  m_K = std::max(4, kaiser + (m_M + m_L - 1) / m_L + 1);
  const int N = m_L * m_K;
  const double up = double(m_L) * fromRate;
  const double fc = 0.5 * (pass + stop) / up;  // cycles per upsampled sample
  const long centre = static_cast<long>(std::ceil(0.5 * (N - 1) / m_M)) * m_M;
  const double halfWidth = double(N - 1 - centre);
  std::vector<double> h(static_cast<std::size_t>(N), 0.0);
  double sum = 0;
  for (int m = 0; m < N; ++m) {
    const double t = double(m - centre);
    if (std::abs(t) > halfWidth) continue;
    const double x = 2 * fc * t;
    const double sinc = std::abs(x) < 1e-12 ? 1.0 : std::sin(M_PI * x) / (M_PI * x);
    const double r = halfWidth > 0 ? t / halfWidth : 0.0;
    const double w = besselI0(beta * std::sqrt(std::max(0.0, 1 - r * r))) / besselI0(beta);
    h[static_cast<std::size_t>(m)] = 2 * fc * sinc * w;
    sum += h[static_cast<std::size_t>(m)];
  }
  // Unit gain for every phase on average: the taps sum to L.
  for (double& v : h) v *= m_L / sum;
  // Phase p's taps g_p[j] = h[p + j L] weigh input n - j; stored oldest input first.
  m_taps.assign(static_cast<std::size_t>(N), 0.f);
  for (int p = 0; p < m_L; ++p)
    for (int j = 0; j < m_K; ++j)
      m_taps[static_cast<std::size_t>(p * m_K + (m_K - 1 - j))] = static_cast<float>(h[static_cast<std::size_t>(p + j * m_L)]);
  // Output k at upsampled index k M sees the filter centre `centre` upsampled samples back.
  m_delayOut = double(centre / m_M);
  m_buf.assign(static_cast<std::size_t>(m_K - 1) + kChunk, 0.f);
}

void Resampler::reset() noexcept {
  std::fill(m_buf.begin(), m_buf.end(), 0.f);
  m_in = m_idx = m_phase = 0;
}

DUET_SIMD_CLONES std::size_t Resampler::process(const float* in, std::size_t n, float* out) noexcept {
  const std::size_t hist = static_cast<std::size_t>(m_K - 1);
  std::size_t written = 0;
  while (n > 0) {
    const std::size_t c = std::min(n, kChunk);
    std::copy(in, in + c, m_buf.begin() + static_cast<std::ptrdiff_t>(hist));
    const std::uint64_t first = m_in;  // input index of m_buf[hist]
    m_in += c;
    // Output k needs input floor(k M / L) (m_idx, phase m_phase), which must have arrived.
    const std::uint64_t stepIdx = std::uint64_t(m_M / m_L), stepPhase = std::uint64_t(m_M % m_L);
    while (m_idx < m_in) {
      const std::size_t at = static_cast<std::size_t>(m_idx - first);  // m_buf index of input m_idx, minus hist
      out[written++] = dot(&m_taps[m_phase * std::size_t(m_K)], &m_buf[at], m_K);
      m_idx += stepIdx;
      m_phase += stepPhase;
      if (m_phase >= std::uint64_t(m_L)) {
        m_phase -= std::uint64_t(m_L);
        ++m_idx;
      }
    }
    std::copy(m_buf.begin() + static_cast<std::ptrdiff_t>(c), m_buf.begin() + static_cast<std::ptrdiff_t>(c + hist),
              m_buf.begin());
    in += c;
    n -= c;
  }
  return written;
}

namespace {
std::vector<float> viaLibsamplerate(const std::vector<float>& mono, int fromRate, int toRate) {
  SRC_DATA d{};
  const double ratio = double(toRate) / fromRate;
  std::vector<float> out(static_cast<std::size_t>(mono.size() * ratio) + 16);
  d.data_in = mono.data();
  d.input_frames = static_cast<long>(mono.size());
  d.data_out = out.data();
  d.output_frames = static_cast<long>(out.size());
  d.src_ratio = ratio;
  d.end_of_input = 1;
  const int err = src_simple(&d, SRC_SINC_MEDIUM_QUALITY, 1);
  if (err) throw Error(std::string("resampling failed: ") + src_strerror(err));
  out.resize(static_cast<std::size_t>(d.output_frames_gen));
  return out;
}
}  // namespace

std::vector<float> resampleAligned(const std::vector<float>& in, int fromRate, int toRate) {
  if (fromRate == toRate || in.empty()) return in;
  if (!Resampler::supports(fromRate, toRate)) return viaLibsamplerate(in, fromRate, toRate);
  Resampler r(fromRate, toRate);
  const auto want = static_cast<std::size_t>(std::llround(double(in.size()) * toRate / fromRate));
  const auto skip = static_cast<std::size_t>(std::llround(r.delayOutputSamples()));
  std::vector<float> out(r.maxOutput(in.size()) + r.maxOutput(static_cast<std::size_t>(r.tapsPerPhase())) + 4);
  std::size_t n = r.process(in.data(), in.size(), out.data());
  const std::vector<float> zeros(static_cast<std::size_t>(r.tapsPerPhase()), 0.f);  // flush the filter
  n += r.process(zeros.data(), zeros.size(), out.data() + n);
  out.resize(n);
  out.erase(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(std::min(skip, out.size())));
  out.resize(want, 0.f);
  return out;
}

}  // namespace duet::audio
