#include "tracker/estimator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tracker {

void fields(duet::config::Visitor& r, EstimatorConfig& c) {
  r.number("windowSeconds", c.windowSeconds, {0.3, 60}, "live audio the rough position estimator matches against the whole rehearsal");
  r.number("intervalSeconds", c.intervalSeconds, {0.1, 60}, "a new scan this often; each scan is spread over this much live time");
  r.integer("poolFrames", c.poolFrames, 1, 50, "20 ms frames per low-resolution (chroma) frame");
  r.integer("candidates", c.candidates, 1, 16, "candidates per scan");
  r.number("separationSeconds", c.separationSeconds, {0.1, 600}, "minimum distance between candidates");
}

void readConfig(duet::config::Reader& r, EstimatorConfig& c) {
  fields(r, c);
  r.finish();
}

namespace {
inline float dot26(const float* a, const float* b) noexcept { return dot(a, b, ChromaProjector::kDims); }
}  // namespace

RoughEstimator::RoughEstimator(const EstimatorConfig& cfg, const FeatureExtractor& fx, const float* rehearsal,
                               std::size_t frames, int dims, double hopSeconds)
    : m_cfg(cfg), m_proj(fx) {
  constexpr int K = ChromaProjector::kDims;
  const std::size_t pool = static_cast<std::size_t>(cfg.poolFrames);
  const std::size_t n = std::max<std::size_t>(1, frames / pool);
  m_refLow.assign(n * K, 0.f);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < pool && i * pool + k < frames; ++k)
      m_proj.accumulate(rehearsal + (i * pool + k) * dims, &m_refLow[i * K]);
    ChromaProjector::normalise(&m_refLow[i * K]);
  }
  m_lowSeconds = hopSeconds * double(pool);
  m_q = std::max<std::size_t>(4, static_cast<std::size_t>(std::lround(cfg.windowSeconds / m_lowSeconds)));
  m_rows = m_nextRows = m_q;
  m_liveRing.assign(m_q * K, 0.f);
  m_query.assign(m_q * K, 0.f);
  m_colD.assign((kBlock + 1) * m_q, 0.0);
  m_colL.assign((kBlock + 1) * m_q, 1.0);
  m_colS.assign((kBlock + 1) * m_q, 0);
  m_colCost.assign(kBlock * m_q, 0.0);
  m_endCost.assign(n, 1.0);
  m_cost.assign(m_q * n, 0.0);
  m_cacheLow.assign(m_q, std::numeric_limits<std::uint64_t>::max());
  m_rowSlot.assign(m_q, 0);
  m_rowCached.assign(m_q, 0);
  m_endStart.assign(n, 0);
  m_intervalFrames = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(cfg.intervalSeconds / hopSeconds)));
  m_colsPerFrame = std::max<std::size_t>(1, (n + m_intervalFrames - 1) / m_intervalFrames);
  m_result.reserve(static_cast<std::size_t>(cfg.candidates));
}

// Column j of a subsequence DTW, query (live) on the vertical axis, free start in rehearsal:
// D(0, j) = d; D(i, j) = min(D(i-1, j-1) + 2d, D(i-1, j) + d, D(i, j-1) + d); ties keep the
// order diagonal, vertical, horizontal. Each cell needs its left, lower and lower-left
// neighbours, so K neighbouring columns run as a wavefront: at step t, column c of the block
// computes row t - c. The K cells of a step are independent (the recursion is one long chain of
// dependent adds and selects per column; K of them interleave), and every cell sees the same
// operands as in a column-by-column scan, so the result is the same to the bit.
DUET_SIMD_CLONES void RoughEstimator::costColumn(std::size_t col, std::size_t c) noexcept {
  constexpr int K = ChromaProjector::kDims;
  const float* r = &m_refLow[col * K];
  double* d = colCost(c);
  for (std::size_t i = 0; i < m_rows; ++i) {
    double& cost = m_cost[m_rowSlot[i] * m_endCost.size() + col];
    if (!m_rowCached[i]) cost = std::clamp(1.0 - double(dot26(&m_query[i * K], r)), 0.0, 1.0);
    d[i] = cost;
  }
}

void RoughEstimator::finishColumn(std::size_t col, std::size_t slot) noexcept {
  m_endCost[col] = colD(slot)[m_rows - 1] / colL(slot)[m_rows - 1];
  m_endStart[col] = colS(slot)[m_rows - 1];
}

inline void RoughEstimator::cell(std::size_t i, std::size_t slot, double d) noexcept {
  // slot - 1 holds the previous column (the left neighbour), slot this one.
  const double* pD = colD(slot - 1);
  const double* pL = colL(slot - 1);
  const int* pS = colS(slot - 1);
  double* D = colD(slot);
  double* L = colL(slot);
  int* S = colS(slot);
  double Dv = pD[i - 1] + 2 * d, Lv = pL[i - 1] + 2;
  int Sv = pS[i - 1];
  const double v = D[i - 1] + d;
  const bool tv = v < Dv;
  Dv = tv ? v : Dv;
  Lv = tv ? L[i - 1] + 1 : Lv;
  Sv = tv ? S[i - 1] : Sv;
  const double hz = pD[i] + d;
  const bool th = hz < Dv;
  Dv = th ? hz : Dv;
  Lv = th ? pL[i] + 1 : Lv;
  Sv = th ? pS[i] : Sv;
  D[i] = Dv;
  L[i] = Lv;
  S[i] = Sv;
}

template <std::size_t KB>
void RoughEstimator::recurseBlock(std::size_t k) noexcept {
  // Columns m_col .. m_col + k - 1 in slots 1 .. k; slot 0 holds the column before them.
  if (KB != 1) k = KB;
  for (std::size_t c = 0; c < k; ++c) {
    colD(c + 1)[0] = colCost(c)[0];
    colL(c + 1)[0] = 1;
    colS(c + 1)[0] = static_cast<int>(m_col + c);
  }
  if (KB == 1) {
    for (std::size_t c = 0; c < k; ++c) {
      const double* d = colCost(c);
      for (std::size_t i = 1; i < m_rows; ++i) cell(i, c + 1, d[i]);
    }
  } else {
    // Ramp up (rows 1 .. KB-1 of the first columns), the steady part, ramp down.
    for (std::size_t t = 1; t < m_rows + KB - 1; ++t) {
      if (t >= KB && t < m_rows) {
        for (std::size_t c = 0; c < KB; ++c) cell(t - c, c + 1, colCost(c)[t - c]);
      } else {
        for (std::size_t c = 0; c < KB; ++c)
          if (t >= c + 1 && t - c < m_rows) cell(t - c, c + 1, colCost(c)[t - c]);
      }
    }
  }
  for (std::size_t c = 0; c < k; ++c) finishColumn(m_col + c, c + 1);
  // The block's last column is the next block's left neighbour.
  std::copy_n(colD(k), m_rows, colD(0));
  std::copy_n(colL(k), m_rows, colL(0));
  std::copy_n(colS(k), m_rows, colS(0));
}

DUET_SIMD_CLONES bool RoughEstimator::process(const float* live) noexcept {
  constexpr int K = ChromaProjector::kDims;
  ++m_frame;
  m_proj.accumulate(live, m_acc.data());
  if (++m_poolCount == static_cast<std::size_t>(m_cfg.poolFrames)) {
    ChromaProjector::normalise(m_acc.data());
    std::copy(m_acc.begin(), m_acc.end(), &m_liveRing[m_liveHead * K]);
    m_liveHead = (m_liveHead + 1) % m_q;
    m_liveCount = std::min(m_liveCount + 1, m_q);
    ++m_liveTotal;
    m_acc.fill(0.f);
    m_poolCount = 0;
  }
  ++m_framesSinceScan;
  if (!m_scanning && m_nextRows > 0 && m_liveCount >= m_nextRows && m_framesSinceScan >= m_intervalFrames) {
    // Snapshot the newest m_nextRows low frames of the live window, oldest first, and start a
    // scan.
    m_rows = m_nextRows;
    const std::size_t first = (m_liveHead + m_q - m_rows) % m_q;
    for (std::size_t i = 0; i < m_rows; ++i)
      std::copy_n(&m_liveRing[((first + i) % m_q) * K], K, &m_query[i * K]);
    // Rows this window shares with the last scan's have their local costs in the cache
    // (low frame L lives in slot L mod Q); the new rows are computed during this scan.
    for (std::size_t i = 0; i < m_rows; ++i) {
      const std::uint64_t low = m_liveTotal - m_rows + i;
      const std::size_t slot = static_cast<std::size_t>(low % m_q);
      m_rowSlot[i] = slot;
      m_rowCached[i] = m_cacheLow[slot] == low;
      m_cacheLow[slot] = low;
    }
    m_scanning = true;
    m_col = 0;
    m_framesSinceScan = 0;
    m_scanStartFrame = m_frame;
  }
  if (!m_scanning) return false;
  const std::size_t n = m_endCost.size();
  const std::size_t end = std::min(n, m_col + m_colsPerFrame);
  // Column 0 has no left neighbour: an infinite one leaves it the vertical steps only.
  if (m_col == 0) std::fill_n(colD(0), m_rows, std::numeric_limits<double>::infinity());
  while (m_col < end) {
    const std::size_t k = std::min<std::size_t>(kBlock, end - m_col);
    for (std::size_t c = 0; c < k; ++c) costColumn(m_col + c, c);
    if (k == kBlock) recurseBlock<kBlock>();
    else recurseBlock<1>(k);
    m_col += k;
  }
  if (m_col < n) return false;
  finishScan();
  m_scanning = false;
  return true;
}

void RoughEstimator::finishScan() noexcept {
  m_result.clear();
  const std::size_t n = m_endCost.size();
  const double pool = m_cfg.poolFrames;
  const auto sep = static_cast<std::size_t>(std::lround(m_cfg.separationSeconds / m_lowSeconds));
  // Greedy: take the lowest end cost, exclude its neighbourhood, repeat.
  for (int c = 0; c < m_cfg.candidates; ++c) {
    double best = 2.0;
    std::size_t at = n;
    for (std::size_t j = 0; j < n; ++j) {
      if (m_endCost[j] >= best) continue;
      bool near = false;
      for (const auto& r : m_result)
        if (std::abs(double(j) - r.rehearsalFrame / pool) < double(sep) && r.cost < 2) near = true;
      if (!near) {
        best = m_endCost[j];
        at = j;
      }
    }
    if (at == n) break;
    m_result.push_back(candidateAt(at));
  }
  // Extrapolate: the match ended at the scan's start; the scan took (m_frame - start) frames.
  m_elapsed = double(m_frame - m_scanStartFrame);
  for (auto& c : m_result) c.rehearsalFrame += m_elapsed * c.tempo;
}

Candidate RoughEstimator::candidateAt(std::size_t at) const noexcept {
  // Slope of the match: rehearsal span over live span (both in low frames), clamped.
  const double span = double(at) - m_endStart[at] + 1;
  Candidate cand;
  cand.cost = m_endCost[at];
  cand.tempo = std::clamp(span / double(m_rows), 0.33, 3.0);
  cand.rehearsalFrame = (double(at) + 1) * m_cfg.poolFrames;  // end of the low frame, full-resolution frames
  return cand;
}

void RoughEstimator::setQueryRows(std::size_t rows) noexcept {
  m_nextRows = rows == 0 ? 0 : std::clamp<std::size_t>(rows, 4, m_q);
}

Candidate RoughEstimator::bestUpTo(double rehearsalFrame) const noexcept {
  const std::size_t n = m_endCost.size();
  std::size_t at = n;
  double best = 2.0;
  for (std::size_t j = 0; j < n && (double(j) + 1) * m_cfg.poolFrames <= rehearsalFrame; ++j)
    if (m_endCost[j] < best) {
      best = m_endCost[j];
      at = j;
    }
  if (at == n) return Candidate{0, 2.0, 1.0};
  Candidate c = candidateAt(at);
  c.rehearsalFrame += m_elapsed * c.tempo;
  return c;
}

}  // namespace tracker
