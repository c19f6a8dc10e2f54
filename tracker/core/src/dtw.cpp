#include "tracker/dtw.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.hpp"
#include "tracker/features.hpp"

namespace tracker {
namespace {

// Averages pairs of rows and re-normalises to unit length.
std::vector<float> halve(const float* a, std::size_t n, int dims, std::size_t* outN) {
  const std::size_t h = (n + 1) / 2;
  std::vector<float> out(h * dims, 0.f);
  for (std::size_t i = 0; i < h; ++i) {
    float* o = &out[i * dims];
    const std::size_t i0 = 2 * i, i1 = std::min(2 * i + 1, n - 1);
    double norm = 0;
    for (int d = 0; d < dims; ++d) {
      o[d] = a[i0 * dims + d] + a[i1 * dims + d];
      norm += double(o[d]) * o[d];
    }
    const float k = norm > 0 ? static_cast<float>(1.0 / std::sqrt(norm)) : 0.f;
    for (int d = 0; d < dims; ++d) o[d] *= k;
  }
  *outN = h;
  return out;
}

}  // namespace

DtwPath bandedDtw(const float* a, std::size_t n, const float* b, std::size_t m, int dims,
                  const std::vector<int>& lo, const std::vector<int>& hi) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<std::size_t> offset(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) offset[i + 1] = offset[i] + static_cast<std::size_t>(hi[i] - lo[i] + 1);
  std::vector<std::uint8_t> dir(offset[n]);  // 0 diag, 1 from (i-1, j), 2 from (i, j-1)
  std::vector<double> prev(m, kInf), cur(m, kInf);
  for (std::size_t i = 0; i < n; ++i) {
    const float* ai = a + i * dims;
    for (int j = lo[i]; j <= hi[i]; ++j) {
      const double d = frameCost(ai, b + std::size_t(j) * dims, dims);
      double best = kInf;
      std::uint8_t how = 0;
      if (i == 0 && j == 0) {
        best = d;
      } else {
        const bool prevRowHas = i > 0 && j >= lo[i - 1] && j <= hi[i - 1];
        const bool prevRowHasDiag = i > 0 && j > 0 && j - 1 >= lo[i - 1] && j - 1 <= hi[i - 1];
        if (prevRowHasDiag && prev[j - 1] + 2 * d < best) { best = prev[j - 1] + 2 * d; how = 0; }
        if (prevRowHas && prev[j] + d < best) { best = prev[j] + d; how = 1; }
        if (j > lo[i] && cur[j - 1] + d < best) { best = cur[j - 1] + d; how = 2; }
      }
      cur[j] = best;
      dir[offset[i] + std::size_t(j - lo[i])] = how;
    }
    if (i > 0)
      for (int j = lo[i - 1]; j <= hi[i - 1]; ++j) prev[j] = kInf;
    std::swap(prev, cur);
  }
  DtwPath path;
  path.cellsVisited = offset[n];
  const double total = prev[m - 1];
  if (!std::isfinite(total)) throw duet::Error("DTW: the band does not connect the two ends");
  path.meanCost = total / double(n + m);
  int i = static_cast<int>(n) - 1, j = static_cast<int>(m) - 1;
  path.points.reserve(n + m);
  while (true) {
    path.points.emplace_back(i, j);
    if (i == 0 && j == 0) break;
    const std::uint8_t how = dir[offset[i] + std::size_t(j - lo[i])];
    if (how == 0) { --i; --j; }
    else if (how == 1) { --i; }
    else { --j; }
  }
  std::reverse(path.points.begin(), path.points.end());
  return path;
}

namespace {
DtwPath solve(const float* a, std::size_t n, const float* b, std::size_t m, int dims,
              const DtwConfig& cfg, int depth, const std::function<void(double)>& progress) {
  if (n <= cfg.fullBelow || m <= cfg.fullBelow || n < 4 || m < 4) {
    std::vector<int> lo(n, 0), hi(n, static_cast<int>(m) - 1);
    return bandedDtw(a, n, b, m, dims, lo, hi);
  }
  std::size_t hn = 0, hm = 0;
  const auto ha = halve(a, n, dims, &hn);
  const auto hb = halve(b, m, dims, &hm);
  const DtwPath coarse = solve(ha.data(), hn, hb.data(), hm, dims, cfg, depth + 1, progress);
  // Project the coarse path: each coarse cell covers a 2x2 block; widen by the radius.
  std::vector<int> lo(n, std::numeric_limits<int>::max()), hi(n, -1);
  for (const auto& [ci, cj] : coarse.points) {
    for (int di = 0; di < 2; ++di) {
      const int i = 2 * ci + di;
      if (i >= static_cast<int>(n)) continue;
      lo[i] = std::min(lo[i], 2 * cj);
      hi[i] = std::max(hi[i], 2 * cj + 1);
    }
  }
  const int r = cfg.radius;
  const int last = static_cast<int>(m) - 1;
  std::vector<int> wlo(n), whi(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t i0 = i >= std::size_t(r) ? i - r : 0;
    const std::size_t i1 = std::min(n - 1, i + r);
    // lo of row i - r and hi of row i + r give a band of radius r in both directions.
    wlo[i] = std::max(0, lo[i0] - r);
    whi[i] = std::min(last, hi[i1] + r);
  }
  wlo[0] = 0;
  whi[n - 1] = last;
  for (std::size_t i = 1; i < n; ++i) wlo[i] = std::max(wlo[i], wlo[i - 1]);
  for (std::size_t i = n - 1; i-- > 0;) whi[i] = std::min(whi[i], whi[i + 1]);
  for (std::size_t i = 0; i < n; ++i) whi[i] = std::max(whi[i], wlo[i]);
  DtwPath p = bandedDtw(a, n, b, m, dims, wlo, whi);
  if (progress) progress(1.0 / (1 << depth));
  return p;
}
}  // namespace

DtwPath multiscaleDtw(const float* a, std::size_t n, const float* b, std::size_t m, int dims,
                      const DtwConfig& cfg, const std::function<void(double)>& progress) {
  if (n == 0 || m == 0) throw duet::Error("DTW: empty sequence");
  return solve(a, n, b, m, dims, cfg, 0, progress);
}

std::vector<std::pair<double, double>> pathToPoints(const DtwPath& path, double hop, double centre) {
  std::vector<std::pair<double, double>> points{{0.0, 0.0}};
  std::size_t k = 0;
  while (k < path.points.size()) {
    const int i = path.points[k].first;
    double sum = 0;
    std::size_t count = 0;
    while (k < path.points.size() && path.points[k].first == i) {
      sum += path.points[k].second;
      ++count;
      ++k;
    }
    const double x = (i + 1) * hop - centre, y = (sum / double(count) + 1) * hop - centre;
    if (x > 0 && y > 0) points.emplace_back(x, y);
  }
  return points;
}

void appendLine(std::vector<std::pair<int, int>>& out, std::pair<int, int> from, std::pair<int, int> to) {
  const int di = to.first - from.first, dj = to.second - from.second, n = std::max(di, dj);
  for (int s = 0; s < n; ++s)
    out.emplace_back(from.first + static_cast<int>(std::lround(double(s) * di / n)),
                     from.second + static_cast<int>(std::lround(double(s) * dj / n)));
}

DtwPath straighten(const DtwPath& path, int minSteps) {
  const auto& p = path.points;
  if (minSteps <= 0 || p.size() < 2) return path;
  DtwPath out;
  out.meanCost = path.meanCost;
  out.cellsVisited = path.cellsVisited;
  out.points.reserve(p.size());
  std::size_t k = 0;
  while (k < p.size()) {
    std::size_t e = k;  // the longest stretch from k without a diagonal step
    while (e + 1 < p.size() && !(p[e + 1].first > p[e].first && p[e + 1].second > p[e].second)) ++e;
    const int di = p[e].first - p[k].first, dj = p[e].second - p[k].second;
    if (e - k >= static_cast<std::size_t>(minSteps) && di > 0 && dj > 0) {
      appendLine(out.points, p[k], p[e]);
    } else {
      for (std::size_t q = k; q < e; ++q) out.points.push_back(p[q]);
    }
    if (e == k) {
      out.points.push_back(p[k]);
      ++k;
    } else {
      k = e;  // p[e] starts the next stretch (or is the last point)
      if (k + 1 == p.size()) {
        out.points.push_back(p[k]);
        ++k;
      }
    }
  }
  return out;
}

}  // namespace tracker
