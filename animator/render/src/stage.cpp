#include "animator/render/stage.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "common/error.hpp"

namespace animator::render {
namespace {
using avatar::Primitive;
using avatar::Vertex;
using Eigen::Matrix3f;
using Eigen::Vector2f;
using Eigen::Vector3f;
constexpr float kPi = 3.14159265358979f;

// The piano's frame: x from the keyboard's front (0) to the tail, z from the spine (-0.74) to
// the bentside's cheek (+0.74), y up from the floor. Placed with its keyboard at the audience's
// left, its spine at the back, its open lid toward the audience, the violinist in its curve.
const Vector3f kPianoOrigin(-2.05f, 0.0f, -2.15f);

void vertex(Primitive& p, const Vector3f& pos, const Vector3f& n) {
  Vertex v;
  v.position = pos;
  v.normal = n.normalized();
  v.weights = {1, 0, 0, 0};
  p.vertices.push_back(v);
}

// A triangle wound so that its face agrees with its first vertex's normal (the shader lights
// a face seen from behind with the normal turned over).
void tri(Primitive& p, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  const Vector3f g = (p.vertices[b].position - p.vertices[a].position).cross(p.vertices[c].position - p.vertices[a].position);
  if (g.dot(p.vertices[a].normal) < 0) std::swap(b, c);
  p.indices.insert(p.indices.end(), {a, b, c});
}

void quad(Primitive& p, const Vector3f& a, const Vector3f& b, const Vector3f& c, const Vector3f& d) {
  const Vector3f n = (b - a).cross(d - a);
  const auto base = static_cast<std::uint32_t>(p.vertices.size());
  for (const auto* v : {&a, &b, &c, &d}) vertex(p, *v, n);
  tri(p, base, base + 1, base + 2);
  tri(p, base, base + 2, base + 3);
}

// A box of half-extents `h` about `c`, turned by `r`.
void box(Primitive& p, const Vector3f& c, const Vector3f& h, const Matrix3f& r = Matrix3f::Identity()) {
  auto at = [&](float x, float y, float z) { return Vector3f(c + r * Vector3f(x * h.x(), y * h.y(), z * h.z())); };
  quad(p, at(-1, -1, 1), at(1, -1, 1), at(1, 1, 1), at(-1, 1, 1));      // +z
  quad(p, at(1, -1, -1), at(-1, -1, -1), at(-1, 1, -1), at(1, 1, -1));  // -z
  quad(p, at(1, -1, 1), at(1, -1, -1), at(1, 1, -1), at(1, 1, 1));      // +x
  quad(p, at(-1, -1, -1), at(-1, -1, 1), at(-1, 1, 1), at(-1, 1, -1));  // -x
  quad(p, at(-1, 1, 1), at(1, 1, 1), at(1, 1, -1), at(-1, 1, -1));      // +y
  quad(p, at(-1, -1, -1), at(1, -1, -1), at(1, -1, 1), at(-1, -1, 1));  // -y
}

// A cylinder from a to b.
void rod(Primitive& p, const Vector3f& a, const Vector3f& b, float r, int sides = 10) {
  const Vector3f axis = (b - a).normalized();
  const Vector3f x = (std::abs(axis.y()) < 0.9f ? axis.cross(Vector3f::UnitY()) : axis.cross(Vector3f::UnitX())).normalized();
  const Vector3f y = axis.cross(x);
  const auto base = static_cast<std::uint32_t>(p.vertices.size());
  for (int k = 0; k < sides; ++k) {
    const float t = 2 * kPi * float(k) / float(sides);
    const Vector3f n = std::cos(t) * x + std::sin(t) * y;
    vertex(p, a + r * n, n);
    vertex(p, b + r * n, n);
  }
  for (int k = 0; k < sides; ++k) {
    const std::uint32_t a0 = base + 2 * k, b0 = a0 + 1, a1 = base + 2 * ((k + 1) % sides), b1 = a1 + 1;
    tri(p, a0, a1, b1);
    tri(p, a0, b1, b0);
  }
}

// A prism: the outline (x, z in the piano's frame, star-shaped from its centroid: the caps are
// fans from it) from y0 to y1, through `place` (piano frame -> world).
template <class Place>
void prism(Primitive& p, const std::vector<Vector2f>& outline, float y0, float y1, const Place& place, bool top = true,
           bool bottom = false) {
  const std::size_t n = outline.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vector2f a = outline[i], b = outline[(i + 1) % n];
    quad(p, place(Vector3f(a.x(), y0, a.y())), place(Vector3f(b.x(), y0, b.y())), place(Vector3f(b.x(), y1, b.y())),
         place(Vector3f(a.x(), y1, a.y())));
  }
  Vector2f c = Vector2f::Zero();
  for (const auto& o : outline) c += o / float(n);
  for (int cap = 0; cap < 2; ++cap) {
    if ((cap == 0 && !bottom) || (cap == 1 && !top)) continue;
    const float y = cap ? y1 : y0;
    const Vector3f centre = place(Vector3f(c.x(), y, c.y()));
    const Vector3f up = (place(Vector3f(c.x(), y + 1, c.y())) - centre) * (cap ? 1.0f : -1.0f);
    const auto base = static_cast<std::uint32_t>(p.vertices.size());
    vertex(p, centre, up);
    for (const auto& o : outline) vertex(p, place(Vector3f(o.x(), y, o.y())), up);
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t a = base + 1 + i, b = base + 1 + (i + 1) % static_cast<std::uint32_t>(n);
      tri(p, base, a, b);
    }
  }
}

// A concert grand's rim seen from above (counter-clockwise): the keyboard's front, the cheek, the
// bentside's S-curve, the rounded tail and the straight spine.
std::vector<Vector2f> pianoOutline() {
  std::vector<Vector2f> o;
  const float L = 2.05f, W = 0.74f, tailR = 0.24f;
  const float cx = L - tailR, cz = -W + tailR;
  o.emplace_back(0.0f, -W);  // the front, at the spine
  for (int i = 0; i <= 6; ++i) {  // the spine's end and the tail's round
    const float a = -kPi / 2 + kPi / 2 * float(i) / 6;
    o.emplace_back(cx + tailR * std::cos(a), cz + tailR * std::sin(a));
  }
  for (int i = 1; i <= 14; ++i) {  // the bentside's S, from the tail to the cheek
    const float u = float(i) / 14, s = u * u * (3 - 2 * u);
    o.emplace_back(L + (0.52f - L) * u, cz + (W - cz) * s);
  }
  o.emplace_back(0.0f, W);  // the cheek, back to the front
  return o;
}
}  // namespace

Quality qualityByName(const std::string& name) {
  if (name == "low") return Quality::kLow;
  if (name == "medium") return Quality::kMedium;
  if (name == "high") return Quality::kHigh;
  throw duet::UsageError("render quality '" + name + "': expected low, medium or high");
}

const char* qualityName(Quality q) { return q == Quality::kLow ? "low" : q == Quality::kMedium ? "medium" : "high"; }

QualitySettings settingsFor(Quality q) {
  switch (q) {
    case Quality::kLow: return {0, 0, 0, 0.6, false};
    case Quality::kMedium: return {0, 1024, 4, 1.0, true};
    case Quality::kHigh: return {4, 2048, 9, 1.0, true};
  }
  return {};
}

void fields(duet::config::Visitor& v, StageConfig& c) {
  v.string("quality", c.quality, "the look's cost: low (no shadows, no anti-aliasing, drawn at 0.6 size), medium (1024² shadows), "
           "high (2048² soft shadows, 4x MSAA)", {"low", "medium", "high"});
  v.boolean("stage", c.stage, "a wooden stage, a curtain and a grand piano (false: a plain floor)");
  v.boolean("piano", c.piano, "the grand piano on the stage");
  v.string("camera", c.camera, "fixed (the whole figure) or directed (a few framings, eased on the violin part's phrase "
           "boundaries)", {"fixed", "directed"});
  v.number("holdSeconds", c.holdSeconds, {1, 600}, "a directed camera holds a framing at least this long (reference seconds)");
  v.number("easeSeconds", c.easeSeconds, {0, 30}, "... and eases into the next over this long (0: a cut)");
  v.number("minRestSeconds", c.minRestSeconds, {0.05, 30}, "a rest in the violin part this long ends a phrase");
}

PianoPlacement pianoPlacement() {
  return {kPianoOrigin + Vector3f(-0.08f, 0.72f, 0.0f), kPianoOrigin + Vector3f(2.05f, 0.8f, -0.4f)};
}

std::vector<avatar::Primitive> makeStageProps(const StageConfig& cfg) {
  std::vector<Primitive> out;
  if (!cfg.stage) return out;
  // The floor: the stage's boards (the shader draws them), from the curtain to the audience.
  Primitive floor{"floor", {0.36f, 0.23f, 0.13f, 1}, {}, {}};
  quad(floor, Vector3f(-8, 0, 7), Vector3f(8, 0, 7), Vector3f(8, 0, -3.7f), Vector3f(-8, 0, -3.7f));
  out.push_back(std::move(floor));
  // The curtain: deep folds across the back of the stage, hanging from 6 m.
  Primitive curtain{"curtain", {0.22f, 0.02f, 0.03f, 1}, {}, {}};
  {
    const int columns = 240;
    const auto base = static_cast<std::uint32_t>(curtain.vertices.size());
    for (int i = 0; i <= columns; ++i) {
      const float x = -8.0f + 16.0f * float(i) / float(columns);
      const float ph = x / 0.42f * 2 * kPi;
      const float z = -3.6f + 0.07f * std::sin(ph) + 0.025f * std::sin(2.3f * ph + 1.0f);
      const float dz = (0.07f * std::cos(ph) + 0.0575f * std::cos(2.3f * ph + 1.0f)) * 2 * kPi / 0.42f;
      const Vector3f n = Vector3f(-dz, 0, 1).normalized();
      vertex(curtain, Vector3f(x, 0, z), n);
      vertex(curtain, Vector3f(x, 6, z), n);
    }
    for (int i = 0; i < columns; ++i) {
      const std::uint32_t a0 = base + 2 * i, a1 = a0 + 1, b0 = a0 + 2, b1 = a0 + 3;
      tri(curtain, a0, b0, b1);
      tri(curtain, a0, b1, a1);
    }
  }
  out.push_back(std::move(curtain));
  if (!cfg.piano) return out;
  // The grand piano, in its frame.
  auto place = [](const Vector3f& v) { return Vector3f(v + kPianoOrigin); };
  Primitive lacquer{"lacquer", {0.012f, 0.012f, 0.014f, 1}, {}, {}};
  Primitive ivory{"ivory", {0.86f, 0.84f, 0.78f, 1}, {}, {}};
  Primitive ebony{"ebony", {0.02f, 0.02f, 0.02f, 1}, {}, {}};
  Primitive brass{"brass", {0.75f, 0.56f, 0.25f, 1}, {}, {}};
  Primitive felt{"cloth", {0.30f, 0.05f, 0.05f, 1}, {}, {}};
  const auto rim = pianoOutline();
  prism(lacquer, rim, 0.64f, 0.99f, place, false, true);  // the case, open at the top
  // Inside: the cast-iron frame (gold), the rim's outline shrunk toward its centre.
  std::vector<Vector2f> frame = rim;
  Vector2f mid = Vector2f::Zero();
  for (const auto& o : rim) mid += o / float(rim.size());
  for (auto& o : frame) o = mid + 0.9f * (o - mid);
  prism(brass, frame, 0.80f, 0.85f, place, true, false);
  // The lid, hinged along the spine at the rim's top, propped open 38 degrees toward the audience.
  const float lidAngle = -38.0f * kPi / 180.0f;
  const Vector3f hinge(0, 0.995f, -0.74f);
  const Eigen::AngleAxisf lidTurn(lidAngle, Vector3f::UnitX());
  auto lid = [&](const Vector3f& v) { return Vector3f(kPianoOrigin + hinge + lidTurn * (v - hinge)); };
  prism(lacquer, rim, 0.995f, 1.015f, lid, true, true);
  // The prop stick, from the rim near the bentside to the lid's underside.
  const Vector3f stickFoot = place(Vector3f(1.05f, 0.99f, 0.25f));
  const Vector3f stickTop = lid(Vector3f(1.05f, 0.995f, 0.25f + 0.05f));
  rod(lacquer, stickFoot, stickFoot + (stickTop - stickFoot) * 0.98f, 0.012f, 8);
  // The keyboard: the keybed out in front, 52 white keys, 36 black, the cheek blocks, the fallboard.
  box(lacquer, place(Vector3f(-0.13f, 0.665f, 0)), Vector3f(0.13f, 0.025f, 0.74f));
  const float keysW = 1.23f, whiteW = keysW / 52;
  for (int k = 0; k < 52; ++k) {
    const float z = -keysW / 2 + whiteW * (float(k) + 0.5f);
    box(ivory, place(Vector3f(-0.16f, 0.705f, z)), Vector3f(0.075f, 0.012f, whiteW * 0.46f));
  }
  // Black keys: A0's B-flat, then C#, D#, F#, G#, A# in each octave.
  for (int k = 0; k < 51; ++k) {
    const int inOctave = (k + 5) % 7;  // white key k: A0 is 5 (A), B0 6, C1 0 ...
    if (inOctave == 2 || inOctave == 6) continue;  // no black key after E or B
    const float z = -keysW / 2 + whiteW * float(k + 1);
    box(ebony, place(Vector3f(-0.125f, 0.725f, z)), Vector3f(0.045f, 0.012f, whiteW * 0.28f));
  }
  for (float s : {-1.0f, 1.0f}) box(lacquer, place(Vector3f(-0.13f, 0.73f, s * 0.685f)), Vector3f(0.13f, 0.045f, 0.05f));
  box(lacquer, place(Vector3f(-0.03f, 0.76f, 0)), Vector3f(0.03f, 0.06f, 0.64f));  // the fallboard, open
  box(lacquer, place(Vector3f(0.02f, 0.86f, 0)), Vector3f(0.012f, 0.10f, 0.35f), Matrix3f(Eigen::AngleAxisf(-0.25f, Vector3f::UnitZ())));  // the music desk
  // Three legs and the lyre with its three pedals.
  for (const Vector2f& at : {Vector2f(0.12f, -0.62f), Vector2f(0.12f, 0.62f), Vector2f(1.72f, -0.5f)}) {
    box(lacquer, place(Vector3f(at.x(), 0.32f, at.y())), Vector3f(0.05f, 0.32f, 0.05f));
    rod(brass, place(Vector3f(at.x(), 0.0f, at.y())), place(Vector3f(at.x(), 0.05f, at.y())), 0.035f, 10);
  }
  box(lacquer, place(Vector3f(0.08f, 0.33f, 0)), Vector3f(0.025f, 0.31f, 0.08f));
  box(lacquer, place(Vector3f(0.02f, 0.07f, 0)), Vector3f(0.07f, 0.025f, 0.13f));
  for (int k = -1; k <= 1; ++k) box(brass, place(Vector3f(-0.07f, 0.07f, 0.06f * float(k))), Vector3f(0.05f, 0.008f, 0.015f));
  out.push_back(std::move(lacquer));
  out.push_back(std::move(ivory));
  out.push_back(std::move(ebony));
  out.push_back(std::move(brass));
  // The bench: a padded top on four legs, where the pianist sits.
  box(felt, place(Vector3f(-0.62f, 0.49f, 0)), Vector3f(0.2f, 0.03f, 0.42f));
  Primitive benchWood{"lacquer", {0.012f, 0.012f, 0.014f, 1}, {}, {}};
  box(benchWood, place(Vector3f(-0.62f, 0.445f, 0)), Vector3f(0.19f, 0.02f, 0.40f));
  for (float dx : {-0.16f, 0.16f})
    for (float dz : {-0.37f, 0.37f}) box(benchWood, place(Vector3f(-0.62f + dx, 0.22f, dz)), Vector3f(0.022f, 0.22f, 0.022f));
  out.push_back(std::move(felt));
  out.push_back(std::move(benchWood));
  return out;
}

}  // namespace animator::render
