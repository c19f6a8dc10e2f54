#include "common/monotone_map.hpp"

#include <algorithm>

namespace duet {

MonotoneMap::MonotoneMap(std::vector<std::pair<double, double>> pts) {
  for (const auto& [x, y] : pts) {
    if (!m_x.empty() && x <= m_x.back()) {
      m_y.back() = std::max(m_y.back(), y);
      continue;
    }
    m_x.push_back(x);
    m_y.push_back(m_y.empty() ? y : std::max(m_y.back(), y));
  }
}

double MonotoneMap::eval(const std::vector<double>& a, const std::vector<double>& b, double v) {
  if (a.empty()) return v;
  if (a.size() == 1) return b[0] + (v - a[0]);
  std::size_t i = std::upper_bound(a.begin(), a.end(), v) - a.begin();
  i = std::clamp<std::size_t>(i, 1, a.size() - 1);
  const double da = a[i] - a[i - 1];
  const double t = da > 0 ? (v - a[i - 1]) / da : 0.0;
  return b[i - 1] + t * (b[i] - b[i - 1]);
}

double MonotoneMap::operator()(double x) const { return eval(m_x, m_y, x); }

double MonotoneMap::inverse(double y) const {
  // y may have flat runs; the first x reaching y is returned (upper_bound on a flat run lands
  // after it, so interpolate within the segment that crosses y).
  if (m_y.size() < 2) return eval(m_y, m_x, y);
  std::size_t i = std::lower_bound(m_y.begin(), m_y.end(), y) - m_y.begin();
  i = std::clamp<std::size_t>(i, 1, m_y.size() - 1);
  const double dy = m_y[i] - m_y[i - 1];
  const double t = dy > 0 ? (y - m_y[i - 1]) / dy : 1.0;
  return m_x[i - 1] + t * (m_x[i] - m_x[i - 1]);
}

double MonotoneMap::slopeAt(double x) const {
  if (m_x.size() < 2) return 1.0;
  std::size_t i = std::upper_bound(m_x.begin(), m_x.end(), x) - m_x.begin();
  i = std::clamp<std::size_t>(i, 1, m_x.size() - 1);
  return (m_y[i] - m_y[i - 1]) / (m_x[i] - m_x[i - 1]);
}

}  // namespace duet
