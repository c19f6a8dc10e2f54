#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "plot/plot.hpp"

TEST(Plot, WritesAValidPngOfTheRequestedSize) {
  const auto path = std::filesystem::temp_directory_path() / "duet-plot-test.png";
  plot::Figure fig(320, 240, "Test 1/2: ok");
  std::vector<double> x{0, 1, 2, 3}, y{0, 1, 4, 9};
  fig.panel("x (s)", "y").line(x, y, plot::kBlue, "square").vline(1.5).hline(2);
  fig.panel("x", "nan gaps").points({0, 1, 2}, {1, std::nan(""), 3}, plot::kRed);
  fig.save(path);
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(b.size(), 100u);
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  EXPECT_TRUE(std::equal(sig, sig + 8, b.begin()));
  auto be32 = [&](std::size_t o) { return (b[o] << 24) | (b[o + 1] << 16) | (b[o + 2] << 8) | b[o + 3]; };
  EXPECT_EQ(be32(16), 320);  // IHDR width
  EXPECT_EQ(be32(20), 240);  // IHDR height
  EXPECT_THROW(fig.save("/nonexistent/dir/x.png"), std::runtime_error);
}
