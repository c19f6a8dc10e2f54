// The stage's props, the quality settings and the camera director: pure, no OpenGL.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "animator/render/camera.hpp"
#include "animator/render/stage.hpp"
#include "common/error.hpp"

using namespace animator;
using render::Framing;

TEST(Quality, NamesAreCheckedAndTheLevelsCostMoreInOrder) {
  EXPECT_EQ(render::qualityByName("medium"), render::Quality::kMedium);
  try {
    render::qualityByName("ultra");
    FAIL() << "no error";
  } catch (const duet::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'ultra': expected low, medium or high"), std::string::npos) << e.what();
  }
  const auto low = render::settingsFor(render::Quality::kLow), mid = render::settingsFor(render::Quality::kMedium),
             high = render::settingsFor(render::Quality::kHigh);
  EXPECT_EQ(low.shadowMapSize, 0);
  EXPECT_EQ(low.msaaSamples, 0);
  EXPECT_LT(low.renderScale, 1.0);
  EXPECT_GT(mid.shadowMapSize, 0);
  EXPECT_GE(high.shadowMapSize, mid.shadowMapSize);
  EXPECT_GE(high.msaaSamples, mid.msaaSamples);
  EXPECT_GT(high.shadowTaps, mid.shadowTaps);
}

TEST(Stage, ThePropsAreWhereTheyBelongAndTheirFacesAgreeWithTheirNormals) {
  const auto props = render::makeStageProps({});
  std::set<std::string> materials;
  for (const auto& p : props) {
    materials.insert(p.material);
    ASSERT_EQ(p.indices.size() % 3, 0u) << p.material;
    for (std::size_t i = 0; i < p.indices.size(); i += 3) {
      const auto& a = p.vertices[p.indices[i]];
      const auto& b = p.vertices[p.indices[i + 1]];
      const auto& c = p.vertices[p.indices[i + 2]];
      const Eigen::Vector3f g = (b.position - a.position).cross(c.position - a.position);
      if (g.norm() < 1e-9f) continue;
      // The shader lights a face seen from behind with its normal turned over: each
      // triangle's winding must agree with its normal, or it is lit from the wrong side.
      EXPECT_GE(g.dot(a.normal), 0.0f) << p.material << " triangle " << i / 3;
    }
    if (p.material == "floor" || p.material == "curtain") continue;
    // The piano and its bench stand behind the player (at the origin, the violin and bow
    // within 0.9 m): nothing of them reaches into the space the bow sweeps.
    for (const auto& v : p.vertices) {
      EXPECT_LT(v.position.z(), -0.9f) << p.material;
      EXPECT_GE(v.position.y(), -1e-4f) << p.material << ": below the floor";
    }
  }
  for (const char* m : {"floor", "curtain", "lacquer", "ivory", "ebony", "brass", "cloth"}) EXPECT_TRUE(materials.count(m)) << m;
  render::StageConfig none;
  none.stage = false;
  EXPECT_TRUE(render::makeStageProps(none).empty());
  render::StageConfig noPiano;
  noPiano.piano = false;
  EXPECT_EQ(render::makeStageProps(noPiano).size(), 2u);  // the floor and the curtain
}

namespace {
std::vector<motion::BowNote> phrases() {
  // Four-second phrases of quarter notes, a one-second rest between them, for a minute.
  std::vector<motion::BowNote> notes;
  for (double start = 1.0; start < 60; start += 5.0)
    for (int k = 0; k < 8; ++k) notes.push_back({start + 0.5 * k, start + 0.5 * k + 0.45, 69});
  return notes;
}
}  // namespace

TEST(Camera, PhrasesStartAfterRests) {
  const auto starts = render::phraseStarts(phrases(), 0.6);
  ASSERT_EQ(starts.size(), 12u);
  for (std::size_t i = 0; i < starts.size(); ++i) EXPECT_DOUBLE_EQ(starts[i], 1.0 + 5.0 * double(i));
  EXPECT_EQ(render::phraseStarts(phrases(), 2.0).size(), 1u);  // no rest that long: one phrase
  EXPECT_TRUE(render::phraseStarts({}, 0.6).empty());
}

TEST(Camera, TheDirectorCutsOnPhraseStartsHoldsAndEases) {
  render::StageConfig cfg;
  cfg.holdSeconds = 8;
  cfg.easeSeconds = 3.5;
  const auto starts = render::phraseStarts(phrases(), cfg.minRestSeconds);
  const render::CameraDirector dir(cfg, starts);
  const auto& cuts = dir.cuts();
  ASSERT_GE(cuts.size(), 5u);
  std::set<double> phraseSet(starts.begin(), starts.end());
  for (std::size_t i = 0; i < cuts.size(); ++i) {
    EXPECT_TRUE(phraseSet.count(cuts[i])) << "a cut off a phrase boundary at " << cuts[i];
    if (i) {
      EXPECT_GE(cuts[i] - cuts[i - 1], cfg.holdSeconds);
    }
  }
  // Before the first note the stage; then each cut changes the framing.
  EXPECT_EQ(dir.framingAt(0.0), Framing::kWide);
  std::set<int> seen;
  for (std::size_t i = 0; i < cuts.size(); ++i) {
    const auto before = dir.framingAt(cuts[i] - 0.01), after = dir.framingAt(cuts[i] + 0.01);
    EXPECT_NE(before, after) << "cut " << i;
    seen.insert(static_cast<int>(after));
  }
  EXPECT_GE(seen.size(), 4u) << "a few framings, not two";
  // Eased: at 30 frames a second the camera never jumps (the largest step is a small share of
  // the distance between two framings), and it does move.
  double largest = 0, travelled = 0;
  auto prev = dir.at(-1.0);
  for (double t = -1.0; t < 70; t += 1.0 / 30) {
    const auto s = dir.at(t);
    const double step = (s.eye - prev.eye).norm() + (s.target - prev.target).norm();
    largest = std::max(largest, step);
    travelled += step;
    EXPECT_TRUE(std::isfinite(s.eye.x()) && std::isfinite(s.fovDegrees));
    EXPECT_GT(s.fovDegrees, 10);
    EXPECT_LT(s.fovDegrees, 90);
    prev = s;
  }
  EXPECT_LT(largest, 0.12) << "metres per frame";
  EXPECT_GT(travelled, 5.0);
  // A cut (no easing) jumps; a fixed camera never moves.
  cfg.easeSeconds = 0;
  const render::CameraDirector cut(cfg, starts);
  const auto a = cut.at(cuts[1] - 1e-6), b = cut.at(cuts[1] + 1e-6);
  EXPECT_GT((a.eye - b.eye).norm(), 0.3);
  cfg.camera = "fixed";
  const render::CameraDirector fixed(cfg, starts);
  const auto f0 = fixed.at(0), f1 = fixed.at(33.3);
  EXPECT_EQ(f0.eye, f1.eye);
  EXPECT_EQ(f0.target, f1.target);
  EXPECT_EQ(fixed.framingAt(20), Framing::kFull);
}

TEST(Camera, EveryFramingLooksAtThePlayer) {
  // The target is within the player's reach (the body and the instruments, 2 m around the
  // origin) and the eye is in front (the audience's side) or beside, never behind the curtain.
  for (int i = 0; i < render::kFramings; ++i) {
    const auto f = static_cast<Framing>(i);
    for (double u : {0.0, 1.0}) {
      const auto s = render::shotOf(f, u);
      EXPECT_LT(s.target.norm(), 2.0) << render::framingName(f);
      EXPECT_GT(s.eye.z(), 0.5) << render::framingName(f);
      EXPECT_GT((s.eye - s.target).norm(), 0.8) << render::framingName(f);
    }
  }
}
