#pragma once
// A piecewise-linear, non-decreasing map x -> y (e.g. rehearsal seconds -> reference seconds),
// built from sorted points; evaluates and inverts in O(log n). Outside the points it extends
// with the slope of the nearest segment (slope 1 if there is a single point).
#include <utility>
#include <vector>

namespace duet {

class MonotoneMap {
 public:
  MonotoneMap() = default;
  // Points must be sorted by x; y is made non-decreasing (running maximum). Duplicate x merge.
  explicit MonotoneMap(std::vector<std::pair<double, double>> points);
  double operator()(double x) const;
  double inverse(double y) const;
  double slopeAt(double x) const;
  bool empty() const { return m_x.empty(); }
  const std::vector<double>& xs() const { return m_x; }
  const std::vector<double>& ys() const { return m_y; }

 private:
  static double eval(const std::vector<double>& a, const std::vector<double>& b, double v);
  std::vector<double> m_x, m_y;
};

}  // namespace duet
