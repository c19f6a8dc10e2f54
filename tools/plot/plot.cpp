#include "plot.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace plot {
namespace {

const std::map<char, const char*>& font() {
  static const std::map<char, const char*> kFont = {
#include "font5x7.inc"
  };
  return kFont;
}

class Canvas {
 public:
  Canvas(int w, int h) : m_w(w), m_h(h), m_px(static_cast<std::size_t>(w) * h * 3, 255) {}
  void set(int x, int y, Color c) {
    if (x < 0 || y < 0 || x >= m_w || y >= m_h) return;
    auto* p = &m_px[(static_cast<std::size_t>(y) * m_w + x) * 3];
    p[0] = c[0];
    p[1] = c[1];
    p[2] = c[2];
  }
  void rect(int x0, int y0, int x1, int y1, Color c) {
    for (int x = x0; x <= x1; ++x) { set(x, y0, c); set(x, y1, c); }
    for (int y = y0; y <= y1; ++y) { set(x0, y, c); set(x1, y, c); }
  }
  void line(double x0, double y0, double x1, double y1, Color c, int thick) {
    const double len = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
    const int steps = std::max(1, static_cast<int>(std::ceil(len)));
    for (int i = 0; i <= steps; ++i) {
      const double t = double(i) / steps;
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0)));
      const int y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      for (int dx = 0; dx < thick; ++dx)
        for (int dy = 0; dy < thick; ++dy) set(x + dx - thick / 2, y + dy - thick / 2, c);
    }
  }
  // Text at scale `s` (pixels per font dot); returns the width drawn.
  int text(int x, int y, const std::string& s, Color c, int scale = 2, bool vertical = false) {
    int pos = 0;
    for (char ch : s) {
      const char u = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      auto it = font().find(u);
      if (it != font().end())
        for (int r = 0; r < 7; ++r)
          for (int col = 0; col < 5; ++col)
            if (it->second[r * 5 + col] == '#')
              for (int a = 0; a < scale; ++a)
                for (int b = 0; b < scale; ++b) {
                  if (vertical) set(x + r * scale + a, y - (pos + col * scale + b), c);
                  else set(x + pos + col * scale + a, y + r * scale + b, c);
                }
      pos += 6 * scale;
    }
    return pos;
  }
  static int textWidth(const std::string& s, int scale = 2) { return static_cast<int>(s.size()) * 6 * scale; }
  void save(const std::filesystem::path& path) const { writeRgbPng(path, m_w, m_h, m_px.data()); }

 private:
  int m_w, m_h;
  std::vector<std::uint8_t> m_px;
};

// "Nice" tick step: 1, 2 or 5 times a power of ten, about `target` ticks over the range.
double niceStep(double range, int target) {
  const double raw = range / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * mag) return m * mag;
  return 10 * mag;
}

std::string fmt(double v, double step) {
  char buf[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step)));
  std::snprintf(buf, sizeof buf, "%.*f", decimals, std::abs(v) < step * 1e-6 ? 0.0 : v);
  return buf;
}

}  // namespace

Panel& Panel::line(std::vector<double> x, std::vector<double> y, Color c, std::string label) {
  m_series.push_back({std::move(x), std::move(y), c, false, std::move(label)});
  return *this;
}
Panel& Panel::points(std::vector<double> x, std::vector<double> y, Color c, std::string label) {
  m_series.push_back({std::move(x), std::move(y), c, true, std::move(label)});
  return *this;
}

Figure::Figure(int width, int height, std::string title) : m_w(width), m_h(height), m_title(std::move(title)) {}

Panel& Figure::panel(std::string xLabel, std::string yLabel) {
  m_panels.emplace_back(std::move(xLabel), std::move(yLabel));
  return m_panels.back();
}

void writeRgbPng(const std::filesystem::path& path, int w, int h, const std::uint8_t* rgb) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error(path.string() + ": cannot write PNG");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    throw std::runtime_error(path.string() + ": PNG encoding failed");
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < h; ++y) png_write_row(png, const_cast<png_bytep>(rgb + static_cast<std::size_t>(y) * w * 3));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

std::vector<std::uint8_t> readRgbPng(const std::filesystem::path& path, int* w, int* h) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error(path.string() + ": cannot open PNG");
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  std::vector<std::uint8_t> px;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    std::fclose(f);
    throw std::runtime_error(path.string() + ": not a readable PNG");
  }
  png_init_io(png, f);
  png_read_info(png, info);
  png_set_strip_16(png);
  png_set_strip_alpha(png);
  png_set_palette_to_rgb(png);
  png_set_gray_to_rgb(png);
  png_read_update_info(png, info);
  *w = static_cast<int>(png_get_image_width(png, info));
  *h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_rowbytes(png, info) != static_cast<std::size_t>(*w) * 3) {
    png_destroy_read_struct(&png, &info, nullptr);
    std::fclose(f);
    throw std::runtime_error(path.string() + ": unexpected PNG layout");
  }
  px.resize(static_cast<std::size_t>(*w) * *h * 3);
  for (int y = 0; y < *h; ++y) png_read_row(png, &px[static_cast<std::size_t>(y) * *w * 3], nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  std::fclose(f);
  return px;
}

void Figure::save(const std::filesystem::path& path) {
  Canvas cv(m_w, m_h);
  cv.text((m_w - Canvas::textWidth(m_title)) / 2, 8, m_title, kBlack);
  const int top = 34, left = 90, right = 20, gap = 56;
  const int n = std::max<int>(1, static_cast<int>(m_panels.size()));
  const int ph = (m_h - top - gap * n) / n;
  for (int k = 0; k < static_cast<int>(m_panels.size()); ++k) {
    const Panel& p = m_panels[static_cast<std::size_t>(k)];
    const int y0 = top + k * (ph + gap), y1 = y0 + ph, x0 = left, x1 = m_w - right;
    double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
    for (const auto& s : p.m_series)
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        xlo = std::min(xlo, s.x[i]);
        xhi = std::max(xhi, s.x[i]);
        ylo = std::min(ylo, s.y[i]);
        yhi = std::max(yhi, s.y[i]);
      }
    if (xlo > xhi) { xlo = 0; xhi = 1; }
    if (p.m_fixedY) { ylo = p.m_yLo; yhi = p.m_yHi; }
    if (ylo > yhi) { ylo = 0; yhi = 1; }
    if (xhi - xlo < 1e-9) xhi = xlo + 1;
    if (yhi - ylo < 1e-9) { yhi += 0.5; ylo -= 0.5; }
    auto X = [&](double v) { return x0 + (v - xlo) / (xhi - xlo) * (x1 - x0); };
    auto Y = [&](double v) { return y1 - (v - ylo) / (yhi - ylo) * (y1 - y0); };
    for (const auto& [v, c] : p.m_vlines)
      if (v >= xlo && v <= xhi) cv.line(X(v), y0, X(v), y1, c, 1);
    for (const auto& [v, c] : p.m_hlines)
      if (v >= ylo && v <= yhi) cv.line(x0, Y(v), x1, Y(v), c, 1);
    const double xs = niceStep(xhi - xlo, 10), ys = niceStep(yhi - ylo, 6);
    for (double v = std::ceil(xlo / xs) * xs; v <= xhi + 1e-9; v += xs) {
      cv.line(X(v), y1, X(v), y1 + 5, kBlack, 1);
      const std::string t = fmt(v, xs);
      cv.text(static_cast<int>(X(v)) - Canvas::textWidth(t, 1) / 2, y1 + 8, t, kBlack, 1);
    }
    for (double v = std::ceil(ylo / ys) * ys; v <= yhi + 1e-9; v += ys) {
      cv.line(x0 - 5, Y(v), x0, Y(v), kBlack, 1);
      const std::string t = fmt(v, ys);
      cv.text(x0 - 8 - Canvas::textWidth(t, 1), static_cast<int>(Y(v)) - 3, t, kBlack, 1);
    }
    cv.text((x0 + x1 - Canvas::textWidth(p.m_xLabel)) / 2, y1 + 22, p.m_xLabel, kBlack);
    cv.text(8, (y0 + y1 + Canvas::textWidth(p.m_yLabel)) / 2, p.m_yLabel, kBlack, 2, true);
    for (const auto& s : p.m_series) {
      bool have = false;
      double px = 0, py = 0;
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) { have = false; continue; }
        const double cx = X(s.x[i]), cy = Y(std::clamp(s.y[i], ylo, yhi));
        if (s.points) cv.line(cx, cy, cx, cy, s.color, 3);
        else if (have) cv.line(px, py, cx, cy, s.color, 2);
        px = cx;
        py = cy;
        have = true;
      }
    }
    cv.rect(x0, y0, x1, y1, kBlack);
    int lx = x0 + 10;
    for (const auto& s : p.m_series) {
      if (s.label.empty()) continue;
      cv.line(lx, y0 + 14, lx + 20, y0 + 14, s.color, 3);
      lx += 26 + cv.text(lx + 26, y0 + 8, s.label, kBlack) + 10;
    }
  }
  cv.save(path);
}

}  // namespace plot
