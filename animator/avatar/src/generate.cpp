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
  Primitive skin{"skin", {0.80f, 0.55f, 0.42f, 1}, {}, {}};
  Primitive coat{"coat", {0.018f, 0.018f, 0.022f, 1}, {}, {}};  // a black tailcoat
  Primitive shirt{"shirt", {0.80f, 0.80f, 0.78f, 1}, {}, {}};   // its white front, collar and cuffs
  Primitive trousers{"trousers", {0.015f, 0.015f, 0.018f, 1}, {}, {}};
  Primitive shoes{"shoes", {0.01f, 0.01f, 0.01f, 1}, {}, {}};
  Primitive hair{"hair", {0.09f, 0.055f, 0.035f, 1}, {}, {}};
  Primitive eyeWhite{"eyewhite", {0.78f, 0.76f, 0.72f, 1}, {}, {}};
  Primitive iris{"eye", {0.05f, 0.03f, 0.02f, 1}, {}, {}};
  Primitive lips{"skin", {0.45f, 0.20f, 0.18f, 1}, {}, {}};
  // Torso: hips -> spine -> chest -> neck, wider across (x) than deep (z); the coat over it.
  tube(trousers, R[kBHips] + Vector3d(0, -0.08, 0), R[kBSpine], 0.16, 0.15, kBHips, -1, 0, 0.62, Vector3d::UnitX());
  tube(coat, R[kBSpine], R[kBChest], 0.15, 0.175, kBSpine, kBHips, 0.3, 0.62, Vector3d::UnitX());
  tube(coat, R[kBChest], R[kBNeck] + Vector3d(0, -0.03, 0), 0.175, 0.12, kBChest, kBSpine, 0.3, 0.62, Vector3d::UnitX());
  // The shirt's front between the lapels, the collar and a bow tie.
  ellipsoid(shirt, 0.5 * (R[kBChest] + R[kBNeck]) + Vector3d(0, -0.02, 0.085), Vector3d(0.045, 0.11, 0.025), kBChest, 8, 12);
  tube(shirt, R[kBNeck] + Vector3d(0, -0.035, 0), R[kBNeck] + Vector3d(0, 0.005, 0), 0.058, 0.054, kBNeck, kBChest, 0.3);
  for (double side : {-1.0, 1.0})
    ellipsoid(coat, R[kBNeck] + Vector3d(side * 0.018, -0.02, 0.058), Vector3d(0.017, 0.011, 0.008), kBNeck, 6, 8);
  // The tails: two flaps behind, from the waist to the backs of the knees.
  for (double side : {-1.0, 1.0}) {
    const Vector3d top = R[kBHips] + Vector3d(side * 0.07, 0.04, -0.07);
    const Vector3d bottom = 0.5 * (R[kBLLowerLeg] + R[kBRLowerLeg]) + Vector3d(side * 0.07, 0.02, -0.1);
    tube(coat, top, bottom, 0.075, 0.05, kBHips, -1, 0, 0.2, Vector3d::UnitX(), 10, 4);
  }
  tube(skin, R[kBNeck] + Vector3d(0, -0.03, 0), R[kBHead] + Vector3d(0, 0.02, 0), 0.05, 0.05, kBNeck, kBChest, 0.3);
  // The head, and a face on it: eyes, brows, nose, mouth, ears; the hair over the top and back.
  const Vector3d H = R[kBHead] + Vector3d(0, 0.10, 0.01);
  ellipsoid(skin, H, Vector3d(0.082, 0.11, 0.095), kBHead);
  ellipsoid(skin, H + Vector3d(0, -0.058, 0.035), Vector3d(0.055, 0.045, 0.055), kBHead, 8, 12);  // the jaw and chin
  for (double side : {-1.0, 1.0}) {
    ellipsoid(eyeWhite, H + Vector3d(side * 0.031, 0.012, 0.081), Vector3d(0.0125, 0.0075, 0.007), kBHead, 6, 10);
    ellipsoid(iris, H + Vector3d(side * 0.031, 0.012, 0.0875), Vector3d(0.0055, 0.0055, 0.0025), kBHead, 5, 8);
    ellipsoid(hair, H + Vector3d(side * 0.032, 0.034, 0.083), Vector3d(0.017, 0.0038, 0.006), kBHead, 4, 8);  // the brows
    ellipsoid(skin, H + Vector3d(side * 0.081, 0.0, -0.005), Vector3d(0.011, 0.028, 0.018), kBHead, 6, 8);   // the ears
  }
  ellipsoid(skin, H + Vector3d(0, -0.01, 0.097), Vector3d(0.010, 0.021, 0.014), kBHead, 6, 8);     // the nose
  ellipsoid(lips, H + Vector3d(0, -0.05, 0.087), Vector3d(0.018, 0.0045, 0.006), kBHead, 4, 10);    // the mouth
  ellipsoid(hair, H + Vector3d(0, 0.045, -0.028), Vector3d(0.09, 0.086, 0.1), kBHead);
  ellipsoid(hair, H + Vector3d(0, 0.078, 0.035), Vector3d(0.072, 0.04, 0.06), kBHead, 6, 12);    // the front, swept up
  for (int side = 0; side < 2; ++side) {
    const Bone sh = side ? kBRShoulder : kBLShoulder, up = side ? kBRUpperArm : kBLUpperArm,
               lo = side ? kBRLowerArm : kBLLowerArm, ha = side ? kBRHand : kBLHand,
               ul = side ? kBRUpperLeg : kBLUpperLeg, ll = side ? kBRLowerLeg : kBLLowerLeg,
               ft = side ? kBRFoot : kBLFoot;
    tube(coat, R[sh], R[up], 0.065, 0.062, sh, kBChest, 0.3);
    tube(coat, R[up], R[lo], 0.056, 0.046, up, sh, 0.25);
    tube(coat, R[lo], R[ha] - 0.045 * (R[ha] - R[lo]).normalized(), 0.046, 0.038, lo, up, 0.2);
    tube(shirt, R[ha] - 0.05 * (R[ha] - R[lo]).normalized(), R[ha] - 0.02 * (R[ha] - R[lo]).normalized(), 0.037, 0.036, lo, up, 0.0, 1.0,
         Vector3d::Zero(), 10, 1);  // the cuff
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
    tube(trousers, R[ul], R[ll], 0.075, 0.058, ul, kBHips, 0.2);
    tube(trousers, R[ll], R[ft], 0.058, 0.045, ll, ul, 0.2);
    tube(shoes, R[ft] + Vector3d(0, -0.04, -0.03), R[ft] + Vector3d(0, -0.05, 0.17), 0.042, 0.036, ft, ll, 0.0, 0.6,
         Vector3d::UnitX());
  }
  av.body = {skin, coat, shirt, trousers, shoes, hair, eyeWhite, iris, lips};
  // The violin, in its frame: y toward the scroll, x across the top plate, z out of the top.
  Primitive wood{"wood", {0.55f, 0.25f, 0.08f, 1}, {}, {}};
  Primitive ebony{"ebony", {0.012f, 0.010f, 0.010f, 1}, {}, {}};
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
  Primitive frog{"frog", {0.012f, 0.010f, 0.010f, 1}, {}, {}};  // the frog alone (not the violin's fingerboard too)
  tube(frog, Vector3d(0.012, -0.01, 0), Vector3d(0.012, 0.04, 0), 0.01, 0.01, kBHips, -1, 0, 0.5, Vector3d::UnitX(), 8, 1);
  tube(hairB, Vector3d(0.015, 0.03, 0), Vector3d(0.008, av.bowLength - 0.01, 0), 0.004, 0.004, kBHips, -1, 0, 0.3,
       Vector3d::UnitZ(), 6, 2);
  av.bow = {stick, hairB, frog};
  return av;
}

}  // namespace animator::avatar
