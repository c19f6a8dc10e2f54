// The paper's motion metrics with hand-computed answers: L1, bowing attacks (sign changes of the
// right wrist's first difference), F1 at +-delta frames with one hit per true attack, and the
// beat baseline.
#include <gtest/gtest.h>

#include <cmath>

#include "common/error.hpp"
#include "duet/eval_motion.hpp"

using namespace duet::tools;
using animator::motion::PoseSequence;

namespace {
// A triangle wave: up for `half` frames, down for `half`, from 0.
double triangle(int i, int half) {
  const int phase = i % (2 * half);
  return phase < half ? phase : 2 * half - phase;
}
// 30 fps; the right wrist's x turns every 5 frames, y every 7, z every 15; other joints still.
PoseSequence bowing(int frames, int shift = 0) {
  PoseSequence s;
  for (int i = 0; i < frames; ++i) {
    s.times.push_back(i / 30.0);
    auto f = animator::motion::playingPose(0);
    const int k = i + shift;
    f[animator::motion::kRWrist] += Eigen::Vector3d(0.01 * triangle(k, 5), 0.01 * triangle(k, 7), 0.01 * triangle(k, 15));
    s.frames.push_back(f);
  }
  return s;
}
}  // namespace

TEST(MotionMetrics, AttacksAreWhereTheWristTurns) {
  EXPECT_EQ(attackFrames({0, 1, 2, 1, 0, 1}), (std::vector<int>{2, 4}));
  EXPECT_EQ(attackFrames({0, 1, 1, 0}), (std::vector<int>{2}));  // a plateau turns at its end
  EXPECT_TRUE(attackFrames({0, 1, 2, 3}).empty());
  EXPECT_TRUE(attackFrames({}).empty());
}

TEST(MotionMetrics, OneHitPerTrueAttack) {
  const auto a = scoreAttacks({10}, {9, 10, 11}, 1);
  EXPECT_EQ(a.hits, 1u);
  EXPECT_DOUBLE_EQ(a.precision, 1.0 / 3);
  EXPECT_DOUBLE_EQ(a.recall, 1.0);
  EXPECT_DOUBLE_EQ(a.f1, 0.5);
  EXPECT_DOUBLE_EQ(scoreAttacks({}, {}, 1).f1, 1.0);
  EXPECT_DOUBLE_EQ(scoreAttacks({5}, {}, 1).f1, 0.0);
  EXPECT_DOUBLE_EQ(scoreAttacks({5, 20}, {6, 30}, 1).f1, 0.5);  // P 1/2, R 1/2
}

TEST(MotionMetrics, IdenticalSequencesScoreL1ZeroAndF1One) {
  const auto t = bowing(300);
  const auto m = scoreMotion(t, t, 1, {});
  EXPECT_DOUBLE_EQ(m.l1, 0.0);
  for (const auto& a : m.axes) {
    EXPECT_GT(a.truth, 10u);
    EXPECT_DOUBLE_EQ(a.f1, 1.0);
  }
  const auto j = m.toJson();
  EXPECT_EQ(j["delta_frames"], 1);
  EXPECT_DOUBLE_EQ(j["f1"]["avg"].get<double>(), 1.0);
  EXPECT_TRUE(j["baseline_f1"].is_null());
}

TEST(MotionMetrics, ATwoFrameShiftMissesEveryAttackAtDeltaOne) {
  const auto t = bowing(300), p = bowing(300, 2);
  const auto m = scoreMotion(p, t, 1, {});
  for (const auto& a : m.axes) EXPECT_DOUBLE_EQ(a.f1, 0.0);
  // Only the wrist moved, by 0.01 per frame for 2 frames on each axis, over 15 joints:
  // every wrist coordinate is off by 0.02 except at turns.
  EXPECT_GT(m.l1, 0.0);
  EXPECT_LT(m.l1, 0.02 / 15 + 1e-12);
  const auto m2 = scoreMotion(p, t, 2, {});
  for (const auto& a : m2.axes) EXPECT_GT(a.f1, 0.95);
}

TEST(MotionMetrics, TheBeatBaselineOnAKnownGrid) {
  const auto t = bowing(300);  // x turns every 5 frames (frames 5, 10, 15, ...), 59 of them
  // A beat every 5 frames on the turns: every beat a hit.
  std::vector<double> onTurns, doubled;
  for (int f = 5; f < 300; f += 5) onTurns.push_back(f / 30.0);
  EXPECT_DOUBLE_EQ(scoreMotion(t, t, 1, onTurns).baseline[0].f1, 1.0);
  // Twice as many beats (every 2.5 frames, rounded to frames): all true attacks hit, half the
  // beats wasted: P = 1/2, R = 1, F1 = 2/3.
  for (double f = 2.5; f < 299; f += 2.5) doubled.push_back(f / 30.0);
  const auto m = scoreMotion(t, t, 0, doubled);
  EXPECT_NEAR(m.baseline[0].recall, 1.0, 1e-12);
  EXPECT_NEAR(m.baseline[0].precision, 0.5, 0.01);
  EXPECT_NEAR(m.baseline[0].f1, 2.0 / 3, 0.01);
}

TEST(MotionMetrics, TooShortATruthIsANamedError) {
  EXPECT_THROW(scoreMotion(bowing(10), bowing(2), 1, {}), duet::Error);
}
