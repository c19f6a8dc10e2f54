#pragma once
// What the avatar does at a reference time: the bundle's pose file if it has one; otherwise a
// bowing model driven by the violin part (until the score-driven generator of issue 7): one bow
// stroke per note, alternating down and up, its length from the note's duration (clamped to the
// bow), the bow held in rests, the string from the pitch, and a gentle sway. Pure.
#include <optional>
#include <vector>

#include "animator/motion/pose.hpp"
#include "common/midi.hpp"

namespace animator::render {

struct ViolinNote {
  double start = 0, end = 0;  // reference seconds
  int key = 69;
};
// The part's notes in time order; notes that begin together (a chord) are one entry.
std::vector<ViolinNote> violinNotes(const duet::midi::File& f, int track);

class MotionSource {
 public:
  MotionSource(std::vector<ViolinNote> notes, std::optional<motion::PoseSequence> poses);
  struct Frame {
    motion::PoseFrame pose;
    int string = 2;        // 0 G .. 3 E
    double bow = 0;        // -1 frog .. +1 tip (the model's; a pose file has its own)
    bool sounding = false;
  };
  Frame at(double refS) const;
  bool hasPoseFile() const { return m_poses.has_value(); }

 private:
  std::vector<ViolinNote> m_notes;
  std::vector<double> m_bowAtStart, m_bowAtEnd;
  std::optional<motion::PoseSequence> m_poses;
};

}  // namespace animator::render
