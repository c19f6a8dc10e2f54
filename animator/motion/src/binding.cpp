#include "animator/motion/binding.hpp"

#include <algorithm>
#include <cmath>

namespace animator::motion {
using Eigen::Vector3d;

namespace {
Vector3d unitOr(const Vector3d& v, const Vector3d& f) { return v.norm() > 1e-9 ? Vector3d(v.normalized()) : f; }
}  // namespace

InstrumentPose bindInstruments(const RigPose& pose, int string, const BindingConfig& cfg) {
  InstrumentPose out;
  const Vector3d shoulder = pose.head[kBLUpperArm], neck = pose.head[kBNeck];
  const Vector3d chestUp = unitOr(pose.rotation[kBChest] * Vector3d::UnitY(), Vector3d::UnitY());
  const Vector3d origin = 0.5 * (shoulder + neck) - cfg.chinOffset * chestUp;
  const Vector3d y = unitOr(pose.head[kBLHand] - origin, unitOr(pose.rotation[kBChest] * Vector3d(0.5, 0, 1), Vector3d::UnitZ()));
  // The top plate faces up (the chest's up without its part along y), tilted toward the bow.
  Vector3d z = unitOr(chestUp - chestUp.dot(y) * y, unitOr(y.cross(Vector3d::UnitX()), Vector3d::UnitY()));
  z = Eigen::AngleAxisd(-cfg.tiltDegrees * M_PI / 180.0, y) * z;
  const Vector3d x = y.cross(z);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  out.violin = Eigen::Translation3d(origin) * Eigen::Quaterniond(r).normalized();
  // The contact point on the played string; the bow from the right hand toward it.
  const double across = (std::clamp(string, 0, 3) - 1.5) / 1.5 * cfg.stringSpread;
  out.contact = out.violin * Vector3d(-across, cfg.contactAlong, cfg.stringHeight);
  const Vector3d frog = pose.head[kBRHand] + 0.05 * unitOr(pose.head[kBRHand] - pose.head[kBRLowerArm], Vector3d::UnitX());
  const Vector3d by = unitOr(out.contact - frog, Vector3d::UnitX());
  // The hair faces the string: the bow's x toward the top plate (against its normal z), made
  // perpendicular to the stick.
  Vector3d bx = unitOr(-(z - z.dot(by) * by), unitOr(by.cross(Vector3d::UnitY()), Vector3d::UnitZ()));
  Eigen::Matrix3d br;
  br.col(0) = bx;
  br.col(1) = by;
  br.col(2) = bx.cross(by);
  out.bow = Eigen::Translation3d(frog) * Eigen::Quaterniond(br).normalized();
  return out;
}

}  // namespace animator::motion
