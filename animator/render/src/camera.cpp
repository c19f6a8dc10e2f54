#include "animator/render/camera.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.hpp"

namespace animator::render {
namespace {
using Eigen::Vector3d;

// Each framing: a start and an end shot, the drift between them over the hold.
struct FramingShots {
  CameraShot start, end;
};
FramingShots shotsOf(Framing f) {
  switch (f) {
    case Framing::kFull:  // the whole figure from the violin's side, the piano behind
      return {{{1.05, 1.45, 3.75}, {0.0, 0.95, 0.0}, 32}, {{0.85, 1.42, 3.6}, {0.0, 0.97, 0.0}, 32}};
    case Framing::kWide:  // the stage: the violinist in the piano's curve
      return {{{0.6, 2.0, 6.4}, {-0.55, 0.95, -0.9}, 36}, {{0.2, 1.95, 6.2}, {-0.6, 0.95, -0.9}, 36}};
    case Framing::kMedium:  // waist up, the violin toward the camera
      return {{{1.15, 1.6, 2.25}, {0.05, 1.22, 0.0}, 30}, {{1.0, 1.56, 2.1}, {0.05, 1.24, 0.0}, 30}};
    case Framing::kClose:  // the violin, the left hand on the neck and the bow at the string
      return {{{0.5, 1.8, 1.5}, {0.1, 1.38, 0.1}, 32}, {{0.35, 1.78, 1.45}, {0.1, 1.38, 0.12}, 32}};
    case Framing::kBowSide:  // from the bow arm's side, a little low
      return {{{-1.35, 1.25, 2.7}, {0.05, 1.15, 0.0}, 30}, {{-1.2, 1.2, 2.8}, {0.05, 1.16, 0.0}, 30}};
  }
  return {};
}
// The order the director cycles through (never the same twice in a row).
constexpr Framing kOrder[] = {Framing::kFull, Framing::kMedium, Framing::kWide, Framing::kClose,
                              Framing::kFull, Framing::kBowSide, Framing::kMedium, Framing::kWide};

double smooth(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

CameraShot mix(const CameraShot& a, const CameraShot& b, double w) {
  return {a.eye + w * (b.eye - a.eye), a.target + w * (b.target - a.target), a.fovDegrees + w * (b.fovDegrees - a.fovDegrees)};
}
}  // namespace

const char* framingName(Framing f) {
  switch (f) {
    case Framing::kFull: return "full";
    case Framing::kWide: return "wide";
    case Framing::kMedium: return "medium";
    case Framing::kClose: return "close";
    case Framing::kBowSide: return "bow-side";
  }
  return "?";
}

Framing framingByName(const std::string& name) {
  for (int i = 0; i < kFramings; ++i)
    if (name == framingName(static_cast<Framing>(i))) return static_cast<Framing>(i);
  throw duet::UsageError("framing '" + name + "': expected full, wide, medium, close or bow-side");
}

CameraShot shotOf(Framing f, double u) {
  const auto s = shotsOf(f);
  return mix(s.start, s.end, smooth(u));
}

std::vector<double> phraseStarts(const std::vector<motion::BowNote>& notes, double minRestSeconds) {
  std::vector<double> out;
  double lastEnd = -std::numeric_limits<double>::infinity();
  for (const auto& n : notes) {
    if (n.start - lastEnd >= minRestSeconds) out.push_back(n.start);
    lastEnd = std::max(lastEnd, n.end);
  }
  return out;
}

CameraDirector::CameraDirector(const StageConfig& cfg, const std::vector<double>& starts)
    : m_fixed(cfg.camera == "fixed"), m_ease(cfg.easeSeconds) {
  const double inf = std::numeric_limits<double>::infinity();
  // Before the first note the stage; then a new framing at a phrase start once the last has
  // been held long enough.
  m_holds.push_back({Framing::kWide, -inf, inf});
  std::size_t next = 0;
  for (double s : starts) {
    if (!m_cuts.empty() && s - m_cuts.back() < cfg.holdSeconds) continue;
    if (!std::isfinite(s)) continue;
    m_cuts.push_back(s);
    m_holds.back().until = s;
    m_holds.push_back({kOrder[next % std::size(kOrder)], s, inf});
    ++next;
  }
  m_holds.back().until = m_holds.back().from + (std::isfinite(m_holds.back().from) ? cfg.holdSeconds : 0);
  if (m_holds.size() == 1) m_holds.back().until = inf;
}

CameraDirector CameraDirector::forPiece(const StageConfig& cfg, const duet::midi::File& score, int violinTrack) {
  const auto notes = violinTrack >= 0 ? motion::bowNotes(score, violinTrack) : std::vector<motion::BowNote>{};
  return CameraDirector(cfg, phraseStarts(notes, cfg.minRestSeconds));
}

CameraShot CameraDirector::holdShot(std::size_t i, double refS) const noexcept {
  const auto& h = m_holds[i];
  double u = 0.5;
  if (std::isfinite(h.from) && std::isfinite(h.until) && h.until > h.from) u = (refS - h.from) / (h.until - h.from);
  else if (!std::isfinite(h.from) && std::isfinite(h.until)) u = 1.0 - std::clamp((h.until - refS) / 10.0, 0.0, 1.0);
  return shotOf(h.framing, std::clamp(u, 0.0, 1.0));
}

Framing CameraDirector::framingAt(double refS) const noexcept {
  if (m_fixed) return Framing::kFull;
  const auto it = std::upper_bound(m_cuts.begin(), m_cuts.end(), refS);
  return m_holds[static_cast<std::size_t>(it - m_cuts.begin())].framing;
}

CameraShot CameraDirector::at(double refS) const noexcept {
  if (m_fixed) return shotOf(Framing::kFull, 0.0);
  const auto i = static_cast<std::size_t>(std::upper_bound(m_cuts.begin(), m_cuts.end(), refS) - m_cuts.begin());
  const CameraShot now = holdShot(i, refS);
  if (i == 0 || m_ease <= 0) return now;
  const double since = refS - m_holds[i].from;
  if (since >= m_ease) return now;
  // Eased from where the previous framing ended.
  return mix(holdShot(i - 1, m_holds[i].from), now, smooth(since / m_ease));
}

}  // namespace animator::render
