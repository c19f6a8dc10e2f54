#include "animator/motion/ik.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>
#include <utility>

namespace animator::motion {
namespace {
using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;
double rad(double deg) { return deg * kPi / 180.0; }

bool finite(const Vector3d& v) { return v.allFinite(); }
Vector3d unitOr(const Vector3d& v, const Vector3d& fallback) {
  const double n = v.norm();
  return n > 1e-9 && std::isfinite(n) ? Vector3d(v / n) : fallback;
}
Vector3d anyPerpendicular(const Vector3d& u) {
  const Vector3d t = std::abs(u.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  return unitOr(u.cross(t), Vector3d::UnitZ());
}
// Orthonormal frame with X along x and Y as close to y as possible.
Matrix3d frame(const Vector3d& x, const Vector3d& y) {
  const Vector3d X = unitOr(x, Vector3d::UnitX());
  Vector3d Y = y - y.dot(X) * X;
  Y = Y.norm() > 1e-9 ? Vector3d(Y.normalized()) : anyPerpendicular(X);
  Matrix3d m;
  m.col(0) = X;
  m.col(1) = Y;
  m.col(2) = X.cross(Y);
  return m;
}
Quaterniond between(const Matrix3d& to, const Matrix3d& from) { return Quaterniond(Matrix3d(to * from.transpose())).normalized(); }
Quaterniond turn(const Vector3d& from, const Vector3d& to) {
  const Vector3d a = unitOr(from, Vector3d::UnitY()), b = unitOr(to, a);
  return Quaterniond::FromTwoVectors(a, b).normalized();
}
Quaterniond clampAngle(const Quaterniond& q, double maxRad) {
  Eigen::AngleAxisd aa(q);
  if (!(aa.angle() > maxRad)) return q;
  return Quaterniond(Eigen::AngleAxisd(maxRad, aa.axis()));
}
}  // namespace

Rig Rig::standard() {
  Rig r;
  auto set = [&](Bone b, Bone up, double x, double y, double z) {
    r.rest[b] = Vector3d(x, y, z);
    r.parent[b] = up;
  };
  set(kBHips, kBHips, 0, 0.95, 0);
  r.parent[kBHips] = -1;
  set(kBSpine, kBHips, 0, 1.06, 0);
  set(kBChest, kBSpine, 0, 1.22, 0);
  set(kBNeck, kBChest, 0, 1.44, 0);
  set(kBHead, kBNeck, 0, 1.54, 0.01);
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;
    const Bone sh = side == 0 ? kBLShoulder : kBRShoulder, up = side == 0 ? kBLUpperArm : kBRUpperArm,
               lo = side == 0 ? kBLLowerArm : kBRLowerArm, ha = side == 0 ? kBLHand : kBRHand,
               ul = side == 0 ? kBLUpperLeg : kBRUpperLeg, ll = side == 0 ? kBLLowerLeg : kBRLowerLeg,
               ft = side == 0 ? kBLFoot : kBRFoot;
    set(sh, kBChest, s * 0.03, 1.40, 0);
    set(up, sh, s * 0.18, 1.40, 0);
    set(lo, up, s * 0.46, 1.40, 0);
    set(ha, lo, s * 0.71, 1.40, 0);
    set(ul, kBHips, s * 0.09, 0.92, 0);
    set(ll, ul, s * 0.09, 0.50, 0);
    set(ft, ll, s * 0.09, 0.08, 0);
  }
  r.leftHandTail = Vector3d(0.89, 1.40, 0);
  r.rightHandTail = Vector3d(-0.89, 1.40, 0);
  // The fingers, palms down (-y) and thumbs forward (+z): the knuckles 8-9 cm from the wrist,
  // across the palm in z; phalanges of an adult's hand (the middle finger's tip at the hand's
  // tail). The thumb leaves the wrist forward and out.
  struct F { double x, z, l0, l1, l2; };
  static const F fingers[4] = {{0.085, 0.027, 0.039, 0.023, 0.019}, {0.090, 0.008, 0.044, 0.026, 0.020},
                               {0.086, -0.011, 0.041, 0.025, 0.019}, {0.078, -0.028, 0.031, 0.019, 0.017}};
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;
    const Bone hand = side == 0 ? kBLHand : kBRHand;
    const Vector3d w = r.rest[hand];
    const Vector3d thumb[4] = {w + Vector3d(s * 0.015, -0.010, 0.020), w + Vector3d(s * 0.050, -0.014, 0.043),
                               w + Vector3d(s * 0.078, -0.016, 0.056), w + Vector3d(s * 0.101, -0.017, 0.065)};
    for (int j = 0; j < 3; ++j) set(fingerBone(side, 0, j), j == 0 ? hand : fingerBone(side, 0, j - 1), thumb[j].x(), thumb[j].y(), thumb[j].z());
    r.fingerTip[static_cast<std::size_t>(side * kFingers)] = thumb[3];
    for (int f = 1; f < kFingers; ++f) {
      const F& d = fingers[f - 1];
      double x = d.x;
      const double len[3] = {d.l0, d.l1, d.l2};
      for (int j = 0; j < 3; ++j) {
        set(fingerBone(side, f, j), j == 0 ? hand : fingerBone(side, f, j - 1), w.x() + s * x, w.y(), d.z);
        x += len[j];
      }
      r.fingerTip[static_cast<std::size_t>(side * kFingers + f)] = Vector3d(w.x() + s * x, w.y(), d.z);
    }
  }
  r.headTail = Vector3d(0, 1.72, 0.01);
  return r;
}

TwoBone solveTwoBone(const Vector3d& S, const Vector3d& target, const Vector3d& pole, const Vector3d& defaultPole,
                     double a, double b, const IkConfig& cfg) {
  TwoBone out;
  a = std::isfinite(a) ? std::max(a, 1e-6) : 1e-6;
  b = std::isfinite(b) ? std::max(b, 1e-6) : 1e-6;
  const double L = a + b;
  const Vector3d D = finite(target) ? Vector3d(target - S) : Vector3d::Zero();
  const double d = D.norm();
  const Vector3d defDir = unitOr(defaultPole - S, -Vector3d::UnitY());
  const Vector3d u = unitOr(D, anyPerpendicular(defDir));
  // Reach: soft near full extension, never beyond it, never closer than the elbow limit allows.
  double reach = d;
  const double softStart = L * (1.0 - std::clamp(cfg.softness, 0.0, 0.5));
  if (cfg.softness > 0 && d > softStart) reach = softStart + (L - softStart) * (1.0 - std::exp(-(d - softStart) / (L - softStart)));
  const double maxFlex = rad(std::clamp(cfg.maxElbowDegrees, 0.0, 179.0));
  const double minReach = std::sqrt(std::max(0.0, a * a + b * b + 2 * a * b * std::cos(maxFlex)));
  reach = std::clamp(reach, std::max(minReach, 1e-6), L);
  const double cosA = std::clamp((a * a + reach * reach - b * b) / (2 * a * reach), -1.0, 1.0);
  const double sinA = std::sqrt(std::max(0.0, 1.0 - cosA * cosA));
  // Bend toward the pole, off the shoulder -> wrist line; else toward the default pole.
  auto inPlane = [&](const Vector3d& p) {
    const Vector3d q = finite(p) ? Vector3d(p - S) : Vector3d::Zero();
    return Vector3d(q - q.dot(u) * u);
  };
  Vector3d v = inPlane(pole);
  if (v.norm() < 1e-4 * std::max(1.0, (pole - S).norm()) || !finite(v)) {
    out.usedDefaultSwivel = true;
    v = inPlane(defaultPole);
    if (v.norm() < 1e-9 || !finite(v)) v = anyPerpendicular(u);
  }
  v.normalize();
  out.elbow = S + a * (cosA * u + sinA * v);
  out.wrist = S + reach * u;
  out.hinge = unitOr(u.cross(v), anyPerpendicular(u));
  return out;
}

void forwardKinematics(const Rig& rig, RigPose& pose, int first) noexcept {
  for (int b = std::max(1, first); b < kBoneCount; ++b) {
    const int par = rig.parent[b];
    if (par < 0) continue;
    pose.head[b] = pose.head[par] + pose.rotation[par] * (rig.rest[b] - rig.rest[par]);
  }
}

namespace {
// The elbow's default pole: below and behind the shoulder, in the chest's frame.
Vector3d defaultPoleOf(const Vector3d& shoulder, const Quaterniond& chest, double upperLength) {
  return shoulder + chest * Vector3d(0, -1, -0.5) * upperLength;
}
// The upper and lower arm's rotations that lay the rest arm onto a solved two-bone chain from
// the shoulder S: bone axis to the new bone, rest hinge to the new hinge. The one rule the
// solver's arms and placeArm() share.
std::pair<Quaterniond, Quaterniond> armRotations(const Rig& R, int side, const Vector3d& S, const TwoBone& tb) {
  const Bone up = side == 0 ? kBLUpperArm : kBRUpperArm, lo = side == 0 ? kBLLowerArm : kBRLowerArm,
             ha = side == 0 ? kBLHand : kBRHand;
  const Vector3d restAxisU = R.rest[lo] - R.rest[up], restAxisL = R.rest[ha] - R.rest[lo];
  const Vector3d restHinge = unitOr(restAxisU.cross(Vector3d(0, -1, -0.5)), anyPerpendicular(restAxisU));
  return {between(frame(tb.elbow - S, tb.hinge), frame(restAxisU, restHinge)),
          between(frame(tb.wrist - tb.elbow, tb.hinge), frame(restAxisL, restHinge))};
}
}  // namespace

namespace {
// The twist part (about `axis`) of a rotation: its swing-twist decomposition.
Quaterniond twistAbout(const Quaterniond& q, const Vector3d& axis) {
  const Vector3d r(q.x(), q.y(), q.z());
  const Vector3d p = r.dot(axis) * axis;
  Quaterniond t(q.w(), p.x(), p.y(), p.z());
  if (t.norm() < 1e-9) return Quaterniond::Identity();
  t.normalize();
  return t;
}
}  // namespace

double forearmTwistDegrees(const RigPose& pose, int side) noexcept {
  const Bone lo = side == 0 ? kBLLowerArm : kBRLowerArm, ha = side == 0 ? kBLHand : kBRHand;
  const Vector3d axis = unitOr(pose.head[ha] - pose.head[lo], Vector3d::UnitX());
  const Quaterniond t = twistAbout(pose.rotation[ha] * pose.rotation[lo].conjugate(), axis);
  return 2 * std::acos(std::clamp(std::abs(t.w()), 0.0, 1.0)) * 180 / M_PI;
}

void shareForearmTwist(RigPose& pose, int side, double share) noexcept {
  const Bone lo = side == 0 ? kBLLowerArm : kBRLowerArm, ha = side == 0 ? kBLHand : kBRHand;
  const Vector3d d = pose.head[ha] - pose.head[lo];
  if (!(d.norm() > 1e-9)) return;
  const Quaterniond t = twistAbout(pose.rotation[ha] * pose.rotation[lo].conjugate(), d.normalized());
  const Quaterniond part = Quaterniond::Identity().slerp(std::clamp(share, 0.0, 1.0), t);
  if (part.coeffs().allFinite()) pose.rotation[lo] = (part * pose.rotation[lo]).normalized();
}

void placeArm(const Rig& R, RigPose& pose, int side, const Vector3d& wrist, const Vector3d& pole, const Quaterniond& hand,
              const IkConfig& cfg) noexcept {
  const Bone up = side == 0 ? kBLUpperArm : kBRUpperArm, lo = side == 0 ? kBLLowerArm : kBRLowerArm,
             ha = side == 0 ? kBLHand : kBRHand;
  const double a = R.length(lo, up), b = R.length(ha, lo);
  const Vector3d S = pose.head[up];
  const TwoBone tb = solveTwoBone(S, wrist, pole, defaultPoleOf(S, pose.rotation[kBChest], a), a, b, cfg);
  const auto [qu, ql] = armRotations(R, side, S, tb);
  if (!qu.coeffs().allFinite() || !ql.coeffs().allFinite() || !hand.coeffs().allFinite()) return;
  pose.rotation[up] = qu;
  pose.rotation[lo] = ql;
  pose.rotation[ha] = hand.normalized();
  for (int f = 0; f < kFingers; ++f)
    for (int j = 0; j < 3; ++j) pose.rotation[fingerBone(side, f, j)] = pose.rotation[ha];
  pose.head[lo] = pose.head[up] + qu * (R.rest[lo] - R.rest[up]);
  pose.head[ha] = pose.head[lo] + ql * (R.rest[ha] - R.rest[lo]);
  shareForearmTwist(pose, side, 0.75);
  forwardKinematics(R, pose, fingerBone(side, 0, 0));
}

IkSolver::IkSolver(const Rig& rig, const IkConfig& cfg) : m_rig(rig), m_cfg(cfg) {
  for (auto& q : m_pose.rotation) q.setIdentity();
  for (int b = 0; b < kBoneCount; ++b) m_pose.head[b] = rig.rest[b];
  m_prev = m_pose;
}

const RigPose& IkSolver::solve(const PoseFrame& src, double sourceScale) noexcept {
  const Rig& R = m_rig;
  std::array<Quaterniond, kBoneCount> q;
  for (auto& x : q) x.setIdentity();
  // Scale: avatar metres per source metre.
  double s = sourceScale;
  if (!(s > 0) || !std::isfinite(s)) {
    const double srcH = (src[kHead] - src[kHips]).norm(), avH = (R.rest[kBHead] - R.rest[kBHips]).norm();
    s = srcH > 1e-6 && std::isfinite(srcH) ? avH / srcH : 1.0;
  }
  // Torso: hips from the hip line and the spine, chest from the shoulder line and the spine.
  q[kBHips] = between(frame(src[kLHip] - src[kRHip], src[kSpine] - src[kHips]),
                      frame(R.rest[kBLUpperLeg] - R.rest[kBRUpperLeg], R.rest[kBSpine] - R.rest[kBHips]));
  q[kBChest] = between(frame(src[kLShoulder] - src[kRShoulder], src[kNeck] - src[kSpine]),
                       frame(R.rest[kBLUpperArm] - R.rest[kBRUpperArm], R.rest[kBNeck] - R.rest[kBSpine]));
  q[kBSpine] = q[kBHips].slerp(0.5, q[kBChest]);
  q[kBNeck] = turn(q[kBChest] * (R.rest[kBHead] - R.rest[kBNeck]), src[kHead] - src[kNeck]) * q[kBChest];
  q[kBHead] = q[kBNeck];
  // Positions of the torso by forward kinematics from the hips.
  std::array<Vector3d, kBoneCount> p;
  p[kBHips] = Vector3d(src[kHips].x() * s, R.rest[kBHips].y(), src[kHips].z() * s);
  if (!finite(p[kBHips])) p[kBHips] = R.rest[kBHips];
  auto fk = [&](Bone b) {
    const int par = R.parent[b];
    p[b] = p[par] + q[par] * (R.rest[b] - R.rest[par]);
  };
  for (Bone b : {kBSpine, kBChest, kBNeck, kBHead}) fk(b);
  // Arms.
  for (int side = 0; side < 2; ++side) {
    const Bone sh = side == 0 ? kBLShoulder : kBRShoulder, up = side == 0 ? kBLUpperArm : kBRUpperArm,
               lo = side == 0 ? kBLLowerArm : kBRLowerArm, ha = side == 0 ? kBLHand : kBRHand;
    const Joint jS = side == 0 ? kLShoulder : kRShoulder, jE = side == 0 ? kLElbow : kRElbow,
                jW = side == 0 ? kLWrist : kRWrist;
    fk(sh);
    const Vector3d restClav = q[kBChest] * (R.rest[up] - R.rest[sh]);
    q[sh] = clampAngle(turn(restClav, src[jS] - src[kThorax]), rad(m_cfg.clavicleMaxDegrees)) * q[kBChest];
    fk(up);
    const double a = R.length(lo, up), b = R.length(ha, lo);
    const double sa = (src[jE] - src[jS]).norm(), sb = (src[jW] - src[jE]).norm();
    const double ratio = sa + sb > 1e-6 && std::isfinite(sa + sb) ? (a + b) / (sa + sb) : s;
    const Vector3d S = p[up];
    const Vector3d target = S + (src[jW] - src[jS]) * ratio;
    Vector3d pole = S + (src[jE] - src[jS]) * ratio;
    const Vector3d defaultPole = defaultPoleOf(S, q[kBChest], a);
    // A nearly straight source arm says little about the swivel: blend toward the default.
    const Vector3d u1 = unitOr(src[jE] - src[jS], Vector3d::UnitX()), u2 = unitOr(src[jW] - src[jE], u1);
    const double bend = std::acos(std::clamp(u1.dot(u2), -1.0, 1.0));
    const double st = rad(m_cfg.straightDegrees);
    const double w = st > 0 ? std::clamp((bend - st) / st, 0.0, 1.0) : 1.0;
    if (w < 1.0) {
      const Vector3d dir = unitOr(target - S, u1);
      auto perp = [&](const Vector3d& x) { return Vector3d((x - S) - (x - S).dot(dir) * dir); };
      const Vector3d vs = unitOr(perp(pole), Vector3d::Zero()), vd = unitOr(perp(defaultPole), Vector3d::Zero());
      pole = S + (w * vs + (1 - w) * vd) * a;
    }
    const TwoBone tb = solveTwoBone(S, target, pole, defaultPole, a, b, m_cfg);
    std::tie(q[up], q[lo]) = armRotations(R, side, S, tb);
    q[ha] = q[lo];
    // The fingers move with the hand here (a HandPoser bends them afterwards).
    for (int f = 0; f < kFingers; ++f)
      for (int j = 0; j < 3; ++j) q[fingerBone(side, f, j)] = q[ha];
  }
  // Legs: thighs along the source, shins hanging.
  for (int side = 0; side < 2; ++side) {
    const Bone ul = side == 0 ? kBLUpperLeg : kBRUpperLeg, ll = side == 0 ? kBLLowerLeg : kBRLowerLeg,
               ft = side == 0 ? kBLFoot : kBRFoot;
    const Joint jH = side == 0 ? kLHip : kRHip, jK = side == 0 ? kLKnee : kRKnee;
    q[ul] = turn(q[kBHips] * (R.rest[ll] - R.rest[ul]), src[jK] - src[jH]) * q[kBHips];
    q[ll] = turn(q[ul] * (R.rest[ft] - R.rest[ll]), -Vector3d::UnitY()) * q[ul];
    q[ft] = q[ll];
  }
  // Continuity, smoothing and the per-frame cap; non-finite results keep the previous frame.
  for (int b = 0; b < kBoneCount; ++b) {
    Quaterniond x = q[b];
    if (!x.coeffs().allFinite()) x = m_have ? m_pose.rotation[b] : Quaterniond::Identity();
    if (m_have) {
      const Quaterniond& prev = m_pose.rotation[b];
      if (x.dot(prev) < 0) x.coeffs() = -x.coeffs();
      if (m_cfg.smoothing < 1.0) x = prev.slerp(std::clamp(m_cfg.smoothing, 0.0, 1.0), x);
      if (m_cfg.maxDegreesPerFrame > 0) {
        const Quaterniond delta = x * prev.conjugate();
        x = clampAngle(delta, rad(m_cfg.maxDegreesPerFrame)) * prev;
      }
    }
    q[b] = x.normalized();
  }
  if (m_have && m_cfg.smoothing < 1.0) p[kBHips] = m_pose.head[kBHips] + m_cfg.smoothing * (p[kBHips] - m_pose.head[kBHips]);
  m_prev = m_pose;
  m_pose.rotation = q;
  m_pose.head[kBHips] = p[kBHips];
  for (int b = 1; b < kBoneCount; ++b) {  // parents come before children in Bone's order
    const int par = R.parent[b];
    m_pose.head[b] = m_pose.head[par] + q[par] * (R.rest[b] - R.rest[par]);
  }
  m_have = true;
  return m_pose;
}

}  // namespace animator::motion
