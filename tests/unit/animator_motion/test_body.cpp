// animator_motion: the instruments' binding, the motion source and the Body that chains
// source -> IK -> binding -> hands (pure: no window, no clock).
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "animator/motion/body.hpp"

using namespace animator;

TEST(InstrumentBinding, ViolinOnTheShoulderAndTheBowOnTheString) {
  motion::IkSolver ik(motion::Rig::standard());
  const auto& pose = ik.solve(motion::playingPose(0.3), 1.0);
  for (int s = 0; s < 4; ++s) {
    const auto inst = motion::bindInstruments(pose, s);
    const Eigen::Vector3d origin = inst.violin.translation();
    const Eigen::Vector3d mid = 0.5 * (pose.head[motion::kBLUpperArm] + pose.head[motion::kBNeck]);
    EXPECT_LT((origin - mid).norm(), 0.06);  // between the left shoulder and the neck
    const Eigen::Vector3d y = inst.violin.linear().col(1);
    EXPECT_GT(y.dot((pose.head[motion::kBLHand] - origin).normalized()), 0.999);  // toward the left hand
    EXPECT_NEAR(inst.violin.linear().determinant(), 1.0, 1e-9);
    // The bow: its frog in the right hand, its stick through the contact point.
    EXPECT_LT((inst.bow.translation() - pose.head[motion::kBRHand]).norm(), 0.06);
    const Eigen::Vector3d stick = inst.bow.linear().col(1);
    const Eigen::Vector3d toContact = inst.contact - inst.bow.translation();
    EXPECT_GT(stick.dot(toContact.normalized()), 0.999);
    EXPECT_LT(toContact.norm(), 0.75);  // the contact lies on the bow
  }
  // String crossing moves the contact across the strings.
  const auto g = motion::bindInstruments(pose, 0), e = motion::bindInstruments(pose, 3);
  EXPECT_NEAR((g.contact - e.contact).norm(), 0.024, 1e-6);
  EXPECT_EQ(motion::stringForPitch(55), 0);
  EXPECT_EQ(motion::stringForPitch(64), 1);
  EXPECT_EQ(motion::stringForPitch(71), 2);
  EXPECT_EQ(motion::stringForPitch(88), 3);
}


TEST(MotionSource, TheBowChangesDirectionAtEveryNoteAndCrossesStringsWithThePitch) {
  std::vector<motion::BowNote> notes = {{0.0, 0.5, 67}, {0.5, 1.0, 74}, {1.0, 2.5, 81}, {3.0, 3.4, 60}};
  const motion::MotionSource src(notes, motion::BeatGrid::regular(0.5, 4, 5), std::nullopt);
  auto dir = [&](double t) { return src.at(t + 0.01).bow - src.at(t).bow; };
  EXPECT_GT(dir(0.1), 0);  // down-bow first
  EXPECT_LT(dir(0.6), 0);  // up
  EXPECT_GT(dir(1.5), 0);  // down again
  EXPECT_EQ(src.at(2.8).bow, src.at(2.9).bow);  // held in the rest
  EXPECT_LT(dir(3.1), 0);
  EXPECT_EQ(src.at(0.2).string, 1);  // G4 67 is on the D string
  EXPECT_EQ(src.at(0.7).string, 2);
  EXPECT_EQ(src.at(1.2).string, 3);
  EXPECT_EQ(src.at(3.2).string, 0);
  for (double t = 0; t < 4; t += 0.05) {
    EXPECT_GE(src.at(t).bow, -1.0);  // the bow never runs out
    EXPECT_LE(src.at(t).bow, 1.0);
  }
  EXPECT_TRUE(src.at(1.2).sounding);
  EXPECT_FALSE(src.at(2.8).sounding);
  // The right wrist follows the bow.
  EXPECT_LT(src.at(0.45).pose[motion::kRWrist].x(), src.at(0.05).pose[motion::kRWrist].x());
}

TEST(Body, IsTheSourceThroughIkAndTheBindingAndDoesNotAllocate) {
  std::vector<motion::BowNote> notes = {{0.0, 0.5, 67}, {0.5, 1.0, 74}, {1.0, 2.5, 81}, {3.0, 3.4, 60}};
  const auto grid = motion::BeatGrid::regular(0.5, 4, 5);
  const auto rig = motion::Rig::standard();
  motion::Body body(rig, motion::MotionSource(notes, grid, std::nullopt));
  // The same chain by hand.
  const motion::MotionSource src(notes, grid, std::nullopt);
  motion::IkSolver ik(rig);
  const motion::HandPoser hands(rig);
  for (double t = 0; t < 3.5; t += 0.1) {
    const auto& f = body.at(t);
    const auto s = src.at(t);
    auto pose = ik.solve(s.pose);
    auto inst = motion::bindInstruments(pose, s.string);
    hands.apply(pose, inst, s.left, s.bowChange);  // and the hands on them (the bow into the grip)
    ASSERT_NE(f.pose, nullptr);
    EXPECT_EQ(f.string, s.string) << t;
    EXPECT_EQ(f.sounding, s.sounding) << t;
    EXPECT_DOUBLE_EQ(f.bow, s.bow) << t;
    EXPECT_TRUE(f.instruments.violin.isApprox(inst.violin, 1e-12)) << t;
    EXPECT_TRUE(f.instruments.bow.isApprox(inst.bow, 1e-12)) << t;
    EXPECT_LT((f.pose->head[motion::kBRHand] - pose.head[motion::kBRHand]).norm(), 1e-12) << t;
    EXPECT_LT((f.source[motion::kRWrist] - s.pose[motion::kRWrist]).norm(), 1e-12) << t;
  }
  // Playing frames (the window's loop, VMC) do not touch the heap.
  const std::size_t before = duet::test::allocationsOnThisThread();
  for (double t = 0; t < 3.5; t += 0.01) (void)body.at(t);
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

TEST(Body, WithoutASourceHoldsThePlayingPoseAndStillPosesBowTheGivenString) {
  motion::Body body(motion::Rig::standard());
  EXPECT_FALSE(body.hasSource());
  const auto& held = body.at(12.0);
  EXPECT_EQ(held.string, 2);
  const auto& f = body.still(motion::playingPose(0.5), 0, 1.0);
  EXPECT_EQ(f.string, 0);
  // The contact lies on the G string's side of the violin, the E's on the other.
  const auto g = f.instruments.contact;
  const auto e = body.still(motion::playingPose(0.5), 3, 1.0).instruments.contact;
  EXPECT_NEAR((g - e).norm(), 0.024, 1e-6);
}
