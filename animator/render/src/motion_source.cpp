#include "animator/render/motion_source.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "animator/render/binding.hpp"

namespace animator::render {

std::vector<ViolinNote> violinNotes(const duet::midi::File& f, int track) {
  std::vector<ViolinNote> out;
  if (track < 0 || track >= static_cast<int>(f.tracks.size())) return out;
  std::map<int, std::pair<double, int>> open;  // key -> (start, index)
  for (const auto& e : f.tracks[static_cast<std::size_t>(track)].events) {
    const bool on = e.kind == duet::midi::EventKind::kNoteOn && e.b > 0;
    const bool off = e.kind == duet::midi::EventKind::kNoteOff || (e.kind == duet::midi::EventKind::kNoteOn && e.b == 0);
    if (on) {
      out.push_back({e.seconds, e.seconds, e.a});
      open[e.a] = {e.seconds, static_cast<int>(out.size() - 1)};
    } else if (off) {
      if (auto it = open.find(e.a); it != open.end()) {
        out[static_cast<std::size_t>(it->second.second)].end = e.seconds;
        open.erase(it);
      }
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const ViolinNote& a, const ViolinNote& b) { return a.start < b.start; });
  // A chord (a double or triple stop) is one stroke: notes that begin together merge, keeping the
  // longest end and the top note (its string is where the bow is).
  std::vector<ViolinNote> merged;
  for (const auto& n : out) {
    if (!merged.empty() && n.start - merged.back().start < 0.01) {
      merged.back().end = std::max(merged.back().end, n.end);
      merged.back().key = std::max(merged.back().key, n.key);
    } else {
      merged.push_back(n);
    }
  }
  return merged;
}

MotionSource::MotionSource(std::vector<ViolinNote> notes, std::optional<motion::PoseSequence> poses)
    : m_notes(std::move(notes)), m_poses(std::move(poses)) {
  // Bow distribution: strokes alternate; each travels with the note's length (a second's note
  // takes most of the bow), and a stroke that would run off the bow starts back where it fits.
  double pos = -1.0;
  bool down = true;
  for (const auto& n : m_notes) {
    const double travel = std::clamp((n.end - n.start) * 1.6, 0.15, 2.0);
    double start = pos, end = down ? pos + travel : pos - travel;
    if (end > 1.0) { start = std::max(-1.0, start - (end - 1.0)); end = 1.0; }
    if (end < -1.0) { start = std::min(1.0, start + (-1.0 - end)); end = -1.0; }
    m_bowAtStart.push_back(start);
    m_bowAtEnd.push_back(end);
    pos = end;
    down = !down;
  }
}

MotionSource::Frame MotionSource::at(double t) const {
  Frame f;
  // Where in the part: the last note begun by t.
  const auto it = std::upper_bound(m_notes.begin(), m_notes.end(), t, [](double v, const ViolinNote& n) { return v < n.start; });
  double bow = -1.0;
  if (it != m_notes.begin()) {
    const auto k = static_cast<std::size_t>(it - m_notes.begin() - 1);
    const auto& n = m_notes[k];
    f.string = stringForPitch(n.key);
    f.sounding = t < n.end;
    const double a = n.end > n.start ? std::clamp((t - n.start) / (n.end - n.start), 0.0, 1.0) : 1.0;
    bow = m_bowAtStart[k] + a * (m_bowAtEnd[k] - m_bowAtStart[k]);
  }
  f.bow = bow;
  if (m_poses) {
    f.pose = m_poses->at(t);
    return f;
  }
  f.pose = motion::playingPose(bow);
  // A gentle sway: the upper body leans with a four-second breath; the head nods with it. The
  // hands stay where the bowing puts them, so the bow hand moves only with the strokes.
  const double sway = 0.025 * std::sin(2 * M_PI * t / 4.0), nod = 0.01 * std::sin(2 * M_PI * t / 2.0);
  for (int j : {motion::kSpine, motion::kThorax, motion::kNeck, motion::kHead, motion::kLShoulder, motion::kRShoulder,
                motion::kLElbow, motion::kRElbow}) {
    const double k = j == motion::kSpine ? 0.4 : 1.0;
    f.pose[static_cast<std::size_t>(j)].x() += k * sway;
  }
  f.pose[motion::kHead].z() += nod;
  return f;
}

}  // namespace animator::render
