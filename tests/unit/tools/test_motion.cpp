// Pose sequences (CSV, normalisation, median filter) and the IK binding onto a synthetic rig.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "alloc_counter.hpp"
#include "animator/motion/ik.hpp"
#include "animator/motion/pose.hpp"
#include "common/error.hpp"

using namespace animator::motion;
using Eigen::Vector3d;
namespace fs = std::filesystem;

namespace {
// The library's playing posture with the bow arm moving with t.
PoseFrame violinistPose(double t = 0) { return playingPose(std::sin(t)); }
double angleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd(a * b.conjugate()).angle() * 180.0 / 3.14159265358979;
}
}  // namespace

TEST(PoseCsv, RoundTripsAndNamesEveryProblem) {
  const fs::path dir = fs::temp_directory_path() / ("duet-pose-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  PoseSequence seq;
  for (int i = 0; i < 10; ++i) {
    seq.times.push_back(i / 30.0);
    seq.frames.push_back(violinistPose(i * 0.1));
  }
  writePoseCsv(dir / "p.csv", seq);
  const auto back = readPoseCsv(dir / "p.csv");
  ASSERT_EQ(back.size(), 10u);
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < kJointCount; ++j) EXPECT_LT((back.frames[i][j] - seq.frames[i][j]).norm(), 2e-5);
  std::string header;
  std::ifstream(dir / "p.csv") >> header;
  EXPECT_EQ(header.substr(0, 40), "time_s,hips_x,hips_y,hips_z,r_hip_x,r_hi");
  auto expectError = [&](const std::string& text, const std::string& what) {
    std::ofstream(dir / "bad.csv") << text;
    try {
      readPoseCsv(dir / "bad.csv");
      FAIL() << "accepted: " << what;
    } catch (const duet::Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  std::ifstream in(dir / "p.csv");
  std::string h, r1, r2;
  std::getline(in, h);
  std::getline(in, r1);
  std::getline(in, r2);
  expectError("time,x\n0,1\n", "the header must be");
  expectError(h + "\n" + r1 + ",7\n", "bad.csv:2: 47 columns, the header has 46");
  expectError(h + "\n" + r2 + "\n" + r1 + "\n", "does not increase");
  std::string nan = r1;
  nan.replace(nan.find(',') + 1, 0, "nan");
  expectError(h + "\n" + nan + "\n", "not a finite number");
  expectError(h + "\n", "no pose frames");
  EXPECT_THROW(readPoseCsv(dir / "missing.csv"), duet::Error);
  fs::remove_all(dir);
}

TEST(PoseSequence, NormaliseFacesTheAudienceAndMedianRemovesASpike) {
  PoseSequence seq;
  // The performer turned 90 degrees (facing -x) and twice as large as the standard.
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(3.14159265358979 / 2, Vector3d::UnitY()).toRotationMatrix();
  for (int i = 0; i < 20; ++i) {
    PoseFrame f = violinistPose(i * 0.2);
    for (auto& p : f) p = turn * (2.0 * p) + Vector3d(5, 0, -3);
    seq.times.push_back(i / 30.0);
    seq.frames.push_back(f);
  }
  seq.frames[7][kRWrist] += Vector3d(3, 3, 3);  // a one-frame detection glitch
  normalise(seq);
  medianFilter(seq, 5);
  for (const auto& f : seq.frames) {
    const Vector3d across = f[kLShoulder] - f[kRShoulder];
    EXPECT_GT(across.x(), 0.95 * across.norm());  // left shoulder toward +x: facing +z
    EXPECT_NEAR((f[kHead] - f[kHips]).norm(), 0.60, 0.01);
  }
  double meanX = 0;
  for (const auto& f : seq.frames) meanX += f[kHips].x() / seq.size();
  EXPECT_NEAR(meanX, 0, 1e-9);
  const Vector3d spike = seq.frames[7][kRWrist], neighbour = seq.frames[6][kRWrist];
  EXPECT_LT((spike - neighbour).norm(), 0.1);  // the glitch is gone
}

TEST(TwoBoneIk, MeetsReachableTargetsWithTheElbowInThePolePlane) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  IkConfig cfg;
  const double a = 0.28, b = 0.25;
  const Vector3d S(0.1, 1.4, 0);
  for (int i = 0; i < 2000; ++i) {
    Vector3d dir(u(rng), u(rng), u(rng));
    if (dir.norm() < 0.1) continue;
    dir.normalize();
    const double d = 0.15 + (0.95 * (a + b) - 0.15) * (0.5 + 0.5 * u(rng));
    const Vector3d T = S + d * dir;
    const Vector3d P = S + 0.3 * Vector3d(u(rng), u(rng), u(rng));
    const auto r = solveTwoBone(S, T, P, S + Vector3d(0, -0.3, -0.1), a, b, cfg);
    if (r.usedDefaultSwivel) continue;
    EXPECT_LT((r.wrist - T).norm(), 1e-3) << i;  // within 1 mm
    EXPECT_NEAR((r.elbow - S).norm(), a, 1e-9);
    EXPECT_NEAR((r.wrist - r.elbow).norm(), b, 1e-9);
    const Vector3d n = (T - S).cross(P - S).normalized();
    EXPECT_LT(std::abs((r.elbow - S).dot(n)), 1e-6) << i;  // in the plane of shoulder, target, pole
    EXPECT_GT((r.elbow - S).dot(P - S - (P - S).dot(dir) * dir), 0) << i;  // on the pole's side
  }
}

TEST(TwoBoneIk, NeverNaNForDegenerateInput) {
  IkConfig cfg;
  const Vector3d S(0, 1.4, 0), def(0, 1.0, -0.2);
  const double nan = std::nan("");
  struct Case {
    Vector3d target, pole;
    const char* what;
  } cases[] = {
      {S + Vector3d(0.4, 0, 0), S + Vector3d(0.8, 0, 0), "pole on the shoulder-target line"},
      {S + Vector3d(3, 0, 0), S + Vector3d(0, -1, 0), "unreachable"},
      {S, S + Vector3d(0, -1, 0), "target at the shoulder"},
      {S + Vector3d(0.3, 0, 0), S, "pole at the shoulder"},
      {Vector3d(nan, 0, 0), Vector3d(nan, nan, nan), "NaN"},
      {S + Vector3d(0.01, 0, 0), S + Vector3d(0, 0, 1), "closer than the elbow limit"},
  };
  for (const auto& c : cases) {
    for (double len : {0.28, 0.0}) {
      const auto r = solveTwoBone(S, c.target, c.pole, def, len, 0.25, cfg);
      EXPECT_TRUE(r.elbow.allFinite() && r.wrist.allFinite() && r.hinge.allFinite()) << c.what << " len " << len;
      EXPECT_NEAR(r.hinge.norm(), 1.0, 1e-9) << c.what;
    }
  }
  // Unreachable: the arm points at the target, at (soft IK: approaching) full extension; just
  // inside the soft zone the wrist falls short of the target a little.
  const auto r = solveTwoBone(S, S + Vector3d(3, 0, 0), S + Vector3d(0, -1, 0), def, 0.28, 0.25, cfg);
  EXPECT_LE((r.wrist - S).norm(), 0.53 + 1e-9);  // never beyond full extension
  EXPECT_GT((r.wrist - S).norm(), 0.52);
  EXPECT_NEAR((r.wrist - S).normalized().x(), 1.0, 1e-9);
  const auto soft = solveTwoBone(S, S + Vector3d(0.525, 0, 0), S + Vector3d(0, -1, 0), def, 0.28, 0.25, cfg);
  EXPECT_LT((soft.wrist - S).norm(), 0.525);
  EXPECT_GT((soft.wrist - S).norm(), 0.515);
}

TEST(IkSolver, WristsReachTheSourceAndTheElbowsKeepItsPlane) {
  const Rig rig = Rig::standard();
  IkSolver ik(rig);
  const PoseFrame src = violinistPose();
  const RigPose& pose = ik.solve(src, 1.0);
  for (int side = 0; side < 2; ++side) {
    const Bone up = side ? kBRUpperArm : kBLUpperArm, lo = side ? kBRLowerArm : kBLLowerArm, ha = side ? kBRHand : kBLHand;
    const Joint jS = side ? kRShoulder : kLShoulder, jE = side ? kRElbow : kLElbow, jW = side ? kRWrist : kLWrist;
    const double a = rig.length(lo, up), b = rig.length(ha, lo);
    const double ratio = (a + b) / ((src[jE] - src[jS]).norm() + (src[jW] - src[jE]).norm());
    const Vector3d S = pose.head[up];
    const Vector3d target = S + (src[jW] - src[jS]) * ratio;
    EXPECT_LT((pose.head[ha] - target).norm(), 1e-3) << side;
    EXPECT_NEAR((pose.head[lo] - S).norm(), a, 1e-9);
    const Vector3d n = (src[jW] - src[jS]).cross(src[jE] - src[jS]).normalized();
    EXPECT_LT(std::abs((pose.head[lo] - S).dot(n)), 1e-6) << side;
  }
  // Forward kinematics keep every bone's length.
  for (int b = 1; b < kBoneCount; ++b)
    EXPECT_NEAR((pose.head[b] - pose.head[rig.parent[b]]).norm(), (rig.rest[b] - rig.rest[rig.parent[b]]).norm(), 1e-9);
  // Skinning a point of the lower arm's rest pose lands on the posed bone.
  const Vector3d mid = 0.5 * (rig.rest[kBLLowerArm] + rig.rest[kBLHand]);
  EXPECT_LT((pose.apply(rig, kBLLowerArm, mid) - 0.5 * (pose.head[kBLLowerArm] + pose.head[kBLHand])).norm(), 1e-9);
}

TEST(IkSolver, SmallSourceMotionGivesSmallTurnsAndTheCapHolds) {
  const Rig rig = Rig::standard();
  IkSolver ik(rig);
  RigPose prev = ik.solve(violinistPose(0), 1.0);
  for (int i = 1; i < 300; ++i) {  // a bow stroke at 30 fps
    const RigPose& p = ik.solve(violinistPose(i * 0.05), 1.0);
    for (int b = 0; b < kBoneCount; ++b) {
      EXPECT_LT(angleDeg(p.rotation[b], prev.rotation[b]), 6.0) << kBoneNames[b] << " frame " << i;
      EXPECT_GE(p.rotation[b].dot(prev.rotation[b]), 0.0);  // no sign flips
    }
    prev = p;
  }
  IkConfig capped;
  capped.maxDegreesPerFrame = 2;
  IkSolver ik2(rig, capped);
  RigPose a = ik2.solve(violinistPose(0), 1.0);
  PoseFrame jump = violinistPose(0);
  jump[kRWrist] = jump[kRShoulder] + Vector3d(0, -0.5, 0);  // the bow arm drops at once
  const RigPose& b = ik2.solve(jump, 1.0);
  for (int k = 0; k < kBoneCount; ++k) EXPECT_LE(angleDeg(b.rotation[k], a.rotation[k]), 2.0 + 1e-6) << kBoneNames[k];
}

TEST(IkSolver, DegenerateFramesStayFiniteAndSolvingDoesNotAllocate) {
  IkSolver ik(Rig::standard());
  PoseFrame zero;
  for (auto& p : zero) p.setZero();
  PoseFrame straight = violinistPose();
  straight[kLElbow] = 0.5 * (straight[kLShoulder] + straight[kLWrist]);  // a straight arm
  const std::size_t before = duet::test::allocationsOnThisThread();
  for (const PoseFrame* f : {&zero, &straight, &zero}) {
    const RigPose& p = ik.solve(*f);
    for (int b = 0; b < kBoneCount; ++b) {
      EXPECT_TRUE(p.rotation[b].coeffs().allFinite()) << kBoneNames[b];
      EXPECT_TRUE(p.head[b].allFinite()) << kBoneNames[b];
    }
  }
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

#include "animator/synth/synth.hpp"
#include "common/bundle.hpp"
#include "common/tempo_curve.hpp"
#include "duet/prepare.hpp"
#include "duet/render.hpp"
#include "midi_builder.hpp"

TEST(PrepareMotion, PosesFromAVideoAreAlignedToTheReferenceThroughItsSoundtrack) {
  namespace tools = duet::tools;
  const fs::path dir = fs::temp_directory_path() / ("duet-prepmotion-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto bytes = duet::test::smallDuet(8, 100);
  std::ofstream(dir / "score.mid", std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  const auto score = duet::midi::read(dir / "score.mid");
  // The video's soundtrack: both parts at 0.8x after 1.5 s; its exact timing is known.
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont("timgm");
  ro.leadInSeconds = 1.5;
  ro.curve = duet::TempoCurve::parse("beat,ratio\n0,0.8\n", "video");
  const auto take = tools::renderMidi(score, ro);
  duet::audio::write(dir / "video.wav", take.audio);
  // Poses on the video's timeline: the bow hand rises and falls once per score bar (2.4 s of
  // reference time), so where it peaks says which timeline the poses are on.
  PoseSequence seq;
  for (double t = 0; t < take.audio.seconds(); t += 1.0 / 30) {
    PoseFrame f = violinistPose();
    const double tau = take.liveToReference(t);
    f[kRWrist].y() += 0.1 * std::sin(2 * 3.14159265358979 * tau / 2.4);
    seq.times.push_back(t);
    seq.frames.push_back(f);
  }
  writePoseCsv(dir / "video-poses.csv", seq);
  tools::PrepareOptions po;
  po.midi = dir / "score.mid";
  po.out = dir / "bundle";
  po.soundfont = animator::synth::resolveSoundfont("fluid");
  po.motion = dir / "video-poses.csv";
  po.motionAudio = dir / "video.wav";
  const auto rep = tools::prepare(po, {});
  const auto b = duet::bundle::Bundle::open(dir / "bundle");
  ASSERT_EQ(b.manifest().motion, "motion.csv");
  EXPECT_NE(b.manifest().motionSource.find("aligned to the reference through video.wav"), std::string::npos);
  const auto onRef = readPoseCsv(b.file(b.manifest().motion));
  EXPECT_GT(rep.motionFrames, 500u);  // ~19 s of reference at 30 fps
  // The peaks of the bow hand now fall at reference times 0.6 + 2.4 k.
  int checked = 0;
  for (std::size_t i = 1; i + 1 < onRef.size(); ++i) {
    const double y0 = onRef.frames[i - 1][kRWrist].y(), y1 = onRef.frames[i][kRWrist].y(), y2 = onRef.frames[i + 1][kRWrist].y();
    if (y1 > y0 && y1 >= y2 && onRef.times[i] > 1.0 && onRef.times[i] < 18.0) {
      const double k = std::round((onRef.times[i] - 0.6) / 2.4);
      EXPECT_NEAR(onRef.times[i], 0.6 + 2.4 * k, 0.1) << "peak " << i;
      ++checked;
    }
  }
  EXPECT_GE(checked, 5);
  fs::remove_all(dir);
}
