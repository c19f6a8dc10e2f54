#include <Eigen/Geometry>
#include <cmath>

#include "animator/avatar/avatar.hpp"

namespace animator::avatar {
namespace {
using Eigen::Vector3d;
using Eigen::Vector3f;
using motion::Bone;
constexpr double kPi = 3.14159265358979323846;

Vector3d perpendicular(const Vector3d& u) {
  const Vector3d t = std::abs(u.y()) < 0.9 ? Vector3d::UnitY() : Vector3d::UnitX();
  return u.cross(t).normalized();
}

// A tapered tube from a to b with elliptic cross-sections (radii r(t) across, s * r(t) in the
// second direction), capped; skinned to `bone`, blending into `parent` over the first `blend` of
// its length so the joints bend smoothly.
void tube(Primitive& p, const Vector3d& a, const Vector3d& b, double r0, double r1, Bone bone, int parent,
          double blend = 0.2, double squash = 1.0, const Vector3d& across = Vector3d::Zero(), int sides = 12,
          int rings = 6) {
  const Vector3d axis = (b - a).normalized();
  Vector3d x = across.norm() > 0 ? Vector3d((across - across.dot(axis) * axis).normalized()) : perpendicular(axis);
  const Vector3d y = axis.cross(x);
  const auto base = static_cast<std::uint32_t>(p.vertices.size());
  for (int i = 0; i <= rings; ++i) {
    const double t = double(i) / rings;
    const Vector3d c = a + t * (b - a);
    const double r = r0 + t * (r1 - r0);
    const float wParent = parent >= 0 && t < blend ? float(0.5 * (1.0 - t / blend)) : 0.0f;
    for (int k = 0; k < sides; ++k) {
      const double ang = 2 * kPi * k / sides;
      const Vector3d dir = std::cos(ang) * x + squash * std::sin(ang) * y;
      Vertex v;
      v.position = (c + r * dir).cast<float>();
      v.normal = (std::cos(ang) * x + std::sin(ang) / squash * y).normalized().cast<float>();
      v.joints = {static_cast<std::uint16_t>(bone), static_cast<std::uint16_t>(parent >= 0 ? parent : bone), 0, 0};
      v.weights = {1.0f - wParent, wParent, 0, 0};
      p.vertices.push_back(v);
    }
  }
  for (int i = 0; i < rings; ++i)
    for (int k = 0; k < sides; ++k) {
      const std::uint32_t a0 = base + i * sides + k, a1 = base + i * sides + (k + 1) % sides;
      const std::uint32_t b0 = a0 + sides, b1 = a1 + sides;
      p.indices.insert(p.indices.end(), {a0, a1, b1, a0, b1, b0});
    }
  // Caps: a centre vertex at each end.
  for (int end = 0; end < 2; ++end) {
    Vertex v;
    v.position = (end == 0 ? a : b).cast<float>();
    v.normal = (end == 0 ? -axis : axis).cast<float>();
    const auto& ring = p.vertices[base + (end == 0 ? 0 : rings * sides)];
    v.joints = ring.joints;
    v.weights = ring.weights;
    const auto c = static_cast<std::uint32_t>(p.vertices.size());
    p.vertices.push_back(v);
    const std::uint32_t r0i = base + (end == 0 ? 0 : rings * sides);
    for (int k = 0; k < sides; ++k) {
      const std::uint32_t q0 = r0i + k, q1 = r0i + (k + 1) % sides;
      if (end == 0) p.indices.insert(p.indices.end(), {c, q1, q0});
      else p.indices.insert(p.indices.end(), {c, q0, q1});
    }
  }
}

void ellipsoid(Primitive& p, const Vector3d& c, const Vector3d& radii, Bone bone, int stacks = 10, int slices = 16) {
  const auto base = static_cast<std::uint32_t>(p.vertices.size());
  for (int i = 0; i <= stacks; ++i) {
    const double th = kPi * i / stacks;
    for (int k = 0; k <= slices; ++k) {
      const double ph = 2 * kPi * k / slices;
      const Vector3d n(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      Vertex v;
      v.position = (c + n.cwiseProduct(radii)).cast<float>();
      v.normal = n.cwiseQuotient(radii).normalized().cast<float>();
      v.joints = {static_cast<std::uint16_t>(bone), 0, 0, 0};
      v.weights = {1, 0, 0, 0};
      p.vertices.push_back(v);
    }
  }
  for (int i = 0; i < stacks; ++i)
    for (int k = 0; k < slices; ++k) {
      const std::uint32_t a0 = base + i * (slices + 1) + k, a1 = a0 + 1, b0 = a0 + slices + 1, b1 = b0 + 1;
      p.indices.insert(p.indices.end(), {a0, b0, a1, a1, b0, b1});
    }
}
}  // namespace

Avatar makeDefaultAvatar() {
  using namespace motion;
  Avatar av;
  av.rig = Rig::standard();
  const auto& R = av.rig.rest;
  Primitive skin{"skin", {0.87f, 0.67f, 0.55f, 1}, {}, {}};
  Primitive shirt{"shirt", {0.10f, 0.10f, 0.12f, 1}, {}, {}};  // a concert black
  Primitive trousers{"trousers", {0.06f, 0.06f, 0.07f, 1}, {}, {}};
  Primitive hair{"hair", {0.18f, 0.11f, 0.07f, 1}, {}, {}};
  // Torso: hips -> spine -> chest -> neck, wider across (x) than deep (z).
  tube(trousers, R[kBHips] + Vector3d(0, -0.08, 0), R[kBSpine], 0.16, 0.15, kBHips, -1, 0, 0.62, Vector3d::UnitX());
  tube(shirt, R[kBSpine], R[kBChest], 0.15, 0.17, kBSpine, kBHips, 0.3, 0.62, Vector3d::UnitX());
  tube(shirt, R[kBChest], R[kBNeck] + Vector3d(0, -0.03, 0), 0.17, 0.13, kBChest, kBSpine, 0.3, 0.62, Vector3d::UnitX());
  tube(skin, R[kBNeck] + Vector3d(0, -0.03, 0), R[kBHead] + Vector3d(0, 0.02, 0), 0.05, 0.05, kBNeck, kBChest, 0.3);
  ellipsoid(skin, R[kBHead] + Vector3d(0, 0.10, 0.01), Vector3d(0.085, 0.11, 0.095), kBHead);
  ellipsoid(hair, R[kBHead] + Vector3d(0, 0.14, -0.01), Vector3d(0.09, 0.085, 0.095), kBHead);
  for (int side = 0; side < 2; ++side) {
    const Bone sh = side ? kBRShoulder : kBLShoulder, up = side ? kBRUpperArm : kBLUpperArm,
               lo = side ? kBRLowerArm : kBLLowerArm, ha = side ? kBRHand : kBLHand,
               ul = side ? kBRUpperLeg : kBLUpperLeg, ll = side ? kBRLowerLeg : kBLLowerLeg,
               ft = side ? kBRFoot : kBLFoot;
    tube(shirt, R[sh], R[up], 0.06, 0.06, sh, kBChest, 0.3);
    tube(shirt, R[up], R[lo], 0.055, 0.045, up, sh, 0.25);
    tube(shirt, R[lo], R[ha] - 0.02 * (R[ha] - R[lo]).normalized(), 0.045, 0.035, lo, up, 0.2);
    // The hand: a flat palm from the wrist to the knuckles, wide across them, and a tube per
    // phalanx (bending with its bone, blending into the one before), rounded at the tips.
    const Vector3d wristIn = R[ha] - 0.02 * (R[ha] - R[lo]).normalized();
    Vector3d knuckles = Vector3d::Zero();
    for (int f = 1; f < kFingers; ++f) knuckles += R[fingerBone(side, f, 0)] / 4.0;
    tube(skin, wristIn, knuckles, 0.028, 0.036, ha, lo, 0.25, 0.38, Vector3d::UnitZ(), 12, 4);
    static const double radius[kFingers][3] = {
        {0.013, 0.0105, 0.0095}, {0.0095, 0.0085, 0.0078}, {0.0098, 0.0088, 0.008}, {0.0093, 0.0083, 0.0076}, {0.0083, 0.0074, 0.0068}};
    for (int f = 0; f < kFingers; ++f) {
      for (int j = 0; j < 3; ++j) {
        const Bone b = fingerBone(side, f, j);
        const Vector3d from = R[b];
        const Vector3d to = j < 2 ? R[fingerBone(side, f, j + 1)] : av.rig.fingerTip[static_cast<std::size_t>(side * kFingers + f)];
        const double r1 = j < 2 ? radius[f][j + 1] : 0.85 * radius[f][j];
        tube(skin, from, to, radius[f][j], r1, b, j == 0 ? static_cast<int>(ha) : static_cast<int>(fingerBone(side, f, j - 1)), 0.3,
             0.85, Vector3d::UnitZ(), 8, 3);
      }
      const Vector3d tip = av.rig.fingerTip[static_cast<std::size_t>(side * kFingers + f)];
      const double rt = 0.85 * radius[f][2];
      ellipsoid(skin, tip, Vector3d(rt, 0.85 * rt, rt), fingerBone(side, f, 2), 5, 8);
    }
    tube(trousers, R[ul], R[ll], 0.075, 0.055, ul, kBHips, 0.2);
    tube(trousers, R[ll], R[ft], 0.055, 0.04, ll, ul, 0.2);
    tube(shirt, R[ft] + Vector3d(0, -0.04, -0.03), R[ft] + Vector3d(0, -0.05, 0.17), 0.04, 0.035, ft, ll, 0.0, 0.6,
         Vector3d::UnitX());
  }
  av.body = {skin, shirt, trousers, hair};
  // The violin, in its frame: y toward the scroll, x across the top plate, z out of the top.
  Primitive wood{"wood", {0.55f, 0.25f, 0.08f, 1}, {}, {}};
  Primitive ebony{"ebony", {0.05f, 0.04f, 0.04f, 1}, {}, {}};
  ellipsoid(wood, Vector3d(0, 0.09, 0.02), Vector3d(0.10, 0.09, 0.02), kBHips);    // lower bout
  ellipsoid(wood, Vector3d(0, 0.26, 0.02), Vector3d(0.085, 0.08, 0.02), kBHips);   // upper bout
  tube(wood, Vector3d(0, 0.17, 0.02), Vector3d(0, 0.19, 0.02), 0.07, 0.07, kBHips, -1, 0, 0.3, Vector3d::UnitX());
  tube(wood, Vector3d(0, 0.34, 0.03), Vector3d(0, 0.52, 0.035), 0.013, 0.011, kBHips, -1);  // neck
  ellipsoid(wood, Vector3d(0, 0.56, 0.03), Vector3d(0.015, 0.03, 0.02), kBHips);            // scroll
  tube(ebony, Vector3d(0, 0.22, 0.05), Vector3d(0, 0.52, 0.048), 0.02, 0.012, kBHips, -1, 0, 0.3, Vector3d::UnitX());
  ellipsoid(ebony, Vector3d(0.03, 0.035, 0.045), Vector3d(0.03, 0.03, 0.008), kBHips);  // chinrest
  av.violin = {wood, ebony};
  // The bow, in its frame: the stick along y from the frog, the hair beside it in x.
  Primitive stick{"bow", {0.35f, 0.16f, 0.06f, 1}, {}, {}};
  Primitive hairB{"bowhair", {0.93f, 0.92f, 0.86f, 1}, {}, {}};
  tube(stick, Vector3d(0, 0, 0), Vector3d(0, av.bowLength, 0), 0.005, 0.003, kBHips, -1, 0, 1, Vector3d::UnitX(), 8, 2);
  tube(ebony, Vector3d(0.012, -0.01, 0), Vector3d(0.012, 0.04, 0), 0.01, 0.01, kBHips, -1, 0, 0.5, Vector3d::UnitX(), 8, 1);
  tube(hairB, Vector3d(0.015, 0.03, 0), Vector3d(0.008, av.bowLength - 0.01, 0), 0.004, 0.004, kBHips, -1, 0, 0.3,
       Vector3d::UnitZ(), 6, 2);
  av.bow = {stick, hairB, ebony};
  av.bow.back().material = "frog";
  return av;
}

}  // namespace animator::avatar
