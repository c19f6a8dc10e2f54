#include "plot.hpp"

#include <cairo-svg.h>
#include <cairo.h>
#include <png.h>

#include <algorithm>
#include <cmath>
#include <tuple>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace plot {
namespace {

constexpr const char* kFont = "DejaVu Sans";

void color(cairo_t* cr, Color c, double alpha = 1.0) { cairo_set_source_rgba(cr, c[0] / 255.0, c[1] / 255.0, c[2] / 255.0, alpha); }

double textWidth(cairo_t* cr, const std::string& s, double size) {
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

// Text with its left end (align 0), centre (0.5) or right end (1) at x, baseline at y.
void text(cairo_t* cr, double x, double y, const std::string& s, double size, double align = 0, double angle = 0) {
  cairo_save(cr);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle);
  cairo_set_font_size(cr, size);
  cairo_move_to(cr, -align * textWidth(cr, s, size), 0);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

// A triangle with its base on y, centred at x, its apex `size` above (up) or below.
void edgeMarker(cairo_t* cr, double x, double y, bool up, double size) {
  const double h = up ? -size : size;
  cairo_move_to(cr, x, y + h);
  cairo_line_to(cr, x - size * 0.6, y);
  cairo_line_to(cr, x + size * 0.6, y);
  cairo_close_path(cr);
  cairo_fill(cr);
}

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

Panel& Panel::line(std::vector<double> x, std::vector<double> y, Color c, std::string label, double width) {
  m_series.push_back({std::move(x), std::move(y), c, false, std::move(label), width});
  return *this;
}
Panel& Panel::points(std::vector<double> x, std::vector<double> y, Color c, std::string label, double diameter) {
  m_series.push_back({std::move(x), std::move(y), c, true, std::move(label), diameter});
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
  const bool svgOnly = path.extension() == ".svg";
  const std::filesystem::path svg = svgOnly ? path : std::filesystem::path(path).replace_extension(".svg");
  {
    cairo_surface_t* surface = cairo_svg_surface_create(svg.c_str(), m_w, m_h);
    cairo_t* cr = cairo_create(surface);
    draw(cr);
    cairo_destroy(cr);
    cairo_surface_finish(surface);
    const auto status = cairo_surface_status(surface);
    cairo_surface_destroy(surface);
    if (status != CAIRO_STATUS_SUCCESS)
      throw std::runtime_error(svg.string() + ": cannot write SVG (" + cairo_status_to_string(status) + ")");
  }
  if (svgOnly) return;
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, m_w, m_h);
  cairo_t* cr = cairo_create(surface);
  draw(cr);
  cairo_destroy(cr);
  cairo_surface_flush(surface);
  const auto status = cairo_surface_write_to_png(surface, path.c_str());
  cairo_surface_destroy(surface);
  if (status != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(path.string() + ": cannot write PNG (" + cairo_status_to_string(status) + ")");
}

void Figure::draw(void* context) {
  auto* cr = static_cast<cairo_t*>(context);
  m_clipped.assign(m_panels.size(), 0);
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  color(cr, {255, 255, 255});
  cairo_paint(cr);
  color(cr, kBlack);
  text(cr, m_w / 2.0, 24, m_title, 17, 0.5);
  const double top = 40, left = 84, right = 20, gap = 62;
  const int n = std::max<int>(1, static_cast<int>(m_panels.size()));
  const double ph = (m_h - top - gap * n) / n;
  for (int k = 0; k < static_cast<int>(m_panels.size()); ++k) {
    const Panel& p = m_panels[static_cast<std::size_t>(k)];
    const double y0 = top + k * (ph + gap), y1 = y0 + ph, x0 = left, x1 = m_w - right;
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
    // Points on the range's ends would sit on the frame: a little room either side.
    if (std::any_of(p.m_series.begin(), p.m_series.end(), [](const Series& s) { return s.points; })) {
      const double pad = 0.015 * (xhi - xlo);
      xlo -= pad;
      xhi += pad;
    }
    if (yhi - ylo < 1e-9) { yhi += 0.5; ylo -= 0.5; }
    auto X = [&](double v) { return x0 + (v - xlo) / (xhi - xlo) * (x1 - x0); };
    auto Y = [&](double v) { return y1 - (v - ylo) / (yhi - ylo) * (y1 - y0); };
    // Guides, ticks and labels.
    cairo_set_line_width(cr, 1);
    for (const auto& [v, c] : p.m_vlines)
      if (v >= xlo && v <= xhi) {
        color(cr, c);
        cairo_move_to(cr, X(v), y0);
        cairo_line_to(cr, X(v), y1);
        cairo_stroke(cr);
      }
    for (const auto& [v, c] : p.m_hlines)
      if (v >= ylo && v <= yhi) {
        color(cr, c);
        cairo_move_to(cr, x0, Y(v));
        cairo_line_to(cr, x1, Y(v));
        cairo_stroke(cr);
      }
    color(cr, kBlack);
    const double xs = niceStep(xhi - xlo, 10), ys = niceStep(yhi - ylo, 6);
    for (double v = std::ceil(xlo / xs) * xs; v <= xhi + 1e-9; v += xs) {
      cairo_move_to(cr, X(v), y1);
      cairo_line_to(cr, X(v), y1 + 5);
      cairo_stroke(cr);
      text(cr, X(v), y1 + 18, fmt(v, xs), 11, 0.5);
    }
    for (double v = std::ceil(ylo / ys) * ys; v <= yhi + 1e-9; v += ys) {
      cairo_move_to(cr, x0 - 5, Y(v));
      cairo_line_to(cr, x0, Y(v));
      cairo_stroke(cr);
      text(cr, x0 - 8, Y(v) + 4, fmt(v, ys), 11, 1);
    }
    text(cr, (x0 + x1) / 2, y1 + 36, p.m_xLabel, 13, 0.5);
    text(cr, 20, (y0 + y1) / 2, p.m_yLabel, 13, 0.5, -M_PI / 2);
    // The data, clipped to the panel; values beyond a fixed range as markers on its edge.
    std::size_t clipped = 0;
    std::vector<std::tuple<double, bool, Color>> markers;  // x, above, colour: drawn after the clip
    cairo_save(cr);
    cairo_rectangle(cr, x0, y0, x1 - x0, y1 - y0);
    cairo_clip(cr);
    for (const auto& s : p.m_series) {
      color(cr, s.color);
      cairo_set_line_width(cr, s.width);
      cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
      cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
      bool have = false;
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
          have = false;
          continue;
        }
        const double cx = X(s.x[i]);
        const bool above = s.y[i] > yhi, below = s.y[i] < ylo;
        if (s.points) {
          if (above || below) {
            ++clipped;
            markers.emplace_back(cx, above, s.color);
          } else {
            cairo_arc(cr, cx, Y(s.y[i]), s.width / 2, 0, 2 * M_PI);
            cairo_fill(cr);
          }
          continue;
        }
        if (above || below) ++clipped;
        const double cy = Y(std::clamp(s.y[i], ylo, yhi));
        if (have) cairo_line_to(cr, cx, cy);
        else cairo_move_to(cr, cx, cy);
        have = true;
      }
      if (!s.points) cairo_stroke(cr);
    }
    cairo_restore(cr);
    for (const auto& [mx, above, c] : markers) {  // pointing out of the panel, the base on its edge
      color(cr, c);
      edgeMarker(cr, mx, above ? y0 : y1, above, 7);
    }
    m_clipped[static_cast<std::size_t>(k)] = clipped;
    color(cr, kBlack);
    cairo_set_line_width(cr, 1);
    cairo_rectangle(cr, x0 + 0.5, y0 + 0.5, x1 - x0 - 1, y1 - y0 - 1);
    cairo_stroke(cr);
    // The legend, on a white box in the top left corner.
    double lx = x0 + 10;
    const double ly = y0 + 16;
    std::vector<std::pair<const Series*, std::string>> entries;
    for (const auto& s : p.m_series)
      if (!s.label.empty()) entries.emplace_back(&s, s.label);
    if (clipped > 0)
      entries.emplace_back(nullptr, std::to_string(clipped) + " beyond the range, drawn on its edge");
    double width = 0;
    for (const auto& e : entries) width += 34 + textWidth(cr, e.second, 12);
    if (!entries.empty()) {
      cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
      cairo_rectangle(cr, x0 + 4, y0 + 4, width + 8, 18);
      cairo_fill(cr);
    }
    for (const auto& [s, label] : entries) {
      if (s) {
        color(cr, s->color);
        if (s->points) {
          cairo_arc(cr, lx + 10, ly - 4, std::max(2.5, s->width / 2), 0, 2 * M_PI);
          cairo_fill(cr);
        } else {
          cairo_set_line_width(cr, std::max(2.0, s->width));
          cairo_move_to(cr, lx, ly - 4);
          cairo_line_to(cr, lx + 20, ly - 4);
          cairo_stroke(cr);
        }
      } else {
        color(cr, kBlack);
        edgeMarker(cr, lx + 10, ly - 1, false, 8);
      }
      color(cr, kBlack);
      text(cr, lx + 26, ly, label, 12);
      lx += 34 + textWidth(cr, label, 12);
    }
  }
}

}  // namespace plot
