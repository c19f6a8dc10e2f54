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

// The humanoid bones the binder drives, named as VRM's humanoid map names them.
enum Bone : int {
  kBHips, kBSpine, kBChest, kBNeck, kBHead,
  kBLShoulder, kBLUpperArm, kBLLowerArm, kBLHand,
  kBRShoulder, kBRUpperArm, kBRLowerArm, kBRHand,
  kBLUpperLeg, kBLLowerLeg, kBLFoot, kBRUpperLeg, kBRLowerLeg, kBRFoot, kBoneCount
};
inline constexpr std::array<const char*, kBoneCount> kBoneNames = {
    "hips", "spine", "chest", "neck", "head",
    "leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
    "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg", "rightFoot"};

// An avatar's skeleton in its rest pose: each bone's head (joint) position in the avatar's
// space (metres, y up, facing +z, its left at +x) and its parent. A bone's tail is its child's
// head; the hands', feet's and head's tails are given.
struct Rig {
  std::array<int, kBoneCount> parent{};
  std::array<Eigen::Vector3d, kBoneCount> rest{};
  Eigen::Vector3d leftHandTail, rightHandTail, headTail;
  // The project's own avatar: an adult of 1.72 m in a T-pose.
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
