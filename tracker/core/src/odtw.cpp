#include "tracker/odtw.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "tracker/features.hpp"

namespace tracker {

void fields(duet::config::Visitor& r, OdtwConfig& c) {
  r.number("backSeconds", c.backSeconds, {0, 30}, "rehearsal window behind a tracker's position (a tracker hardly moves back; other trackers "
          "catch restarts)");
  r.number("aheadSeconds", c.aheadSeconds, {0, 60, true}, "rehearsal window ahead of it");
  r.integer("maxRun", c.maxRun, 0, 100, "extra rehearsal frames a path may take per live frame (slope ≤ maxRun + 1)");
  r.number("recentSeconds", c.recentSeconds, {0.1, 60}, "time constant of a tracker's recent cost, which the decision compares");
  r.number("tempoPull", c.tempoPull, {0, 10}, "tie-break toward the tempo's prediction (cost per second of distance); measured harmful, "
          "off");
  r.boolean("liveSteps", c.liveSteps, "step pattern: one cell per live frame, cells compared by summed cost (true); the classic "
          "symmetric pattern with D / L (false), which stalls on fast takes and another piano");
  r.number("stallPenalty", c.stallPenalty, {0, 10}, "cost added when the path stays on a rehearsal frame for a live frame (live steps)");
  r.number("skipPenalty", c.skipPenalty, {0, 10}, "cost added per rehearsal frame skipped beyond one per live frame (live steps)");
  r.number("tempoBand", c.tempoBand, {0, 10}, "the penalty-free steps follow the tempo: only 1 within this of 1×, 0 and 1 below (a slow "
          "take), 1 and 2 above (a fast one)");
}

void readConfig(duet::config::Reader& r, OdtwConfig& c) {
  fields(r, c);
  r.finish();
}

OnlineDtw::OnlineDtw(const OdtwConfig& cfg, const float* rehearsal, std::size_t frames, int dims,
                     double hopSeconds)
    : m_cfg(cfg), m_ref(rehearsal), m_n(frames), m_dims(dims), m_hop(hopSeconds) {
  m_back = static_cast<std::size_t>(std::lround(cfg.backSeconds / hopSeconds));
  m_ahead = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(cfg.aheadSeconds / hopSeconds)));
  m_recentAlpha = 1.0 - std::exp(-hopSeconds / cfg.recentSeconds);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  m_prevD.assign(m_n, kInf);
  m_curD.assign(m_n, kInf);
  m_prevL.assign(m_n, 1.0);
  m_curL.assign(m_n, 1.0);
  m_curRun.assign(m_n, 0);
}

DUET_SIMD_CLONES void OnlineDtw::computeRow(const float* live, bool first, double predicted, const float* costs) noexcept {
  const double pull = m_cfg.tempoPull * m_hop;  // per frame of distance
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double bestNorm = kInf, bestLocal = 1.0;
  std::size_t best = m_pos;
  const int maxRun = m_cfg.maxRun;
  for (std::size_t j = m_lo; j <= m_hi; ++j) {
    const double d = costs ? costs[j] : frameCost(live, m_ref + j * m_dims, m_dims);
    double D = kInf, L = 1.0;
    int run = 0;
    if (first) {
      if (j == m_lo) {
        D = d;
      } else if (m_curRun[j - 1] < maxRun) {
        D = m_curD[j - 1] + d;
        L = m_curL[j - 1] + 1.0;
        run = m_curRun[j - 1] + 1;
      }
    } else {
      const bool up = j >= m_prevLo && j <= m_prevHi;
      const bool diag = j >= 1 && j - 1 >= m_prevLo && j - 1 <= m_prevHi;
      if (diag && m_prevD[j - 1] + 2 * d < D) { D = m_prevD[j - 1] + 2 * d; L = m_prevL[j - 1] + 2; run = 0; }
      if (up && m_prevD[j] + d < D) { D = m_prevD[j] + d; L = m_prevL[j] + 1; run = 0; }
      if (j > m_lo && m_curRun[j - 1] < maxRun && m_curD[j - 1] + d < D) {
        D = m_curD[j - 1] + d;
        L = m_curL[j - 1] + 1;
        run = m_curRun[j - 1] + 1;
      }
    }
    m_curD[j] = D;
    m_curL[j] = L;
    m_curRun[j] = run;
    if (D < kInf) {
      const double norm = D / L + pull * std::abs(double(j) - predicted);
      if (norm < bestNorm) {
        bestNorm = norm;
        best = j;
        bestLocal = d;
      }
    }
  }
  m_pos = best;
  m_expected = double(best);
  m_local = bestLocal;
}

DUET_SIMD_CLONES void OnlineDtw::computeLiveRow(const float* live, bool first, double predicted, const float* costs) noexcept {
  const double pull = m_cfg.tempoPull * m_hop;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const int maxStep = std::min(m_cfg.maxRun + 1, kMaxStep);
  double pen[kMaxStep + 1];  // the penalty of a step of k rehearsal frames, this row
  for (int k = 0; k <= maxStep; ++k)
    pen[k] = k < m_freeLo ? m_cfg.stallPenalty * (m_freeLo - k) : k > m_freeHi ? m_cfg.skipPenalty * (k - m_freeHi) : 0.0;
  // First each cell's D (infinite where no step reaches it), then one pass for the best cell and
  // the reached span.
  auto from = [&](std::size_t j) {  // the best predecessor of cell j, with bounds tests
    double f = kInf;
    for (int k = 0; k <= maxStep; ++k) {
      if (j < m_prevLo + static_cast<std::size_t>(k)) break;
      const std::size_t i = j - static_cast<std::size_t>(k);
      if (i > m_prevHi) continue;
      f = std::min(f, m_prevD[i] + pen[k]);
    }
    return f;
  };
  std::size_t j = m_lo;
  if (!first && costs) {
    // Shared costs: every cell's cost is there to read (finite, stale where unreachable), and
    // m_prevD is infinite outside the previous window, so from maxStep on each cell is a fixed
    // min over the steps with no bounds tests (vectorisable). An unreachable cell comes out
    // infinite, as below, and no cell differs.
    for (; j <= m_hi && j < static_cast<std::size_t>(maxStep); ++j) m_curD[j] = from(j) + double(costs[j]);
    for (; j <= m_hi; ++j) {
      double f = m_prevD[j] + pen[0];
      for (int k = 1; k <= maxStep; ++k) {
        const double v = m_prevD[j - static_cast<std::size_t>(k)] + pen[k];
        f = v < f ? v : f;
      }
      m_curD[j] = f + double(costs[j]);
    }
  }
  for (; j <= m_hi; ++j) {
    const double f = first ? (j <= m_startHi ? 0.0 : kInf) : from(j);
    // Only reachable cells are costed.
    m_curD[j] = f == kInf ? kInf : f + (costs ? double(costs[j]) : double(frameCost(live, m_ref + j * m_dims, m_dims)));
  }
  double bestScore = kInf, bestD = kInf, bestLocal = 1.0;
  std::size_t best = m_pos, reachLo = m_hi, reachHi = m_lo;
  for (j = m_lo; j <= m_hi; ++j) {
    const double D = m_curD[j];
    if (D == kInf) continue;
    reachLo = std::min(reachLo, j);
    reachHi = j;
    const double score = D + pull * std::abs(double(j) - predicted);
    if (score < bestScore) {
      bestScore = score;
      bestD = D;
      best = j;
    }
  }
  if (bestD < kInf) bestLocal = costs ? double(costs[best]) : double(frameCost(live, m_ref + best * m_dims, m_dims));
  // Keep the numbers small: only differences within a row matter.
  if (bestD < kInf)
    for (j = m_lo; j <= m_hi; ++j) m_curD[j] -= bestD;
  m_pos = best;
  m_expected = double(best);
  m_local = bestLocal;
  m_reachLo = reachLo;
  m_reachHi = reachHi;
}

void OnlineDtw::start(const float* live, std::size_t j0, double priorCost, std::size_t spread) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (m_everStarted)  // invalidate what a previous run left
    for (std::size_t j = m_prevLo; j <= m_prevHi; ++j) m_prevD[j] = kInf;
  m_started = m_everStarted = true;
  m_pos = std::min(j0, m_n - 1);
  const std::size_t at = m_pos;
  if (!m_cfg.liveSteps) spread = 0;
  m_lo = m_pos - std::min(spread, m_pos);
  m_hi = std::min(m_n - 1, m_pos + m_ahead);
  m_startHi = std::min(m_hi, m_pos + spread);
  if (m_cfg.liveSteps) computeLiveRow(live, true, double(m_pos), nullptr);
  else computeRow(live, true, double(m_pos), nullptr);
  m_pos = at;  // a single frame says little: stay at the start
  m_expected = double(at);
  m_recent = priorCost;
  std::swap(m_prevD, m_curD);
  std::swap(m_prevL, m_curL);
  for (std::size_t j = m_lo; j <= m_hi; ++j) m_curD[j] = kInf;
  m_prevLo = m_lo;
  m_prevHi = m_hi;
}

std::pair<std::size_t, std::size_t> OnlineDtw::window() const noexcept {
  // The window follows the position but never moves back past the previous window's start
  // (paths cannot go backwards).
  const std::size_t lo = std::max(m_prevLo, m_pos > m_back ? m_pos - m_back : 0);
  return {lo, std::max(lo, std::min(m_n - 1, m_pos + m_ahead))};
}

std::pair<std::size_t, std::size_t> OnlineDtw::nextWindow() const noexcept {
  const auto [lo, hi] = window();
  // With live steps only cells within maxRun + 1 of the last row's reached cells (finite D) are
  // costed: after a start the reached span grows by maxRun frames a row.
  if (m_cfg.liveSteps) {
    const std::size_t reachLo = std::max(lo, m_reachLo);
    const std::size_t reachHi = std::min(hi, m_reachHi + static_cast<std::size_t>(std::min(m_cfg.maxRun + 1, kMaxStep)));
    return {reachLo, std::max(reachLo, reachHi)};
  }
  return {lo, hi};
}

std::size_t OnlineDtw::step(const float* live, double advance) noexcept { return step(live, advance, nullptr); }

std::size_t OnlineDtw::step(const float* live, double advance, const float* costs) noexcept {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::tie(m_lo, m_hi) = window();
  for (std::size_t j = m_lo; j <= m_hi; ++j) m_curD[j] = kInf;
  // The prediction runs on from the last prediction (not the last argmin), so a tie-broken
  // position keeps the tempo through a long held chord.
  const double predicted = m_expected + advance;
  // Steps free of penalty: those around the tempo (0 and 1 at 0.7x, 1 and 2 at 1.3x, only 1
  // near 1x), so the path's slope is not pulled toward 1 when the take is slower or faster.
  if (std::abs(advance - 1.0) <= m_cfg.tempoBand) {
    m_freeLo = m_freeHi = 1;
  } else {
    m_freeLo = static_cast<int>(std::floor(advance));
    m_freeHi = static_cast<int>(std::ceil(advance));
  }
  if (m_cfg.liveSteps) computeLiveRow(live, false, predicted, costs);
  else computeRow(live, false, predicted, costs);
  m_expected = predicted + 0.5 * (double(m_pos) - predicted);
  m_recent += m_recentAlpha * (m_local - m_recent);
  for (std::size_t j = m_prevLo; j <= m_prevHi; ++j) m_prevD[j] = kInf;
  std::swap(m_prevD, m_curD);
  std::swap(m_prevL, m_curL);
  m_prevLo = m_lo;
  m_prevHi = m_hi;
  return m_pos;
}

}  // namespace tracker
