#pragma once
// Offline dynamic time warping between two feature sequences (rows of unit vectors, cost
// 1 - dot), in memory linear in the sequence length: multiscale DTW (after Salvador & Chan's
// FastDTW and Müller's MsDTW). The sequences are halved until short, aligned in full there, and
// each finer level is solved only in a band of `radius` frames around the coarser path.
//
// Step pattern: symmetric (diagonal weight 2, horizontal and vertical 1), so the cumulative cost
// divided by (i + j + 2) is the mean local cost along the path.
//
// Example: two 30 000-frame sequences (10 minutes at 20 ms) with radius 16 fill about
// 30 000 * 70 cells per level, ~2 MB of direction bytes, instead of 900 M cells.
#include <cstddef>
#include <functional>
#include <utility>
#include <vector>

namespace tracker {

struct DtwConfig {
  int radius = 16;            // band half-width at each level, frames
  std::size_t fullBelow = 400;  // align in full when both sequences are at most this long
};

struct DtwPath {
  std::vector<std::pair<int, int>> points;  // (i, j) from (0, 0) to (n-1, m-1), monotone
  double meanCost = 0.0;
  std::size_t cellsVisited = 0;  // at the finest level, for memory reports
};

// a: n x dims, b: m x dims, row-major. `progress` (optional) gets 0..1.
DtwPath multiscaleDtw(const float* a, std::size_t n, const float* b, std::size_t m, int dims,
                      const DtwConfig& cfg = {},
                      const std::function<void(double)>& progress = {});

// The path as a map of times: one point per row of `a`, at the mean column it is paired with,
// starting at (0, 0). Both in seconds of frame ends ((index + 1) * hop) less `centreSeconds`:
// a path pairs what two frames hold, and that is centred half a window before a frame's stamp.
// Where the two sides' tempi differ by a factor s, frame ends would put the map (1 - s) x that
// half window off; centres put it right. Points before 0 on either side are left out.
std::vector<std::pair<double, double>> pathToPoints(const DtwPath& path, double hopSeconds, double centreSeconds);

// The path with every stretch of at least minSteps steps without a diagonal one, that still
// moves both ways (a staircase: one side lingers, then the other catches up), replaced by the
// straight line from its start to its end. Within a held note, a rest or silence DTW's choice
// of where to turn is arbitrary (every pairing there costs the same), and the music's steady
// time between the anchors on either side is the better guess. minSteps <= 0: the path as is.
DtwPath straighten(const DtwPath& path, int minSteps);

// The straight line from `from` to `to` (both coordinates not decreasing) as unit steps:
// max(di, dj) points from `from` on, `to` itself not included.
void appendLine(std::vector<std::pair<int, int>>& out, std::pair<int, int> from, std::pair<int, int> to);

// Banded DTW over per-row column ranges [lo[i], hi[i]] (inclusive, non-decreasing, lo[0] = 0,
// hi[n-1] = m-1). Exposed for tests.
DtwPath bandedDtw(const float* a, std::size_t n, const float* b, std::size_t m, int dims,
                  const std::vector<int>& lo, const std::vector<int>& hi);

}  // namespace tracker
