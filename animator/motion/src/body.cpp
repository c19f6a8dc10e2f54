#include "animator/motion/body.hpp"

#include <algorithm>

namespace animator::motion {

Body::Body(const Rig& rig, MotionSource source, const BodyConfig& cfg)
    : m_source(std::move(source)), m_ik(rig, cfg.ik), m_hands(rig, cfg.hands), m_binding(cfg.binding) {}

Body::Body(const Rig& rig, const BodyConfig& cfg) : m_ik(rig, cfg.ik), m_hands(rig, cfg.hands), m_binding(cfg.binding) {}

Body Body::forPiece(const Rig& rig, const duet::midi::File& score, int violinTrack, std::optional<PoseSequence> poses,
                    const BodyConfig& cfg) {
  return Body(rig, MotionSource(score, violinTrack, std::move(poses), {}, cfg.hands), cfg);
}

const Body::Frame& Body::at(double refS) noexcept {
  if (!m_source) return still(playingPose(0), 2);
  const auto f = m_source->at(refS);
  m_frame.source = f.pose;
  m_frame.pose = &m_ik.solve(f.pose);
  m_frame.instruments = bindInstruments(*m_frame.pose, f.string, m_binding);
  m_posed = *m_frame.pose;
  m_hands.apply(m_posed, m_frame.instruments, f.left, f.bowChange);
  m_frame.pose = &m_posed;
  m_frame.string = f.string;
  m_frame.bow = f.bow;
  m_frame.sounding = f.sounding;
  m_frame.left = f.left;
  return m_frame;
}

const Body::Frame& Body::still(const PoseFrame& pose, int string, double sourceScale) noexcept {
  m_frame.source = pose;
  m_frame.pose = &m_ik.solve(pose, sourceScale);
  m_frame.instruments = bindInstruments(*m_frame.pose, string, m_binding);
  // The portrait's left hand: the first finger down on the bowed string, in first position.
  LeftHand left;
  left.stop = {std::clamp(string, 0, 3), 1, 1, positionBase(1), false};
  left.handSemitones = positionBase(1);
  left.pressed = true;
  m_posed = *m_frame.pose;
  m_hands.apply(m_posed, m_frame.instruments, left, 0);
  m_frame.pose = &m_posed;
  m_frame.left = left;
  m_frame.string = string;
  m_frame.bow = 0;
  m_frame.sounding = true;
  return m_frame;
}

}  // namespace animator::motion
