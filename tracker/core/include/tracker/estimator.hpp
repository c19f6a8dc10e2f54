#pragma once
// Rough position estimator (the any-time tracker's second stage): where in the whole rehearsal
// could the last `windowSeconds` of live audio be? Low-resolution chroma features (100 ms) of
// the live window are matched against every rehearsal position by subsequence DTW; the best
// local minima of the end cost are the candidates, each with a cost and the tempo of its match.
//
// The scan is any-time: a new one starts every `intervalSeconds` with a snapshot of the live
// window, and each live frame advances it by a slice of rehearsal columns, so per-frame compute
// stays bounded and the result is the same whatever the machine's speed (deterministic).
// Candidates are extrapolated to the live frame at which the scan finished.
//
// Example: a 10-minute rehearsal is 6000 low-resolution frames; a 6 s window is 60 rows; a scan
// over 50 frames runs the recursion on 6000 * 60 / 50 = 7200 cells per 20 ms frame. Consecutive
// windows share all but their newest intervalSeconds, so only those rows' local costs (26
// dimensions each) are computed: 6000 * 10 / 50 = 1200 a frame. The cache holds Q rows of
// local costs: 60 * 6000 doubles (2.9 MB) for this example.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/config.hpp"
#include "tracker/features.hpp"

namespace tracker {

struct EstimatorConfig {
  double windowSeconds = 4.0;    // live audio matched against the rehearsal
  double intervalSeconds = 0.5;  // a new scan this often (and each scan takes this long)
  int poolFrames = 5;            // full frames per low-resolution frame (100 ms)
  int candidates = 3;            // best local minima reported
  double separationSeconds = 3.0;  // minimum distance between candidates
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, EstimatorConfig& c);
void readConfig(duet::config::Reader& r, EstimatorConfig& c);

struct Candidate {
  double rehearsalFrame = 0;  // full-resolution frame, extrapolated to the current live frame
  double cost = 1;            // mean local cost of the match
  double tempo = 1;           // rehearsal frames per live frame over the match
};

// Not thread-safe; process() is realtime-safe.
class RoughEstimator {
 public:
  RoughEstimator(const EstimatorConfig& cfg, const FeatureExtractor& fx, const float* rehearsal,
                 std::size_t frames, int dims, double hopSeconds);
  // One live frame (full features). Returns true when a scan has just finished: candidates()
  // then holds its result.
  bool process(const float* live) noexcept;
  const std::vector<Candidate>& candidates() const { return m_result; }
  // The best match of the scan that has just finished whose end lies at or before
  // `rehearsalFrame` (full-resolution, before extrapolation), extrapolated as candidates() are;
  // cost 2 if none. Valid only right after process() returned true.
  Candidate bestUpTo(double rehearsalFrame) const noexcept;
  // The newest low-resolution frames the next scans match (at least 4, at most the window's
  // windowSeconds); 0: no new scan starts (a running one finishes). The whole window by default.
  // Realtime-safe.
  void setQueryRows(std::size_t rows) noexcept;
  double lowSeconds() const { return m_lowSeconds; }  // one low-resolution frame
  std::size_t lowFrames() const { return m_liveTotal; }  // low frames completed so far

 private:
  static constexpr std::size_t kBlock = 4;  // columns of the recursion run as one wavefront
  void costColumn(std::size_t col, std::size_t c) noexcept;
  void finishColumn(std::size_t col, std::size_t slot) noexcept;
  void cell(std::size_t i, std::size_t slot, double d) noexcept;
  template <std::size_t KB>
  void recurseBlock(std::size_t k = KB) noexcept;
  double* colD(std::size_t slot) noexcept { return &m_colD[slot * m_q]; }
  double* colL(std::size_t slot) noexcept { return &m_colL[slot * m_q]; }
  int* colS(std::size_t slot) noexcept { return &m_colS[slot * m_q]; }
  double* colCost(std::size_t c) noexcept { return &m_colCost[c * m_q]; }
  void finishScan() noexcept;
  Candidate candidateAt(std::size_t lowFrame) const noexcept;  // not extrapolated
  EstimatorConfig m_cfg;
  ChromaProjector m_proj;
  double m_lowSeconds = 0.1;
  std::size_t m_poolCount = 0;
  std::array<float, ChromaProjector::kDims> m_acc{};
  std::vector<float> m_refLow;            // rehearsal, low resolution
  std::vector<float> m_liveRing;          // last Q low frames (ring)
  std::size_t m_liveHead = 0, m_liveCount = 0, m_q;  // m_q: the window's low frames (capacity)
  std::size_t m_rows = 0, m_nextRows = 0;  // query rows of the running scan, of the next ones
  // Scan state
  bool m_scanning = false;
  std::vector<float> m_query;             // Q x kDims snapshot
  std::size_t m_col = 0, m_colsPerFrame = 1;
  // The recursion's columns: slot 0 the last finished column, slots 1 .. kBlock the block being
  // computed (D, L = accumulated step weight, S = start column of the path), and the block's
  // local costs.
  std::vector<double> m_colD, m_colL, m_colCost;
  std::vector<int> m_colS;
  std::vector<double> m_endCost;          // per column: normalised end cost
  // Local costs of the live low frames against every column, Q rows (ring by low frame): a scan
  // shares all but the newest intervalSeconds of its window with the last one.
  std::vector<double> m_cost;
  std::vector<std::uint64_t> m_cacheLow;  // per ring slot: the low frame whose costs it holds
  std::vector<std::size_t> m_rowSlot;     // per query row of this scan: its ring slot
  std::vector<unsigned char> m_rowCached; // ... and whether its costs are there already
  std::uint64_t m_liveTotal = 0;          // low frames completed
  std::vector<int> m_endStart;
  std::size_t m_framesSinceScan = 0, m_scanStartFrame = 0, m_frame = 0;
  std::size_t m_intervalFrames;
  std::vector<Candidate> m_result;
  double m_elapsed = 0;  // live frames the last scan took
};

}  // namespace tracker
