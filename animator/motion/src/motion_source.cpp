#include "animator/motion/motion_source.hpp"

#include <algorithm>
#include <cmath>

namespace animator::motion {

MotionSource::MotionSource(const std::vector<BowNote>& notes, const BeatGrid& grid,
                           std::optional<PoseSequence> poses, const GeneratorConfig& cfg, const HandConfig& hands)
    : m_notes(notes), m_hand(hands), m_generated(generateMotion(notes, grid, cfg)), m_poses(std::move(poses)) {
  std::vector<int> keys;
  keys.reserve(m_notes.size());
  for (const auto& n : m_notes) keys.push_back(n.key);
  m_stops = planFingering(keys);
}

MotionSource::MotionSource(const duet::midi::File& f, int violinTrack, std::optional<PoseSequence> poses,
                           const GeneratorConfig& cfg, const HandConfig& hands)
    : MotionSource(bowNotes(f, violinTrack), BeatGrid::of(f), std::move(poses), cfg, hands) {}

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
  // The left hand: the note sounding, else the last one (lifted), and from just before the next
  // onset the next one; the hand slides to a new position over the shift before it.
  if (!m_notes.empty()) {
    const double lead = m_hand.pressLeadSeconds, shift = 0.08;
    const auto next = std::upper_bound(m_notes.begin(), m_notes.end(), t + lead, [](double v, const BowNote& n) { return v < n.start; });
    const std::size_t i = next == m_notes.begin() ? 0 : static_cast<std::size_t>(next - m_notes.begin()) - 1;
    const auto& n = m_notes[i];
    const Stop& st = m_stops[i];
    f.left.stop = st;
    f.left.pressed = t >= n.start - lead && t < n.end && st.finger > 0;
    f.left.handSemitones = positionBase(st.position);
    // The hand's lean toward the playing finger eases to the next note's over the 150 ms before
    // that finger lands (the finger down keeps to its stop meanwhile, as far as it reaches).
    f.left.next = i + 1 < m_notes.size() ? m_stops[i + 1] : st;
    if (i + 1 < m_notes.size()) {
      const double a = std::clamp(1.0 - (m_notes[i + 1].start - lead - t) / 0.15, 0.0, 1.0);
      f.left.toNext = a * a * (3 - 2 * a);
    }
    if (i + 1 < m_notes.size() && m_stops[i + 1].position != st.position) {
      const double until = m_notes[i + 1].start - lead;
      const double a = std::clamp(1.0 - (until - t) / shift, 0.0, 1.0);
      const double e = a * a * (3 - 2 * a);
      f.left.handSemitones += e * (positionBase(m_stops[i + 1].position) - positionBase(st.position));
    }
    // Vibrato on a long note: from the delay on, its rocking grows from nothing (so the
    // fingertip does not step) and fades before the note ends.
    const double into = t - n.start - m_hand.vibratoDelaySeconds;
    if (f.left.pressed && n.end - n.start >= m_hand.vibratoMinSeconds && into >= 0) {
      const double ramp = m_hand.vibratoRampSeconds;
      const double in = std::clamp(into / ramp, 0.0, 1.0), out = std::clamp((n.end - t) / (0.5 * ramp), 0.0, 1.0);
      const double grow = in * in * (3 - 2 * in), fade = out * out * (3 - 2 * out);
      f.left.vibrato = m_hand.vibratoMetres * grow * fade * std::sin(2 * M_PI * m_hand.vibratoHz * into);
    }
  }
  // A bow change: the nearest stroke boundary.
  double nearest = 1e9;
  auto st = std::lower_bound(g.strokes.begin(), g.strokes.end(), t - 0.1, [](const Stroke& s, double v) { return s.end < v; });
  for (int k = 0; k < 3 && st != g.strokes.end(); ++k, ++st)
    nearest = std::min({nearest, std::abs(t - st->start), std::abs(t - st->end)});
  f.bowChange = std::clamp(1.0 - nearest / 0.1, 0.0, 1.0);
  if (m_poses) f.pose = m_poses->at(t);
  return f;
}

}  // namespace animator::motion
