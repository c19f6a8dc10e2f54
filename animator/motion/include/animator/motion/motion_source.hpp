#pragma once
// What the avatar does at a reference time: the bundle's pose file if it has one; otherwise the
// score-driven generator's motion (animator/motion/generator.hpp), made once from the violin
// part. Either way the string and the bow position come from the generator's bowing plan (the
// instruments are bound with them). Pure.
#include <optional>
#include <vector>

#include "animator/motion/generator.hpp"
#include "animator/motion/hands.hpp"
#include "animator/motion/pose.hpp"
#include "common/midi.hpp"

namespace animator::motion {

class MotionSource {
 public:
  MotionSource(const std::vector<BowNote>& notes, const BeatGrid& grid,
               std::optional<PoseSequence> poses, const GeneratorConfig& cfg = {}, const HandConfig& hands = {});
  // From a score: the violin track's notes and the score's beats.
  MotionSource(const duet::midi::File& f, int violinTrack, std::optional<PoseSequence> poses,
               const GeneratorConfig& cfg = {}, const HandConfig& hands = {});
  struct Frame {
    PoseFrame pose;
    int string = 2;        // 0 G .. 3 E
    double bow = 0;        // -1 frog .. +1 tip (the generator's; a pose file has its own)
    bool sounding = false;
    LeftHand left;          // the left hand's note and place (hands.hpp)
    double bowChange = 0;   // 1 at a bow change, 0 from 0.1 s away
  };
  Frame at(double refS) const;
  bool hasPoseFile() const { return m_poses.has_value(); }

 private:
  std::vector<BowNote> m_notes;
  std::vector<Stop> m_stops;  // the notes' fingering
  HandConfig m_hand;
  GeneratedMotion m_generated;
  std::optional<PoseSequence> m_poses;
};

}  // namespace animator::motion
