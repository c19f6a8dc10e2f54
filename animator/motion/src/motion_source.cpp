#include "animator/motion/motion_source.hpp"

#include <algorithm>
#include <cmath>

namespace animator::motion {

MotionSource::MotionSource(const std::vector<BowNote>& notes, const BeatGrid& grid,
                           std::optional<PoseSequence> poses, const GeneratorConfig& cfg)
    : m_notes(notes), m_generated(generateMotion(notes, grid, cfg)), m_poses(std::move(poses)) {}

MotionSource::MotionSource(const duet::midi::File& f, int violinTrack, std::optional<PoseSequence> poses,
                           const GeneratorConfig& cfg)
    : MotionSource(bowNotes(f, violinTrack), BeatGrid::of(f), std::move(poses), cfg) {}

MotionSource::Frame MotionSource::at(double t) const {
  Frame f;
  const auto& g = m_generated;
  // The generator's frames, linear in between (held outside).
  f.pose = g.poses.at(t);
  if (!g.bow.empty()) {
    const double x = std::clamp(t, 0.0, g.poses.times.back()) / (g.poses.times.size() > 1 ? g.poses.times[1] : 1.0);
    const auto k = std::min(static_cast<std::size_t>(x), g.bow.size() - 1);
    const auto k1 = std::min(k + 1, g.bow.size() - 1);
    const double a = std::clamp(x - double(k), 0.0, 1.0);
    f.bow = g.bow[k] + a * (g.bow[k1] - g.bow[k]);
    f.string = g.strings[std::min(static_cast<std::size_t>(std::lround(x)), g.strings.size() - 1)];
  }
  const auto it = std::upper_bound(m_notes.begin(), m_notes.end(), t, [](double v, const BowNote& n) { return v < n.start; });
  f.sounding = it != m_notes.begin() && t < (it - 1)->end;
  if (m_poses) f.pose = m_poses->at(t);
  return f;
}

}  // namespace animator::motion
