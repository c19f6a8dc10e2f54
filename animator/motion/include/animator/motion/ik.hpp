#pragma once
// Binds a 15-joint source pose to an avatar's skeleton, deterministically per frame (after the
// paper's full-body biped IK: both shoulders and both hands are the effectors, the spine base the
// centre of rotation).
//
//  - hips: position from the source hips (scaled to the avatar), rotation from the hip line and
//    the hips -> spine direction; chest: from the shoulder line and the spine -> thorax
//    direction; the spine bone in between takes half of the turn (slerp);
//  - neck and head: aimed along the source neck -> head direction (minimal turn from the chest);
//  - clavicles (shoulder bones): aimed at the source shoulders, clamped to clavicleMaxDegrees
//    from their rest direction;
//  - arms: the wrist target is the avatar's shoulder plus the source shoulder -> wrist vector
//    scaled by the arm-length ratio (so reach and elbow angle carry over); analytic two-bone IK
//    with the source elbow as the pole (a default swivel, elbow down and back, when the source
//    arm is nearly straight or the pole lies on the shoulder -> wrist line), soft IK near full
//    extension, the elbow's flexion limited to [0, maxElbowDegrees];
//  - legs: thighs along the source hip -> knee directions, shins hanging down;
//  - every other bone keeps the avatar's bone lengths (positions come from forward kinematics);
//  - quaternion continuity (no sign flips) and, optionally, smoothing and a cap on the per-frame
//    turn of every bone.
// Pure and allocation-free per frame: solve() only reads its input and the previous pose.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

#include "animator/motion/pose.hpp"

namespace animator::motion {

// The humanoid bones the binder drives, named as VRM 1.0's humanoid map names them (VRM 0.x's
// thumb is Proximal, Intermediate, Distal where 1.0's is Metacarpal, Proximal, Distal). The
// fingers follow the body: each hand's thumb, index, middle, ring and little finger, three
// joints each, from the hand out; a bone's parent always comes before it.
enum Bone : int {
  kBHips, kBSpine, kBChest, kBNeck, kBHead,
  kBLShoulder, kBLUpperArm, kBLLowerArm, kBLHand,
  kBRShoulder, kBRUpperArm, kBRLowerArm, kBRHand,
  kBLUpperLeg, kBLLowerLeg, kBLFoot, kBRUpperLeg, kBRLowerLeg, kBRFoot,
  kBLThumbMetacarpal, kBLThumbProximal, kBLThumbDistal,
  kBLIndexProximal, kBLIndexIntermediate, kBLIndexDistal,
  kBLMiddleProximal, kBLMiddleIntermediate, kBLMiddleDistal,
  kBLRingProximal, kBLRingIntermediate, kBLRingDistal,
  kBLLittleProximal, kBLLittleIntermediate, kBLLittleDistal,
  kBRThumbMetacarpal, kBRThumbProximal, kBRThumbDistal,
  kBRIndexProximal, kBRIndexIntermediate, kBRIndexDistal,
  kBRMiddleProximal, kBRMiddleIntermediate, kBRMiddleDistal,
  kBRRingProximal, kBRRingIntermediate, kBRRingDistal,
  kBRLittleProximal, kBRLittleIntermediate, kBRLittleDistal,
  kBoneCount
};
inline constexpr int kBodyBoneCount = kBLThumbMetacarpal;  // the bones before the fingers
inline constexpr std::array<const char*, kBoneCount> kBoneNames = {
    "hips", "spine", "chest", "neck", "head",
    "leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
    "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg", "rightFoot",
    "leftThumbMetacarpal", "leftThumbProximal", "leftThumbDistal",
    "leftIndexProximal", "leftIndexIntermediate", "leftIndexDistal",
    "leftMiddleProximal", "leftMiddleIntermediate", "leftMiddleDistal",
    "leftRingProximal", "leftRingIntermediate", "leftRingDistal",
    "leftLittleProximal", "leftLittleIntermediate", "leftLittleDistal",
    "rightThumbMetacarpal", "rightThumbProximal", "rightThumbDistal",
    "rightIndexProximal", "rightIndexIntermediate", "rightIndexDistal",
    "rightMiddleProximal", "rightMiddleIntermediate", "rightMiddleDistal",
    "rightRingProximal", "rightRingIntermediate", "rightRingDistal",
    "rightLittleProximal", "rightLittleIntermediate", "rightLittleDistal"};

// Fingers: 0 thumb, 1 index, 2 middle, 3 ring, 4 little; joints 0..2 from the hand out.
inline constexpr int kFingers = 5;
constexpr Bone fingerBone(int side, int finger, int joint) {  // side 0 left, 1 right
  return static_cast<Bone>((side == 0 ? kBLThumbMetacarpal : kBRThumbMetacarpal) + 3 * finger + joint);
}

// An avatar's skeleton in its rest pose: each bone's head (joint) position in the avatar's
// space (metres, y up, facing +z, its left at +x) and its parent. A bone's tail is its child's
// head; the hands', feet's and head's tails are given.
struct Rig {
  std::array<int, kBoneCount> parent{};
  std::array<Eigen::Vector3d, kBoneCount> rest{};
  Eigen::Vector3d leftHandTail, rightHandTail, headTail;
  // Each finger's tip in the rest pose (the distal bone's tail): [side * kFingers + finger].
  std::array<Eigen::Vector3d, 2 * kFingers> fingerTip{};
  // The project's own avatar: an adult of 1.72 m in a T-pose, palms down, thumbs forward.
  static Rig standard();
  double length(Bone child, Bone parentBone) const { return (rest[child] - rest[parentBone]).norm(); }
};

struct RigPose {
  std::array<Eigen::Quaterniond, kBoneCount> rotation;  // global, relative to the rest pose
  std::array<Eigen::Vector3d, kBoneCount> head;         // global joint positions
  // The transform that skins a vertex of bone b: head[b] + rotation[b] * (v - rest[b]).
  Eigen::Vector3d apply(const Rig& rig, int b, const Eigen::Vector3d& v) const {
    return head[static_cast<std::size_t>(b)] + rotation[static_cast<std::size_t>(b)] * (v - rig.rest[static_cast<std::size_t>(b)]);
  }
};

struct IkConfig {
  double softness = 0.02;           // soft IK over the last 2% of the arm's reach (0: hard)
  double maxElbowDegrees = 155;     // flexion limit
  double clavicleMaxDegrees = 25;   // shoulder bones turn at most this far from rest
  double straightDegrees = 8;       // source arms straighter than this use the default swivel
  double smoothing = 1.0;           // 1: none; 0.5: halfway to the new rotation each frame
  double maxDegreesPerFrame = 0;    // cap on any bone's turn per frame (0: none)
};

struct TwoBone {
  Eigen::Vector3d elbow, wrist, hinge;  // hinge: unit axis the elbow bends about
  bool usedDefaultSwivel = false;
};
// Analytic two-bone IK from `shoulder` toward `target` with upper/lower lengths a, b, bending
// toward `pole` (else toward `defaultPole`). Never returns NaN, whatever the input.
TwoBone solveTwoBone(const Eigen::Vector3d& shoulder, const Eigen::Vector3d& target, const Eigen::Vector3d& pole,
                     const Eigen::Vector3d& defaultPole, double a, double b, const IkConfig& cfg);

// Every bone's head from its parent's head and rotation (the rest offsets), bones from `first`
// on (a bone's parent comes before it).
void forwardKinematics(const Rig& rig, RigPose& pose, int first = 1) noexcept;
// Re-aims one arm of a solved pose (side 0 left, 1 right): the wrist at `wrist` (as near as the
// arm reaches), the elbow bending toward `pole`, the hand turned to `hand` (global, relative to
// the rest pose) and its fingers with it; the arm's and fingers' heads by forward kinematics.
void placeArm(const Rig& rig, RigPose& pose, int side, const Eigen::Vector3d& wrist, const Eigen::Vector3d& pole,
              const Eigen::Quaterniond& hand, const IkConfig& cfg = {}) noexcept;

// The hand's twist relative to its forearm about the forearm's axis, in degrees (0..180).
double forearmTwistDegrees(const RigPose& pose, int side) noexcept;
// Rolls the forearm about its own axis by `share` of that twist, as a forearm pronates and
// supinates with its hand, so the wrist's skin does not wring. The joints do not move.
void shareForearmTwist(RigPose& pose, int side, double share) noexcept;

class IkSolver {
 public:
  IkSolver(const Rig& rig, const IkConfig& cfg = {});
  // The avatar's pose for one source frame (normalised; see pose.hpp). `sourceScale` maps source
  // metres to avatar metres (<= 0: from this frame's hips -> head distance).
  const RigPose& solve(const PoseFrame& src, double sourceScale = 0) noexcept;
  const RigPose& last() const { return m_pose; }
  void reset() { m_have = false; }
  const Rig& rig() const { return m_rig; }

 private:
  Rig m_rig;
  IkConfig m_cfg;
  RigPose m_pose, m_prev;
  bool m_have = false;
};

}  // namespace animator::motion
