#include "common/tempo_curve.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "common/error.hpp"

namespace duet {
namespace {
// Seconds to go from beat a to beat b when bpm changes linearly from va to vb over [a, b].
double segmentSeconds(double a, double b, double va, double vb, double x) {
  // seconds(x) = integral_a^x 60 / v(u) du with v(u) = va + (vb - va)(u - a)/(b - a).
  if (x <= a) return 0.0;
  const double len = b - a;
  const double slope = len > 0 ? (vb - va) / len : 0.0;
  if (std::abs(slope) < 1e-12) return 60.0 * (x - a) / va;
  return 60.0 / slope * std::log((va + slope * (x - a)) / va);
}
}  // namespace

TempoCurve::TempoCurve(Kind kind, std::vector<Point> points) : m_kind(kind), m_points(std::move(points)) {
  std::sort(m_points.begin(), m_points.end(), [](auto& p, auto& q) { return p.beat < q.beat; });
  for (const auto& p : m_points)
    if (!(p.value > 0) || !std::isfinite(p.value) || !std::isfinite(p.beat))
      throw Error("tempo curve: value at beat " + std::to_string(p.beat) + " must be positive");
  m_secondsAtPoint.assign(m_points.size(), 0.0);
  if (m_kind == Kind::kBpm && !m_points.empty()) {
    m_secondsAtPoint[0] = 60.0 * std::max(0.0, m_points[0].beat) / m_points[0].value;
    for (std::size_t i = 1; i < m_points.size(); ++i) {
      const auto& p = m_points[i - 1];
      const auto& q = m_points[i];
      m_secondsAtPoint[i] = m_secondsAtPoint[i - 1] + segmentSeconds(p.beat, q.beat, p.value, q.value, q.beat);
    }
  }
}

TempoCurve TempoCurve::parse(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  std::string line;
  int lineNo = 0;
  bool header = false;
  Kind kind = Kind::kBpm;
  std::vector<Point> pts;
  while (std::getline(in, line)) {
    ++lineNo;
    if (auto c = line.find('#'); c != std::string::npos) line.resize(c);
    line.erase(std::remove_if(line.begin(), line.end(), ::isspace), line.end());
    if (line.empty()) continue;
    if (!header) {
      if (line == "beat,bpm") kind = Kind::kBpm;
      else if (line == "beat,ratio") kind = Kind::kRatio;
      else throw Error(source + ":" + std::to_string(lineNo) + ": expected a header 'beat,bpm' or 'beat,ratio'");
      header = true;
      continue;
    }
    Point p{};
    char comma = 0;
    std::istringstream ls(line);
    if (!(ls >> p.beat >> comma >> p.value) || comma != ',' || !ls.eof())
      throw Error(source + ":" + std::to_string(lineNo) + ": expected 'beat,value', got '" + line + "'");
    if (!(p.value > 0)) throw Error(source + ":" + std::to_string(lineNo) + ": tempo must be positive");
    pts.push_back(p);
  }
  if (pts.empty()) throw Error(source + ": tempo curve has no points");
  return TempoCurve(kind, std::move(pts));
}

TempoCurve TempoCurve::load(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open tempo curve");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path.string());
}

double TempoCurve::valueAt(double beat) const {
  if (beat <= m_points.front().beat) return m_points.front().value;
  if (beat >= m_points.back().beat) return m_points.back().value;
  auto it = std::upper_bound(m_points.begin(), m_points.end(), beat,
                             [](double b, const Point& p) { return b < p.beat; });
  const Point& q = *it;
  const Point& p = *std::prev(it);
  return p.value + (q.value - p.value) * (beat - p.beat) / (q.beat - p.beat);
}

double TempoCurve::secondsAtBeat(double beat, const midi::TempoMap& tempo) const {
  if (identity()) return tempo.beatsToSeconds(beat);
  if (m_kind == Kind::kBpm) {
    if (beat <= m_points.front().beat) return 60.0 * beat / m_points.front().value;
    std::size_t i = std::upper_bound(m_points.begin(), m_points.end(), beat,
                                     [](double b, const Point& p) { return b < p.beat; }) -
                    m_points.begin();
    const Point& p = m_points[i - 1];
    if (i == m_points.size()) return m_secondsAtPoint[i - 1] + 60.0 * (beat - p.beat) / p.value;
    const Point& q = m_points[i];
    return m_secondsAtPoint[i - 1] + segmentSeconds(p.beat, q.beat, p.value, q.value, beat);
  }
  // Ratio: d(perf seconds)/d(beat) = d(ref seconds)/d(beat) / ratio(beat). Integrate numerically
  // in small steps (1/64 beat), exact enough for test material (< 0.1 ms per minute).
  const double step = 1.0 / 64;
  double s = 0.0;
  double b = 0.0;
  while (b < beat) {
    const double nb = std::min(beat, b + step);
    const double mid = 0.5 * (b + nb);
    s += (tempo.beatsToSeconds(nb) - tempo.beatsToSeconds(b)) / valueAt(mid);
    b = nb;
  }
  return s;
}

std::vector<TempoCurve::Sample> TempoCurve::table(const midi::TempoMap& tempo, double endBeat,
                                                  double stepBeats) const {
  std::vector<Sample> out;
  if (m_kind == Kind::kRatio && !identity()) {
    // Incremental integration, O(n).
    double s = 0.0, b = 0.0;
    out.push_back({0.0, 0.0, 0.0});
    const double sub = stepBeats / 8;
    while (b < endBeat - 1e-12) {
      const double target = std::min(endBeat, b + stepBeats);
      while (b < target - 1e-12) {
        const double nb = std::min(target, b + sub);
        s += (tempo.beatsToSeconds(nb) - tempo.beatsToSeconds(b)) / valueAt(0.5 * (b + nb));
        b = nb;
      }
      out.push_back({s, tempo.beatsToSeconds(b), b});
    }
    return out;
  }
  for (double b = 0.0;; b += stepBeats) {
    const double bb = std::min(b, endBeat);
    out.push_back({secondsAtBeat(bb, tempo), tempo.beatsToSeconds(bb), bb});
    if (bb >= endBeat) break;
  }
  return out;
}

}  // namespace duet
