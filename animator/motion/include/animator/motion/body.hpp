#pragma once
// The violinist's body at a reference time: the motion source's pose (the bundle's pose file or
// the score-driven generator), bound onto the avatar's rig by IK, with the violin and the bow
// bound to that pose (binding.hpp). The one chain the stage window, the concert video, VMC and
// `duet avatar` share. Pure (Eigen): no window, no clock; solving does not allocate.
#include <optional>

#include "animator/motion/binding.hpp"
#include "animator/motion/hands.hpp"
#include "animator/motion/ik.hpp"
#include "animator/motion/motion_source.hpp"
#include "common/midi.hpp"

namespace animator::motion {

struct BodyConfig {
  IkConfig ik;
  BindingConfig binding;
  HandConfig hands;  // the fingers on the strings and the bow (the animator's `hands` section)
};

class Body {
 public:
  Body(const Rig& rig, MotionSource source, const BodyConfig& cfg = {});
  // Without a source: only still() poses (at() holds the playing pose).
  explicit Body(const Rig& rig, const BodyConfig& cfg = {});
  // The piece's violin part (track `violinTrack` of the score) drives the generator; `poses`, if
  // given, replaces its pose (the bundle's motion file).
  static Body forPiece(const Rig& rig, const duet::midi::File& score, int violinTrack,
                       std::optional<PoseSequence> poses, const BodyConfig& cfg = {});

  struct Frame {
    PoseFrame source{};             // the source's pose (before IK), as a pose CSV stores it
    const RigPose* pose = nullptr;  // the avatar's, valid until the next at()/still()
    InstrumentPose instruments;
    int string = 2;
    double bow = 0;
    bool sounding = false;
    LeftHand left;  // what the left hand plays
  };
  // The body at reference time `refS` (IK keeps state between frames: call in time order).
  const Frame& at(double refS) noexcept;
  // A pose given directly (not from the source), one string bowed: `duet avatar`'s portrait.
  // `sourceScale` as IkSolver::solve.
  const Frame& still(const PoseFrame& pose, int string, double sourceScale = 0) noexcept;
  const Frame& last() const { return m_frame; }
  bool hasSource() const { return m_source.has_value(); }
  void reset() { m_ik.reset(); }

 private:
  std::optional<MotionSource> m_source;
  IkSolver m_ik;
  HandPoser m_hands;
  RigPose m_posed;  // the solver's pose with the hands on the instruments
  BindingConfig m_binding;
  Frame m_frame;
};

}  // namespace animator::motion
