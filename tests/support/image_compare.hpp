#pragma once
// RGB8 images of the same size compared for golden-image tests: the mean absolute difference
// per channel (0..255) and the share of pixels whose worst channel is off by more than
// `threshold`.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <utility>
#include <vector>

namespace duet::test {
inline std::pair<double, double> compareRgb(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b,
                                            int threshold) {
  double sum = 0;
  std::size_t off = 0;
  for (std::size_t i = 0; i + 2 < a.size() && i + 2 < b.size(); i += 3) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int d = std::abs(int(a[i + c]) - int(b[i + c]));
      sum += d;
      worst = std::max(worst, d);
    }
    off += worst > threshold;
  }
  return {sum / double(a.size()), double(off) / double(a.size() / 3)};
}
}  // namespace duet::test
