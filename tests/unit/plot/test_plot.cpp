// plot: Cairo figures as PNG with an SVG twin. A golden image (tests/data/golden/plot-480x320.png,
// made by this test with DUET_REGENERATE_GOLDEN=1 and looked at before committing), and checks
// that name what a reader relies on: the clipped values on the edge, the truth under the estimate,
// real glyphs for lower case and Unicode.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "image_compare.hpp"
#include "plot/plot.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;

namespace {
const fs::path kGolden = DUET_TEST_DATA "/golden";

plot::Figure sample() {
  plot::Figure fig(480, 320, "Tracking: lower case; Ünïcode ±");
  std::vector<double> x, y, e;
  for (int i = 0; i <= 100; ++i) {
    x.push_back(i * 0.1);
    y.push_back(i * 0.1);
  }
  auto& p = fig.panel("live time (s)", "reference (s)");
  p.line(x, y, {170, 210, 170}, "truth", 7.0).line(x, y, plot::kBlue, "tracker", 1.4);
  auto& q = fig.panel("live time (s)", "lag (ms; > 0: late)");
  q.hline(0, plot::kGray).yRange(-100, 100).points({1, 2, 3, 4, 5, 6}, {10, -20, 400, 30, -900, std::nan("")}, plot::kRed, "lag");
  return fig;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::size_t count(const std::vector<std::uint8_t>& rgb, plot::Color c, int tolerance) {
  std::size_t n = 0;
  for (std::size_t i = 0; i + 2 < rgb.size(); i += 3)
    n += std::abs(rgb[i] - c[0]) <= tolerance && std::abs(rgb[i + 1] - c[1]) <= tolerance && std::abs(rgb[i + 2] - c[2]) <= tolerance;
  return n;
}
}  // namespace

TEST(Plot, WritesThePngOfTheRequestedSizeWithItsSvgTwin) {
  duet::test::TempDir tmp("duet-plot");
  auto fig = sample();
  fig.save(tmp.path / "fig.png");
  int w = 0, h = 0;
  const auto rgb = plot::readRgbPng(tmp.path / "fig.png", &w, &h);
  EXPECT_EQ(w, 480);
  EXPECT_EQ(h, 320);
  const std::string svg = slurp(tmp.path / "fig.svg");
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("width=\"480pt\""), std::string::npos) << svg.substr(0, 300);
  // Text is set in real glyphs: one per distinct character (lower case, Ü, ï, ±, ;) at least.
  const std::regex glyph("id=\"glyph[0-9]+-[0-9]+\"");
  const auto glyphs = std::distance(std::sregex_iterator(svg.begin(), svg.end(), glyph), std::sregex_iterator());
  EXPECT_GE(glyphs, 30);
  // An .svg path writes only the SVG.
  fig.save(tmp.path / "only.svg");
  EXPECT_TRUE(fs::exists(tmp.path / "only.svg"));
  EXPECT_FALSE(fs::exists(tmp.path / "only.png"));
  EXPECT_THROW(fig.save("/nonexistent/dir/x.png"), std::runtime_error);
}

TEST(Plot, ValuesBeyondAFixedRangeAreMarkedOnTheEdgeAndCountedInTheLegend) {
  duet::test::TempDir tmp("duet-plot-clip");
  auto fig = sample();
  fig.save(tmp.path / "fig.png");
  ASSERT_EQ(fig.clipped().size(), 2u);
  EXPECT_EQ(fig.clipped()[0], 0u);
  EXPECT_EQ(fig.clipped()[1], 2u);  // 400 above, -900 below; the NaN is a gap
  int w = 0, h = 0;
  const auto rgb = plot::readRgbPng(tmp.path / "fig.png", &w, &h);
  // The red markers: in the second panel, at its top and its bottom edge rows.
  auto redIn = [&](int y0, int y1) {
    std::size_t n = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < w; ++x) {
        const auto* p = &rgb[(static_cast<std::size_t>(y) * w + x) * 3];
        n += p[0] > 180 && p[1] < 90 && p[2] < 90;
      }
    return n;
  };
  const int secondTop = 40 + (320 - 40 - 2 * 62) / 2 + 62;
  EXPECT_GT(redIn(secondTop - 8, secondTop), 10u) << "a marker above the top edge";
  EXPECT_GT(redIn(320 - 62, 320 - 62 + 8), 10u) << "a marker below the bottom edge";
  const std::string svg = slurp(tmp.path / "fig.svg");
  EXPECT_NE(svg.find("glyph"), std::string::npos);
}

TEST(Plot, AWideTruthStaysVisibleUnderAThinEstimateOnTheSamePoints) {
  duet::test::TempDir tmp("duet-plot-truth");
  auto fig = sample();
  fig.save(tmp.path / "fig.png");
  int w = 0, h = 0;
  const auto rgb = plot::readRgbPng(tmp.path / "fig.png", &w, &h);
  EXPECT_GT(count(rgb, {170, 210, 170}, 6), 1000u) << "the truth's pale green shows either side of the estimate";
  EXPECT_GT(count(rgb, plot::kBlue, 30), 150u) << "the estimate is drawn on top";
}

TEST(Plot, GoldenImage) {
  duet::test::TempDir tmp("duet-plot-golden");
  auto fig = sample();
  const fs::path golden = kGolden / "plot-480x320.png";
  if (std::getenv("DUET_REGENERATE_GOLDEN")) {
    fig.save(tmp.path / "g.png");
    fs::copy_file(tmp.path / "g.png", golden, fs::copy_options::overwrite_existing);
    GTEST_SKIP() << "regenerated " << golden;
  }
  fig.save(tmp.path / "fig.png");
  int w = 0, h = 0, gw = 0, gh = 0;
  const auto a = plot::readRgbPng(tmp.path / "fig.png", &w, &h);
  const auto b = plot::readRgbPng(golden, &gw, &gh);
  ASSERT_EQ(w, gw);
  ASSERT_EQ(h, gh);
  const auto [mean, share] = duet::test::compareRgb(a, b, 48);
  // The same Cairo and DejaVu give the same pixels; a little slack for another version's hinting.
  EXPECT_LT(mean, 0.5) << "mean difference per channel";
  EXPECT_LT(share, 0.002) << "share of pixels off by more than 48";
}
