#pragma once
// Online DTW that follows a live feature stream against a fixed rehearsal feature sequence
// (after Dixon 2005, "Live tracking of musical performances using on-line time warping", and
// Arzt & Widmer 2010). Each live frame adds one row of the cost matrix, computed only over a
// window of rehearsal frames around the current position [pos - back, pos + ahead]; cells
// outside the window are unreachable. Two step patterns:
//  - live steps (default): one cell per live frame; from (t-1, j-k) to (t, j) for k = 0 ..
//    maxRun + 1, each adding the local cost d(t, j) and a penalty for k outside the steps that
//    match the tempo. Every cell of a row has summed exactly t local costs, so the position is
//    argmin_j D(t, j), with no length normalisation and no bias toward any step.
//  - symmetric (Dixon's): diagonal weight 2, horizontal and vertical 1; the position is
//    argmin_j D / L (L = accumulated step weight). A path may take at most `maxRun` horizontal
//    steps within one live frame. Its normalisation favours vertical steps (stalls) whenever
//    local costs run above the path's mean; kept for comparison (`liveSteps` false).
// Either way the position cannot run away faster than (maxRun + 1) times the rehearsal's tempo
// when the audio says nothing (noise, a held chord).
//
// Each tracker also keeps a recent cost: an exponential average (time constant
// recentSeconds) of the local cost at its position. Unlike D / L, it forgets the past, so
// trackers started at different times can be compared by the decision maker.
//
// Example: hop 20 ms, back 0.2 s and ahead 5 s: each live frame evaluates 261 cells of 199-dim
// dot products (~52 k multiply-adds, a few microseconds).
#include <cstddef>
#include <utility>
#include <vector>

#include "common/config.hpp"

namespace tracker {

struct OdtwConfig {
  double backSeconds = 0.2;    // window behind the current position
  double aheadSeconds = 5.0;   // window ahead of the current position
  int maxRun = 2;              // extra rehearsal frames per live frame (slope <= maxRun + 1)
  double recentSeconds = 2.0;  // time constant of the recent cost
  // Ties are broken toward the tempo's prediction: a cell's score is D / L plus
  // tempoPull * |j - predicted| in seconds. Where the audio is ambiguous (a held chord, a rest)
  // the position then moves at the tempo instead of drifting.
  double tempoPull = 0.0;
  // Step pattern. "symmetric": the classic one above. "live": one cell per live frame; the path
  // moves 0 .. maxRun + 1 rehearsal frames per live frame and every cell of a row has summed
  // exactly one local cost per live frame, so cells compare by D alone. The symmetric pattern's
  // D / L gives a vertical step (the rehearsal standing still) half the weight of a diagonal,
  // which favours a stalled path whenever local costs run above the path's mean (a fast take,
  // another piano); the live pattern has no such bias.
  bool liveSteps = true;
  double stallPenalty = 0.05;  // added for a step of 0 rehearsal frames ("live" only)
  double skipPenalty = 0.05;   // added per extra rehearsal frame beyond 1 ("live" only)
  // Steps free of penalty follow the tempo (`advance` in step()): only 1 within tempoBand of
  // 1x; 0 and 1 below (a slow take), 1 and 2 above (a fast one). Per-step penalties alone
  // cannot favour a fractional slope (a mix of steps costs their average), so without this
  // the path is pulled toward slope 1 and a 0.7x take runs ahead.
  double tempoBand = 0.1;
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, OdtwConfig& c);
void readConfig(duet::config::Reader& r, OdtwConfig& c);

// Not thread-safe. start() and step() are realtime-safe (all buffers sized in the constructor).
class OnlineDtw {
 public:
  // `rehearsal` must outlive this object: n x dims row-major unit vectors.
  OnlineDtw(const OdtwConfig& cfg, const float* rehearsal, std::size_t frames, int dims,
            double hopSeconds);

  // Starts a new alignment at rehearsal frame `j0` with this live frame; `priorCost` seeds the
  // recent cost (e.g. the estimator's match cost). With `spread` (live steps only) the path may
  // begin anywhere within that many frames of j0, either side: the place a rough estimate names
  // is uncertain by its resolution and its extrapolation, and a path begun ahead of the music
  // can only wait for it (stalls, each penalised), while one begun behind catches up.
  void start(const float* live, std::size_t j0, double priorCost = 0.5, std::size_t spread = 0) noexcept;
  // Adds one live frame; returns the new position (rehearsal frame index). `advance` is the
  // expected move in rehearsal frames since the last frame (the tempo).
  std::size_t step(const float* live, double advance = 1.0) noexcept;
  // The same, with this frame's local costs already computed: costs[j] = frameCost(live, row j)
  // for every j in nextWindow() (trackers whose windows overlap share one computation).
  std::size_t step(const float* live, double advance, const float* costs) noexcept;
  // The rehearsal frames whose local costs the next step() reads: [first, second].
  std::pair<std::size_t, std::size_t> nextWindow() const noexcept;
  void stop() noexcept { m_started = false; }

  bool started() const { return m_started; }
  std::size_t position() const { return m_pos; }
  double recentCost() const { return m_recent; }
  double localCost() const { return m_local; }         // cost of this frame at the position

 private:
  static constexpr int kMaxStep = 101;  // maxRun + 1 at the config's upper bound
  std::pair<std::size_t, std::size_t> window() const noexcept;  // the next row's [lo, hi]
  void computeRow(const float* live, bool first, double predicted, const float* costs) noexcept;
  void computeLiveRow(const float* live, bool first, double predicted, const float* costs) noexcept;
  OdtwConfig m_cfg;
  const float* m_ref;
  std::size_t m_n;
  int m_dims;
  double m_hop;
  double m_expected = 0;  // predicted position, fractional
  std::size_t m_back, m_ahead;
  double m_recentAlpha;
  std::vector<double> m_prevD, m_curD, m_prevL, m_curL;
  std::vector<int> m_curRun;  // horizontal steps taken in this row to reach the cell
  std::size_t m_prevLo = 0, m_prevHi = 0, m_lo = 0, m_hi = 0;
  std::size_t m_reachLo = 0, m_reachHi = 0;  // live steps: the last row's cells with finite D
  std::size_t m_pos = 0;
  std::size_t m_startHi = 0;  // the last start's latest first cell (start())
  int m_freeLo = 1, m_freeHi = 1;  // step sizes without penalty
  double m_recent = 0.5, m_local = 1.0;
  bool m_started = false;
  bool m_everStarted = false;
};

}  // namespace tracker
