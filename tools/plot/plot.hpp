#pragma once
// Small line/point plots, for results people would rather see than read: alignment paths,
// tracking error over time, latency and tempo. Drawn with Cairo (anti-aliased, DejaVu Sans:
// lower case and Unicode labels), written as PNG with an SVG twin beside it (vector, for print),
// or as SVG alone. Panels are stacked vertically. With a fixed y range, values outside it are
// drawn as triangles on the panel's edge and the legend says how many were clipped.
//
// Example:
//   plot::Figure fig(1000, 600, "Tracking");
//   auto& p = fig.panel("live time (s)", "reference (s)");
//   p.line(xs, ys, plot::kBlue, "estimate");
//   fig.save("tracking.png");
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace plot {

using Color = std::array<std::uint8_t, 3>;
inline constexpr Color kBlack{0, 0, 0}, kBlue{31, 119, 180}, kOrange{255, 127, 14}, kGreen{44, 160, 44},
    kRed{214, 39, 40}, kGray{150, 150, 150}, kLightGray{225, 225, 225};

struct Series {
  std::vector<double> x, y;
  Color color = kBlue;
  bool points = false;  // false: a polyline
  std::string label;
  double width = 1.6;   // line width or point diameter, pixels
};

class Panel {
 public:
  Panel(std::string xLabel, std::string yLabel) : m_xLabel(std::move(xLabel)), m_yLabel(std::move(yLabel)) {}
  // Series are drawn in order: a wide line drawn first stays visible under a thin one.
  Panel& line(std::vector<double> x, std::vector<double> y, Color c, std::string label = {}, double width = 1.6);
  Panel& points(std::vector<double> x, std::vector<double> y, Color c, std::string label = {}, double diameter = 3.5);
  Panel& vline(double x, Color c = kLightGray) { m_vlines.push_back({x, c}); return *this; }
  Panel& hline(double y, Color c = kLightGray) { m_hlines.push_back({y, c}); return *this; }
  Panel& yRange(double lo, double hi) { m_yLo = lo; m_yHi = hi; m_fixedY = true; return *this; }

 private:
  friend class Figure;
  std::string m_xLabel, m_yLabel;
  std::vector<Series> m_series;
  std::vector<std::pair<double, Color>> m_vlines, m_hlines;
  bool m_fixedY = false;
  double m_yLo = 0, m_yHi = 1;
};

class Figure {
 public:
  Figure(int width, int height, std::string title);
  // The reference stays valid until the next panel() call.
  Panel& panel(std::string xLabel, std::string yLabel);
  // By the extension: ".svg" writes SVG; anything else PNG plus its ".svg" twin beside it.
  // Throws std::runtime_error naming the file if it cannot be written.
  void save(const std::filesystem::path& path);
  // How many values the last save() drew clipped at a panel's edge, per panel.
  const std::vector<std::size_t>& clipped() const { return m_clipped; }

 private:
  int m_w, m_h;
  std::string m_title;
  std::vector<Panel> m_panels;
  std::vector<std::size_t> m_clipped;
  void draw(void* cairoContext);
};

// RGB8 images as PNG (rows top to bottom). Throw std::runtime_error naming the file.
void writeRgbPng(const std::filesystem::path& path, int w, int h, const std::uint8_t* rgb);
std::vector<std::uint8_t> readRgbPng(const std::filesystem::path& path, int* w, int* h);

}  // namespace plot
