#include "tracker/detector.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tracker/features.hpp"

namespace tracker {

void readConfig(duet::config::Reader& r, DetectorConfig& c) {
  r.number("templateSeconds", c.templateSeconds, 0.1, 5);
  r.number("threshold", c.threshold, 0, 1, true);
  r.number("minLevelDb", c.minLevelDb, -140, 0);
  r.finish();
}

MusicDetector::MusicDetector(const DetectorConfig& cfg, const float* rehearsal, std::size_t frames, int dims,
                             std::size_t startFrame, double hopSeconds)
    : m_cfg(cfg), m_dims(dims) {
  startFrame = std::min(startFrame, frames - 1);
  m_len = std::clamp<std::size_t>(static_cast<std::size_t>(std::lround(cfg.templateSeconds / hopSeconds)), 2,
                                  frames - startFrame);
  m_tpl = rehearsal + startFrame * dims;
  m_end = startFrame + m_len - 1;
  m_D.assign(m_len, 0);
  m_L.assign(m_len, 1);
  m_prevD = m_D;
  m_prevL = m_L;
}

void MusicDetector::reset() noexcept {
  m_detected = false;
  m_first = true;
  m_cost = 1.0;
}

bool MusicDetector::process(const float* live, double levelDb) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Column t of a DTW with the template on the vertical axis (index i) and free start in live
  // time: D(0, t) = d(0, t); D(i, t) = min(D(i-1, t-1) + 2d, D(i, t-1) + d, D(i-1, t) + d).
  const bool quiet = levelDb < m_cfg.minLevelDb;
  for (std::size_t i = 0; i < m_len; ++i) {
    const double d = quiet ? 1.0 : frameCost(live, m_tpl + i * m_dims, m_dims);
    double D = kInf, L = 1;
    if (i == 0) {
      D = d;  // the template may start here
    } else {
      if (!m_first && m_prevD[i - 1] + 2 * d < D) { D = m_prevD[i - 1] + 2 * d; L = m_prevL[i - 1] + 2; }
      if (m_D[i - 1] + d < D) { D = m_D[i - 1] + d; L = m_L[i - 1] + 1; }
    }
    if (!m_first && m_prevD[i] + d < D) { D = m_prevD[i] + d; L = m_prevL[i] + 1; }
    m_D[i] = D;
    m_L[i] = L;
  }
  // A complete match must have taken at least half the template's length in live time.
  m_cost = m_L[m_len - 1] >= double(m_len) ? m_D[m_len - 1] / m_L[m_len - 1] : 1.0;
  if (!quiet && m_cost < m_cfg.threshold) m_detected = true;
  std::swap(m_D, m_prevD);
  std::swap(m_L, m_prevL);
  m_first = false;
  return m_detected;
}

}  // namespace tracker
