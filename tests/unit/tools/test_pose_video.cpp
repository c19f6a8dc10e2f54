// `duet pose`'s plumbing with small ONNX models the project made itself
// (scripts/make_pose_fixtures.py): a video is read with OpenCV, the keypoint model runs through
// OpenCV's DNN module, heatmap peaks become keypoints, the optional lifting model makes 3-D,
// and COCO's keypoints land on the pose CSV's joints. No real pose model is reachable here.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.hpp"
#include "duet/eval_motion.hpp"
#include "duet/pose_video.hpp"

using namespace duet::tools;
namespace fs = std::filesystem;
namespace mo = animator::motion;

namespace {
// The bow hand's dot: it sweeps 10 px right and back every 20 frames.
double wristX(int frame) {
  const int phase = frame % 20;
  return 3 + (phase < 10 ? phase : 20 - phase);
}
// Keypoint j's dot is in cell j of a 5x4 grid of 16x16 cells (the fixture model's contract).
cv::Point2d dot(int j, int frame) {
  const int r = j / 5, c = j % 5;
  return {c * 16 + (j == 10 ? wristX(frame) : 8.0), r * 16 + 8.0};
}
fs::path writeVideo(int frames) {
  const fs::path p = fs::temp_directory_path() / ("duet-pose-" + std::to_string(::getpid()) + ".avi");
  cv::VideoWriter w(p.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30, cv::Size(80, 64));
  EXPECT_TRUE(w.isOpened());
  for (int f = 0; f < frames; ++f) {
    cv::Mat img(64, 80, CV_8UC3, cv::Scalar(0, 0, 0));
    for (int j = 0; j < kCocoKeypoints; ++j) cv::circle(img, dot(j, f), 1, cv::Scalar(255, 255, 255), cv::FILLED);
    w.write(img);
  }
  return p;
}
PoseVideoOptions options(const fs::path& video) {
  PoseVideoOptions o;
  o.video = video;
  o.model = fs::path(DUET_TEST_DATA) / "pose/keypoints.onnx";
  o.inputW = 80;
  o.inputH = 64;
  o.normalize = false;
  return o;
}
}  // namespace

TEST(PoseVideo, HeatmapPeaksAndTheCocoToJointMapping) {
  std::vector<float> maps(17 * 8 * 10, 0.0f);
  for (int j = 0; j < 17; ++j) maps[static_cast<std::size_t>(j * 80 + (j % 8) * 10 + 3)] = 1.0f + j;
  const auto k = decodeHeatmaps(maps.data(), 8, 10, 100, 80);
  for (int j = 0; j < 17; ++j) {
    EXPECT_NEAR(k[j].x, 3.5 * 10, 1e-9);
    EXPECT_NEAR(k[j].y, (j % 8 + 0.5) * 10, 1e-9);
    EXPECT_FLOAT_EQ(k[j].score, 1.0f + j);
  }
  Coco3d c;
  for (int j = 0; j < 17; ++j) c[j] = Eigen::Vector3d(j, 2 * j, 0);
  const auto f = cocoToJoints(c);
  EXPECT_EQ(f[mo::kRWrist], c[10]);
  EXPECT_EQ(f[mo::kLShoulder], c[5]);
  EXPECT_EQ(f[mo::kHips], 0.5 * (c[11] + c[12]));
  EXPECT_EQ(f[mo::kHead], 0.5 * (c[3] + c[4]));
}

TEST(PoseVideo, AVideoThroughTheKeypointModelGivesTheBowHandsPath) {
  const auto video = writeVideo(60);
  PoseVideoReport rep;
  const auto seq = poseFromVideo(options(video), &rep);
  ASSERT_EQ(seq.size(), 60u);
  EXPECT_EQ(rep.width, 80);
  EXPECT_NEAR(seq.times[30], 1.0, 1e-9);
  std::vector<double> x;
  for (int f = 0; f < 60; ++f) {
    // In the image plane: x = (px - w/2) / h.
    const double expected = (dot(10, f).x + 0.5 - 40) / 64;  // the dot covers pixels x-1 .. x+1
    EXPECT_NEAR(seq.frames[static_cast<std::size_t>(f)][mo::kRWrist].x(), expected, 1.6 / 64) << f;
    EXPECT_EQ(seq.frames[static_cast<std::size_t>(f)][mo::kRWrist].z(), 0.0);
    x.push_back(seq.frames[static_cast<std::size_t>(f)][mo::kRWrist].x());
  }
  // The bow turns (frames 10, 20, ... of the dot's sweep) are found where they are.
  const auto turns = attackFrames(x);
  EXPECT_GE(scoreAttacks({10, 20, 30, 40, 50}, turns, 1).f1, 0.9);
  fs::remove(video);
}

TEST(PoseVideo, TheLiftingModelMakesThreeD) {
  const auto video = writeVideo(30);
  auto o = options(video);
  o.lift = fs::path(DUET_TEST_DATA) / "pose/lift.onnx";
  o.liftFrames = 9;
  const auto seq = poseFromVideo(o, nullptr);
  ASSERT_EQ(seq.size(), 30u);
  for (const auto& f : seq.frames) {
    // The fixture lifts (x, y) to (x, y, 0.5 x) in camera space; ours has z toward the camera.
    EXPECT_NEAR(f[mo::kRWrist].z(), -0.5 * f[mo::kRWrist].x(), 1e-6);
    EXPECT_LT(f[mo::kLKnee].y(), f[mo::kNeck].y());  // camera y is down, ours up: lower rows come out lower
  }
  fs::remove(video);
}

TEST(PoseVideo, MissingOrWrongInputsAreNamedErrors) {
  const auto video = writeVideo(5);
  auto o = options(video);
  o.model = "/nonexistent/keypoints.onnx";
  EXPECT_THROW(poseFromVideo(o, nullptr), duet::Error);
  o = options("/nonexistent/video.mp4");
  EXPECT_THROW(poseFromVideo(o, nullptr), duet::Error);
  o = options(video);
  o.lift = fs::path(DUET_TEST_DATA) / "pose/lift.onnx";
  o.liftFrames = 5;  // the fixture takes 9 frames
  try {
    poseFromVideo(o, nullptr);
    ADD_FAILURE() << "a lifting model fed the wrong number of frames was accepted";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("lift"), std::string::npos) << e.what();
  }
  fs::remove(video);
}
