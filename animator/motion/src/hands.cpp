#include "animator/motion/hands.hpp"

#include <algorithm>
#include <cmath>

namespace animator::motion {
using Eigen::AngleAxisd;
using Eigen::Quaterniond;
using Eigen::Vector3d;

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
// Joint limits (degrees): the knuckle, the middle and the last joint; the thumb's own.
constexpr double kFlexMin[2][3] = {{-15, 0, 0}, {-20, 0, 0}};
constexpr double kFlexMax[2][3] = {{90, 105, 80}, {60, 70, 80}};
constexpr double kSpreadMax = 40;
constexpr int kIterations = 16;

// The signed angle about `axis` from a to b, both projected onto the plane normal to it.
double angleAbout(const Vector3d& axis, const Vector3d& a, const Vector3d& b) {
  const Vector3d pa = a - a.dot(axis) * axis, pb = b - b.dot(axis) * axis;
  if (pa.norm() < 1e-9 || pb.norm() < 1e-9) return 0;
  return std::atan2(axis.dot(pa.cross(pb)), pa.dot(pb));
}
}  // namespace

Vector3d ViolinGeometry::stringPoint(int string, double fromBridge) const {
  const double u = std::clamp(fromBridge, 0.0, 1.0);
  const double across = (1.5 - std::clamp(string, 0, 3)) / 1.5;  // G +1 .. E -1
  const double spread = bridgeSpread + u * (nutSpread - bridgeSpread);
  return Vector3d(across * spread, bridgeY + u * (nutY - bridgeY), bridgeZ + u * (nutZ - bridgeZ));
}

double ViolinGeometry::fingerboardTop(double y) const {
  const double u = std::clamp((y - bridgeY) / (nutY - bridgeY), 0.0, 1.0);
  return bridgeZ + u * (nutZ - bridgeZ) - fingerboardClearance;
}

void fields(duet::config::Visitor& v, HandConfig& c) {
  v.number("pressMetres", c.pressMetres, {0, 0.01}, "a stopped string is pressed this far below its line");
  v.number("hoverMetres", c.hoverMetres, {0, 0.05}, "lifted fingers stay this far above their places");
  v.number("pressLeadSeconds", c.pressLeadSeconds, {0, 0.3}, "a finger lands this long before its note's onset");
  v.number("knuckleOut", c.knuckleOut, {0, 0.08}, "the knuckle line: this far beside the neck's centre (toward the G string) ...");
  v.number("knuckleUp", c.knuckleUp, {0, 0.15}, "... at this height in the violin's frame ...");
  v.number("knuckleAlong", c.knuckleAlong, {-0.05, 0.05}, "... and this far along the neck from the position's middle stop, ...");
  v.number("handFollow", c.handFollow, {0, 1}, "... moved this share of the way to put the playing finger's knuckle at its stop");
  v.number("vibratoMinSeconds", c.vibratoMinSeconds, {0.05, 10}, "notes at least this long get vibrato ...");
  v.number("vibratoMetres", c.vibratoMetres, {0, 0.01}, "... rocking this far along the string ...");
  v.number("vibratoHz", c.vibratoHz, {1, 12}, "... at this rate, ...");
  v.number("vibratoDelaySeconds", c.vibratoDelaySeconds, {0, 2}, "... starting this long into the note, ...");
  v.number("vibratoRampSeconds", c.vibratoRampSeconds, {0.01, 2}, "... growing over this (and fading over half of it before the note ends)");
  v.number("bowChangeFlexDegrees", c.bowChangeFlexDegrees, {0, 45}, "the bow fingers' extra flexion at a bow change");
  v.number("bowPronationDegrees", c.bowPronationDegrees, {0, 60}, "the bow hand's fingers lean this far toward the tip");
  v.number("gripDepth", c.gripDepth, {0, 0.05}, "the stick passes this far under the middle finger's middle joint ...");
  v.number("gripAlong", c.gripAlong, {0, 0.1}, "... this far up the stick from the frog");
}

HandPoser::HandPoser(const Rig& rig, const HandConfig& cfg, const ViolinGeometry& geo) : m_rig(rig), m_cfg(cfg), m_geo(geo) {}

Vector3d HandPoser::fingertip(const RigPose& pose, int side, int finger) const {
  const auto d = static_cast<std::size_t>(fingerBone(side, finger, 2));
  return pose.head[d] + pose.rotation[d] * (m_rig.fingerTip[static_cast<std::size_t>(side * kFingers + finger)] - m_rig.rest[d]);
}

void HandPoser::solveFinger(RigPose& pose, int side, int finger, const Vector3d& target) const noexcept {
  const Bone hand = side == 0 ? kBLHand : kBRHand;
  const Quaterniond qh = pose.rotation[hand];
  std::array<std::size_t, 3> b{};
  for (int j = 0; j < 3; ++j) b[static_cast<std::size_t>(j)] = static_cast<std::size_t>(fingerBone(side, finger, j));
  const Vector3d tipRest = m_rig.fingerTip[static_cast<std::size_t>(side * kFingers + finger)];
  // The finger's hinge in the hand's rest frame: across its direction and the palm's normal.
  const Vector3d palm(0, -1, 0);
  const Vector3d dir = (tipRest - m_rig.rest[b[0]]).normalized();
  const Vector3d hinge = dir.cross(palm).normalized();
  const int kind = finger == 0 ? 1 : 0;
  double flex[3] = {0, 0, 0}, spread = 0;
  auto pose3 = [&] {
    Quaterniond q = qh * Quaterniond(AngleAxisd(spread, palm)) * Quaterniond(AngleAxisd(flex[0], hinge));
    pose.rotation[b[0]] = q;
    for (int j = 1; j < 3; ++j) {
      pose.head[b[static_cast<std::size_t>(j)]] =
          pose.head[b[static_cast<std::size_t>(j - 1)]] + q * (m_rig.rest[b[static_cast<std::size_t>(j)]] - m_rig.rest[b[static_cast<std::size_t>(j - 1)]]);
      q = q * Quaterniond(AngleAxisd(flex[j], hinge));
      pose.rotation[b[static_cast<std::size_t>(j)]] = q;
    }
  };
  auto tip = [&] { return Vector3d(pose.head[b[2]] + pose.rotation[b[2]] * (tipRest - m_rig.rest[b[2]])); };
  // Start curled (a natural hand), then descend.
  flex[0] = 25 * kDeg;
  flex[1] = 35 * kDeg;
  flex[2] = 20 * kDeg;
  pose3();
  if (!target.allFinite()) return;
  for (int it = 0; it < kIterations; ++it) {
    for (int j = 2; j >= 0; --j) {
      const auto bj = b[static_cast<std::size_t>(j)];
      // The hinge in the world: turned by the bones before this joint.
      const Quaterniond parent = j == 0 ? Quaterniond(qh * Quaterniond(AngleAxisd(spread, palm))) : pose.rotation[b[static_cast<std::size_t>(j - 1)]];
      const Vector3d axis = (parent * hinge).normalized();
      flex[j] = std::clamp(flex[j] + angleAbout(axis, tip() - pose.head[bj], target - pose.head[bj]), kFlexMin[kind][j] * kDeg,
                           kFlexMax[kind][j] * kDeg);
      pose3();
    }
    const Vector3d axis = (qh * palm).normalized();
    spread = std::clamp(spread + angleAbout(axis, tip() - pose.head[b[0]], target - pose.head[b[0]]), -kSpreadMax * kDeg,
                        kSpreadMax * kDeg);
    pose3();
  }
}

void HandPoser::apply(RigPose& pose, InstrumentPose& inst, const LeftHand& left, double bowChange) const noexcept {
  const auto& V = inst.violin;
  const Eigen::Matrix3d rv = V.rotation();
  // The left hand: its rest axes (x wrist -> knuckles, y the back of the hand, z toward the
  // index) to the violin's z (up out of the top), x (the G side) and y (the scroll).
  Eigen::Matrix3d m;
  m.col(0) = Vector3d::UnitZ();
  m.col(1) = Vector3d::UnitX();
  m.col(2) = Vector3d::UnitY();
  const Quaterniond qHand = Quaterniond(rv * m).normalized();
  const int s = std::clamp(left.stop.string, 0, 3);
  // The middle of the position's stops, continuous in the hand's (eased) semitones.
  const double yMid = m_geo.bridgeY + (m_geo.nutY - m_geo.bridgeY) * std::pow(2.0, -(left.handSemitones + 2.5) / 12.0);
  Vector3d knucklesRest = Vector3d::Zero();
  for (int f = 1; f < kFingers; ++f) knucklesRest += m_rig.rest[fingerBone(0, f, 0)] / 4.0;
  // The hand leans toward the playing finger: its knuckle toward its stop (the stops of a
  // position span more of the neck than the knuckles do).
  const double y0 = yMid + m_cfg.knuckleAlong;
  // The lean toward a note's finger, from the middle of that note's own position.
  auto leanFor = [&](const Stop& st) {
    if (st.finger <= 0 || st.finger >= kFingers) return 0.0;
    const double offset = (m_rig.rest[fingerBone(0, st.finger, 0)] - knucklesRest).z();  // rest z: along the neck
    const double toward = m_geo.stop(std::clamp(st.string, 0, 3), st.semitones).y() - offset;
    const double own = m_geo.bridgeY + (m_geo.nutY - m_geo.bridgeY) * std::pow(2.0, -(positionBase(st.position) + 2.5) / 12.0) +
                       m_cfg.knuckleAlong;
    return std::clamp(m_cfg.handFollow, 0.0, 1.0) * (toward - own);
  };
  // Eased toward the next note's finger before it lands.
  const double w = std::clamp(left.toNext, 0.0, 1.0);
  const double yKnuckles = y0 + (1 - w) * leanFor(left.stop) + w * leanFor(left.next);
  const Vector3d knucklesV(m_cfg.knuckleOut, yKnuckles, m_cfg.knuckleUp);
  const Vector3d wrist = V * knucklesV - qHand * (knucklesRest - m_rig.rest[kBLHand]);
  placeArm(m_rig, pose, 0, wrist, pose.head[kBLLowerArm], qHand);
  // The fingers: the playing one to its stop (pressed, rocking on a long note), the others
  // above their places on the same string, the thumb under the neck.
  const Vector3d alongString = (V.linear() * Vector3d::UnitY()).normalized();
  const Vector3d up = (V.linear() * Vector3d::UnitZ()).normalized();
  static const int nominal[kFingers] = {0, 0, 2, 3, 5};
  const int base = static_cast<int>(std::lround(left.handSemitones));
  for (int f = 1; f < kFingers; ++f) {
    const bool playing = left.stop.finger == f;
    const int n = playing ? left.stop.semitones : base + nominal[f];
    Vector3d target = V * m_geo.stop(s, n);
    if (playing && left.pressed) target += -m_cfg.pressMetres * up - left.vibrato * alongString;
    else target += m_cfg.hoverMetres * up;
    solveFinger(pose, 0, f, target);
  }
  const Vector3d thumbV(0.013, m_geo.stop(s, base + 1).y(), m_geo.nutZ - 0.030);
  solveFinger(pose, 0, 0, V * thumbV);
  // The right hand: over the stick at the frog, pronated toward the tip; the bow re-bound
  // through the grip (the hand and the stick's aim at the contact depend on each other: three
  // passes).
  const double extra = std::clamp(bowChange, 0.0, 1.0) * m_cfg.bowChangeFlexDegrees * kDeg;
  static const double curl[kFingers][3] = {{20, 35, 30}, {40, 55, 25}, {45, 70, 30}, {45, 75, 35}, {60, 60, 20}};
  const Vector3d palm(0, -1, 0);
  {
    // The grip in the hand's frame: under the middle finger's middle joint, its knuckle bent.
    const Vector3d k = m_rig.rest[kBRMiddleProximal] - m_rig.rest[kBRHand];
    const Vector3d tipRest = m_rig.fingerTip[static_cast<std::size_t>(kFingers + 2)];
    const Vector3d hinge = (tipRest - m_rig.rest[kBRMiddleProximal]).normalized().cross(palm).normalized();
    const AngleAxisd bend(curl[2][0] * kDeg + extra, hinge);
    const Vector3d gripLocal = k + bend * (m_rig.rest[kBRMiddleIntermediate] - m_rig.rest[kBRMiddleProximal]) + bend * (m_cfg.gripDepth * palm);
    const Vector3d vz = (V.linear() * Vector3d::UnitZ()).normalized();
    Vector3d by = (inst.bow.linear() * Vector3d::UnitY()).normalized();
    Vector3d grip = inst.bow.translation();
    const double tilt = m_cfg.bowPronationDegrees * kDeg;
    // The bow's x (its hair's side) toward the strings: against the top plate's normal.
    auto hairSide = [&](const Vector3d& y) {
      const Vector3d x = -(vz - vz.dot(y) * y);
      return x.norm() > 1e-9 ? Vector3d(x.normalized()) : Vector3d(y.unitOrthogonal());
    };
    for (int it = 0; it < 3; ++it) {
      const Vector3d bx = hairSide(by);
      const Vector3d bz = bx.cross(by);
      // The back of the hand away from the strings (the palm on the stick), the index toward
      // the tip, the fingers over the stick's far side, leaning toward the tip.
      const Vector3d fingers = std::cos(tilt) * bz + std::sin(tilt) * by;
      const Vector3d index = std::cos(tilt) * by - std::sin(tilt) * bz;
      Eigen::Matrix3d r;
      r.col(0) = -fingers;  // the right hand's rest x runs from the knuckles to the wrist
      r.col(1) = -bx;       // the back of the hand
      r.col(2) = index;
      const Quaterniond q = Quaterniond(r).normalized();
      if (!q.coeffs().allFinite()) break;
      pose.rotation[kBRHand] = q;
      grip = pose.head[kBRHand] + q * gripLocal;
      const Vector3d toContact = inst.contact - grip;
      if (toContact.norm() < 1e-6) break;
      by = toContact.normalized();
    }
    const Vector3d bx = hairSide(by);
    Eigen::Matrix3d br;
    br.col(0) = bx;
    br.col(1) = by;
    br.col(2) = bx.cross(by);
    inst.bow = Eigen::Translation3d(grip - m_cfg.gripAlong * by) * Quaterniond(br).normalized();
    shareForearmTwist(pose, 1, 0.75);  // the forearm pronates with the bow hand
  }
  const Bone rh = kBRHand;
  for (int f = 0; f < kFingers; ++f) {
    const auto b0 = static_cast<std::size_t>(fingerBone(1, f, 0));
    const Vector3d tipRest = m_rig.fingerTip[static_cast<std::size_t>(kFingers + f)];
    const Vector3d hinge = (tipRest - m_rig.rest[b0]).normalized().cross(palm).normalized();
    Quaterniond q = pose.rotation[rh];
    for (int j = 0; j < 3; ++j) {
      const auto bj = static_cast<std::size_t>(fingerBone(1, f, j));
      if (j > 0) {
        const auto bp = static_cast<std::size_t>(fingerBone(1, f, j - 1));
        pose.head[bj] = pose.head[bp] + q * (m_rig.rest[bj] - m_rig.rest[bp]);
      } else {
        pose.head[bj] = pose.head[rh] + pose.rotation[rh] * (m_rig.rest[bj] - m_rig.rest[rh]);
      }
      q = q * Quaterniond(AngleAxisd(curl[f][j] * kDeg + (j == 0 && f > 0 ? extra : 0.0), hinge));
      pose.rotation[bj] = q;
    }
  }
}

}  // namespace animator::motion
