// animator_motion: the fingering (string, position, finger per note) and the hands that play it
// (hands.hpp): the left fingertips on the stops of a passage, nothing through the neck, the hand
// sliding on shifts, vibrato, the bow grip; the rig's 15 finger joints per hand.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <set>

#include "alloc_counter.hpp"
#include "animator/motion/body.hpp"

using namespace animator;
using motion::Stop;

TEST(Fingering, OpenStringsFirstPositionAndShiftsOnlyWhereNeeded) {
  // A D major scale from D4 to D5 lies in first position: D open, E 1, F# 2, G 3, A open (or 4
  // on D), B 1, C# 2, D 3 on the A string.
  const std::vector<int> scale = {62, 64, 66, 67, 69, 71, 73, 74};
  const auto f = motion::planFingering(scale);
  ASSERT_EQ(f.size(), scale.size());
  for (const auto& s : f) EXPECT_EQ(s.position, 1);
  EXPECT_EQ(f[0].finger, 0);
  EXPECT_EQ(f[0].string, 1);
  EXPECT_EQ(f[1].finger, 1);
  EXPECT_EQ(f[2].finger, 2);
  EXPECT_EQ(f[3].finger, 3);
  EXPECT_EQ(f[5].string, 2);
  EXPECT_EQ(f[5].finger, 1);
  EXPECT_EQ(f[7].finger, 3);
  // Every stop is the pitch: open string + semitones.
  for (std::size_t i = 0; i < f.size(); ++i)
    EXPECT_EQ(motion::kOpenStrings[static_cast<std::size_t>(f[i].string)] + f[i].semitones, scale[i]);
  // High on the E string: the hand goes up, and once there it stays for a passage there.
  const std::vector<int> high = {86, 88, 86, 84, 86, 88, 89, 88};
  const auto h = motion::planFingering(high);
  for (const auto& s : h) {
    EXPECT_GE(s.position, 3);
    EXPECT_EQ(s.string, 3);
  }
  std::set<int> positions;
  for (const auto& s : h) positions.insert(s.position);
  EXPECT_EQ(positions.size(), 1u) << "no needless shifts within one hand's reach";
  // Out of range either way: flagged, not a crash.
  const auto o = motion::planFingering({40, 110});
  EXPECT_TRUE(o[0].outOfRange);
  EXPECT_TRUE(o[1].outOfRange);
  EXPECT_TRUE(motion::planFingering({}).empty());
  // 12-TET: the octave's stop halves the string; a fifth leaves two thirds.
  EXPECT_NEAR(motion::stopFromBridge(12), 0.5, 1e-12);
  EXPECT_NEAR(motion::stopFromBridge(7), 2.0 / 3.0, 2e-3);
}

TEST(Hands, TheRigHasFifteenFingerJointsPerHandNamedAsVrm) {
  const auto rig = motion::Rig::standard();
  int named = 0;
  for (int side = 0; side < 2; ++side)
    for (int f = 0; f < motion::kFingers; ++f)
      for (int j = 0; j < 3; ++j) {
        const auto b = motion::fingerBone(side, f, j);
        const std::string name = motion::kBoneNames[static_cast<std::size_t>(b)];
        EXPECT_EQ(name.rfind(side == 0 ? "left" : "right", 0), 0u) << name;
        EXPECT_LT(rig.parent[b], b);  // parents first
        EXPECT_GT((rig.rest[b] - rig.rest[rig.parent[b]]).norm(), 0.005) << name;
        ++named;
      }
  EXPECT_EQ(named, 30);
}

namespace {
// A passage across the strings and positions, one note every 0.4 s.
std::vector<motion::BowNote> passage() {
  const int keys[] = {62, 64, 66, 67, 69, 71, 73, 74, 76, 78, 79, 81, 83, 85, 86, 79, 71, 64, 57, 60, 72, 84};
  std::vector<motion::BowNote> out;
  double t = 0.5;
  for (int k : keys) {
    out.push_back({t, t + 0.36, k, 80, false});
    t += 0.4;
  }
  return out;
}
}  // namespace

TEST(Hands, LeftFingertipsReachTheStopsAndNothingPassesThroughTheNeck) {
  const auto rig = motion::Rig::standard();
  const auto notes = passage();
  motion::Body body(rig, motion::MotionSource(notes, motion::BeatGrid::regular(0.5, 4, 12), std::nullopt));
  const motion::HandPoser hands(rig);
  const auto& geo = hands.geometry();
  int stopped = 0;
  double worst = 0, worstEnd = 0;
  for (const auto& n : notes)
  for (const double t : {n.start + 0.1, n.end - 0.02}) {  // the finger is down; and as the hand leans to the next
    // (Before a shift the finger slides with the hand: its end is not a stop.)
    if (t > n.start + 0.2 && body.at(t).left.next.position != body.at(t).left.stop.position) continue;
    const auto& fr = body.at(t);
    const auto& left = fr.left;
    const Eigen::Affine3d toViolin = fr.instruments.violin.inverse();
    // Nothing goes through the fingerboard: every left fingertip and finger joint above it.
    for (int f = 1; f < motion::kFingers; ++f) {
      for (int j = 0; j < 3; ++j) {
        const Eigen::Vector3d p = toViolin * fr.pose->head[motion::fingerBone(0, f, j)];
        if (std::abs(p.x()) < 0.02 && p.y() > geo.fingerboardEndY && p.y() < geo.nutY) {
          EXPECT_GE(p.z(), geo.fingerboardTop(p.y()) - 0.003) << "finger " << f << " joint " << j << " at t " << t;
        }
      }
      const Eigen::Vector3d tip = toViolin * hands.fingertip(*fr.pose, 0, f);
      if (std::abs(tip.x()) < 0.02 && tip.y() > geo.fingerboardEndY && tip.y() < geo.nutY) {
        EXPECT_GE(tip.z(), geo.fingerboardTop(tip.y()) - 0.003) << "fingertip " << f << " at t " << t;
      }
    }
    if (left.stop.finger == 0) continue;
    ASSERT_TRUE(left.pressed) << t;
    ++stopped;
    // The playing fingertip on its string at the pitch's stop (12-TET from the bridge).
    const Eigen::Vector3d tip = toViolin * hands.fingertip(*fr.pose, 0, left.stop.finger);
    const Eigen::Vector3d stop = geo.stop(left.stop.string, left.stop.semitones);
    const double d = (tip - stop).norm();
    const bool onset = t < n.start + 0.2;
    (onset ? worst : worstEnd) = std::max(onset ? worst : worstEnd, d);
    // At the onset within a few mm; at the note's end, as the hand already leans toward the next
    // finger, within a centimetre.
    EXPECT_LT(d, onset ? 0.005 : 0.010) << "key " << n.key << " string " << left.stop.string << " finger " << left.stop.finger
                                        << " position " << left.stop.position << (onset ? " onset" : " end");
  }
  EXPECT_GE(stopped, 24);
  std::printf("[ figures ] %d stopped instants: the playing fingertip at most %.1f mm from its stop at the onsets, %.1f mm at the ends\n",
              stopped, 1e3 * worst, 1e3 * worstEnd);
}

TEST(Hands, TheHandSlidesOnAShiftAndRocksOnALongNote) {
  // A D major scale in first position (short notes), then a long E6 high on the E string (a
  // shift), held 1.5 s.
  std::vector<motion::BowNote> notes;
  double t = 0.5;
  for (int k : {62, 64, 66, 67, 69, 71, 73, 74}) {
    notes.push_back({t, t + 0.25, k, 80, false});
    t += 0.3;
  }
  const double high = t;
  notes.push_back({high, high + 1.5, 88, 80, false});
  motion::MotionSource src(notes, motion::BeatGrid::regular(0.5, 4, 6), std::nullopt);
  const auto a = src.at(high - 0.3 + 0.05), b = src.at(high + 0.5);
  EXPECT_EQ(a.left.stop.position, 1);
  EXPECT_GE(b.left.stop.position, 4);
  EXPECT_LT(a.left.handSemitones, b.left.handSemitones);
  // Mid-shift (it ends as the finger lands, pressLeadSeconds before the onset): in between.
  const auto m = src.at(high - 0.03 - 0.04);
  EXPECT_GT(m.left.handSemitones, a.left.handSemitones);
  EXPECT_LT(m.left.handSemitones, b.left.handSemitones);
  // Vibrato on the long note, none on the short ones.
  double lo = 1, hi = -1;
  for (double x = high + 0.2; x < high + 1.4; x += 0.01) {
    const double v = src.at(x).left.vibrato;
    lo = std::min(lo, v), hi = std::max(hi, v);
  }
  EXPECT_GT(hi - lo, 0.003);
  EXPECT_EQ(src.at(0.65).left.vibrato, 0.0);
  // It grows from nothing and fades before the note ends: the fingertip never steps. At 5.5 Hz
  // and 2.5 mm the rocking itself moves at most 0.86 mm per 10 ms; before the ramp in, it
  // stepped 2.1 mm where it began.
  double prev = 0, steepest = 0;
  for (double x = high; x < high + 1.6; x += 0.01) {
    const double v = src.at(x).left.vibrato;
    steepest = std::max(steepest, std::abs(v - prev));
    prev = v;
  }
  EXPECT_LT(steepest, 0.001) << "metres per 10 ms";
  EXPECT_LT(std::abs(src.at(high + 1.5 - 0.005).left.vibrato), 0.0005) << "still rocking as the note ends";
  // Between notes the finger lifts.
  EXPECT_FALSE(src.at(0.5 + 0.26).left.pressed);
}

TEST(Hands, TheBowHandCurlsAroundTheStickAndMoreAtABowChange) {
  const auto rig = motion::Rig::standard();
  motion::IkSolver ik(rig);
  const auto solved = ik.solve(motion::playingPose(0.2), 1.0);
  const auto bound = motion::bindInstruments(solved, 2);
  const motion::HandPoser hands(rig);
  motion::LeftHand left;
  auto open = solved, change = solved;
  auto inst = bound, inst2 = bound;
  hands.apply(open, inst, left, 0.0);
  hands.apply(change, inst2, left, 1.0);
  // The stick passes under the middle finger's middle joint, and still through the contact point.
  const Eigen::Vector3d origin = inst.bow.translation(), stick = inst.bow.linear().col(1);
  auto fromStick = [&](const Eigen::Vector3d& p) { return ((p - origin) - (p - origin).dot(stick) * stick).norm(); };
  EXPECT_LT(fromStick(open.head[motion::kBRMiddleIntermediate]), 0.016 + 0.004);
  EXPECT_GT(stick.dot((inst.contact - origin).normalized()), 0.999);
  EXPECT_LT((inst.contact - origin).norm(), 0.75);  // the contact lies on the bow
  // The hand is over the stick, on the side away from the strings (the hair faces them).
  const Eigen::Vector3d hairSide = inst.bow.linear().col(0);
  EXPECT_LT((open.head[motion::kBRHand] - origin).dot(hairSide), 0.0);
  // The right fingertips are nearer the palm than a flat hand's, and nearer still at a change.
  const Eigen::Vector3d wrist = solved.head[motion::kBRHand];
  for (int f = 1; f < motion::kFingers; ++f) {
    const double flat = (rig.fingerTip[static_cast<std::size_t>(motion::kFingers + f)] - rig.rest[motion::kBRHand]).norm();
    const double curled = (hands.fingertip(open, 1, f) - wrist).norm();
    EXPECT_LT(curled, 0.85 * flat) << f;
    EXPECT_LT((hands.fingertip(change, 1, f) - wrist).norm(), curled) << f;
  }
  // No allocation per frame.
  auto p = solved;
  const std::size_t before = duet::test::allocationsOnThisThread();
  for (int i = 0; i < 10; ++i) hands.apply(p, inst2, left, 0.5);
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

TEST(Hands, TheLeftHandMovesSmoothlyBetweenFingersAndShifts) {
  // At 100 frames a second over the passage, the left wrist never jumps: within a position it
  // eases toward each next finger (at most 4 mm in 10 ms), and a shift slides over 80 ms (a
  // violinist's fast shift: about 1 m/s at its peak).
  const auto rig = motion::Rig::standard();
  const auto notes = passage();
  motion::Body body(rig, motion::MotionSource(notes, motion::BeatGrid::regular(0.5, 4, 12), std::nullopt));
  const auto& first = body.at(0.4);
  Eigen::Vector3d last = first.pose->head[motion::kBLHand];
  double lastSemitones = first.left.handSemitones;
  double worst = 0, worstStill = 0, at = 0;
  for (double t = 0.41; t < notes.back().end; t += 0.01) {
    const auto& f = body.at(t);
    const Eigen::Vector3d w = f.pose->head[motion::kBLHand];
    const double d = (w - last).norm();
    if (d > worst) worst = d, at = t;
    if (std::abs(f.left.handSemitones - lastSemitones) < 1e-9) worstStill = std::max(worstStill, d);
    last = w;
    lastSemitones = f.left.handSemitones;
  }
  std::printf("[ figures ] the left wrist moves at most %.1f mm in 10 ms within a position, %.1f mm in a shift (at %.2f s)\n",
              1e3 * worstStill, 1e3 * worst, at);
  EXPECT_LT(worstStill, 0.004);
  EXPECT_LT(worst, 0.012);
}

TEST(Hands, TheForearmTakesHalfTheHandsTwist) {
  // A hand turned 80 degrees about its forearm: after sharing, the wrist wrings 40 degrees and
  // the forearm rolls the rest; no joint moves.
  const auto rig = motion::Rig::standard();
  motion::IkSolver ik(rig);
  auto pose = ik.solve(motion::playingPose(0.0), 1.0);
  for (int side = 0; side < 2; ++side) {
    const auto lo = side == 0 ? motion::kBLLowerArm : motion::kBRLowerArm, ha = side == 0 ? motion::kBLHand : motion::kBRHand;
    const Eigen::Vector3d axis = (pose.head[ha] - pose.head[lo]).normalized();
    pose.rotation[ha] = Eigen::AngleAxisd(80 * M_PI / 180, axis) * pose.rotation[lo];
    EXPECT_NEAR(motion::forearmTwistDegrees(pose, side), 80.0, 1e-6);
    const auto before = pose;
    motion::shareForearmTwist(pose, side, 0.5);
    EXPECT_NEAR(motion::forearmTwistDegrees(pose, side), 40.0, 1e-6);
    for (int b = 0; b < motion::kBoneCount; ++b) EXPECT_LT((pose.head[b] - before.head[b]).norm(), 1e-12);
    // The forearm's own axis stays where it was: rolled, not swung.
    const Eigen::Vector3d restAxis = rig.rest[ha] - rig.rest[lo];
    EXPECT_LT((pose.rotation[lo] * restAxis - before.rotation[lo] * restAxis).norm(), 1e-9);
  }
  // Playing a passage, the posed hands' wrists wring less than 45 degrees about the forearm
  // (the forearm takes three quarters of the holding hands' turn, as a forearm pronates).
  motion::Body body(rig, motion::MotionSource(passage(), motion::BeatGrid::regular(0.5, 4, 12), std::nullopt));
  double worst[2] = {0, 0};
  for (double t = 0; t < 10; t += 0.02) {
    const auto& f = body.at(t);
    for (int side = 0; side < 2; ++side) worst[side] = std::max(worst[side], motion::forearmTwistDegrees(*f.pose, side));
  }
  std::cout << "wrist twist about the forearm, worst: left " << worst[0] << ", right " << worst[1] << " degrees\n";
  EXPECT_LT(worst[0], 45.0);
  EXPECT_LT(worst[1], 45.0);
}
