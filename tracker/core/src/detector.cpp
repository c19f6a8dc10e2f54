#include "tracker/detector.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tracker/features.hpp"

namespace tracker {

void fields(duet::config::Visitor& r, DetectorConfig& c) {
  r.number("templateSeconds", c.templateSeconds, {0.1, 5}, "the rehearsal's opening the music detector looks for");
  r.number("threshold", c.threshold, {0, 1, true}, "mean match cost below which the opening is recognised (steps (1,1), (1,2), (2,1): the "
          "opening at 0.5x to 2x)");
  r.number("minLevelDb", c.minLevelDb, {-140, 0}, "quieter frames never count as music");
  r.boolean("squeezedStart", c.squeezedStart, "a match that spans fewer live frames than the template (it fires before the live reaches "
          "the template's end, a path squeezed through a held chord) starts the tracker at the "
          "template's first frame plus those live frames, as at the rehearsal's tempo; false: at the "
          "template's end. An opening truly played at 2x starts half a template behind "
          "(`tracker/README.md`, sixteenth session)");
}

void readConfig(duet::config::Reader& r, DetectorConfig& c) {
  fields(r, c);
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
  for (auto* v : {&m_D, &m_L, &m_d, &m_D1, &m_L1, &m_d1, &m_D2, &m_L2, &m_S, &m_S1, &m_S2}) v->assign(m_len, 0.0);
  reset();
}

std::size_t MusicDetector::startFrame() const {
  if (!m_cfg.squeezedStart || m_liveFrames == 0 || m_liveFrames >= m_len) return m_end;
  return m_end - (m_len - m_liveFrames);
}

void MusicDetector::reset() noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  m_detected = false;
  m_cost = 1.0;
  m_t = 0;
  std::fill(m_D1.begin(), m_D1.end(), kInf);
  std::fill(m_D2.begin(), m_D2.end(), kInf);
  std::fill(m_L1.begin(), m_L1.end(), 1.0);
  std::fill(m_L2.begin(), m_L2.end(), 1.0);
  std::fill(m_d1.begin(), m_d1.end(), 1.0);
  m_liveFrames = 0;
}

DUET_SIMD_CLONES bool MusicDetector::process(const float* live, double levelDb) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const bool quiet = levelDb < m_cfg.minLevelDb;
  for (std::size_t i = 0; i < m_len; ++i) m_d[i] = quiet ? 1.0 : frameCost(live, m_tpl + i * m_dims, m_dims);
  for (std::size_t i = 0; i < m_len; ++i) {
    const double d = m_d[i];
    if (i == 0) {  // the template may start at any live frame
      m_D[0] = d;
      m_L[0] = 1;
      m_S[0] = double(m_t);
      continue;
    }
    double best = kInf, D = kInf, L = 1, S = 0;
    auto consider = [&](double cand, double len, double start) {
      if (cand < kInf && cand / len < best) {
        best = cand / len;
        D = cand;
        L = len;
        S = start;
      }
    };
    consider(m_D1[i - 1] + d, m_L1[i - 1] + 1, m_S1[i - 1]);                           // (1, 1)
    if (i >= 2) consider(m_D1[i - 2] + m_d[i - 1] + d, m_L1[i - 2] + 2, m_S1[i - 2]);  // template twice as fast
    consider(m_D2[i - 1] + m_d1[i] + d, m_L2[i - 1] + 2, m_S2[i - 1]);                 // template half as fast
    m_D[i] = D;
    m_L[i] = L;
    m_S[i] = S;
  }
  m_cost = m_D[m_len - 1] < kInf ? m_D[m_len - 1] / m_L[m_len - 1] : 1.0;
  if (!quiet && m_cost < m_cfg.threshold && !m_detected) {
    m_detected = true;
    m_liveFrames = static_cast<std::size_t>(double(m_t) - m_S[m_len - 1] + 1.0);
  }
  // Shift the columns: t-1 -> t-2, t -> t-1.
  std::swap(m_D2, m_D1);
  std::swap(m_L2, m_L1);
  std::swap(m_D1, m_D);
  std::swap(m_L1, m_L);
  std::swap(m_d1, m_d);
  std::swap(m_S2, m_S1);
  std::swap(m_S1, m_S);
  ++m_t;
  return m_detected;
}

}  // namespace tracker
