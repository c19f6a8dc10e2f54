#pragma once
// Pose from a rehearsal video (the paper's basic path): OpenCV reads the video, a 2-D keypoint
// model (COCO's 17 keypoints) runs through OpenCV's DNN module on every frame, an optional
// temporal lifting model (VideoPose3D-style) turns the 2-D sequence into 3-D, and the keypoints
// are mapped onto the 15 joints of the pose CSV.
//
// Model contracts (ONNX, or any format cv::dnn::readNet reads):
//  - keypoints: input 1x3xHxW (RGB; scaled to 0..1, then ImageNet mean/std unless
//    normalize = false); output either heatmaps 1x17xhxw (SimpleBaseline, HRNet: the peak of
//    channel j is keypoint j) or 17 x (y, x, score) in 0..1 of the input (MoveNet-style);
//  - lift: input 1xTx17x2 (T frames centred on the one lifted, keypoints in VideoPose3D's screen
//    normalisation: x / w * 2 - 1, y / w * 2 - h / w), output 1x1x17x3 or 1xTx17x3 (the centre
//    frame), camera coordinates (x right, y down, z away from the camera).
// Without a lifting model the joints lie in the image plane (z = 0).
#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "animator/motion/pose.hpp"

namespace duet::tools {

// COCO order: nose, l_eye, r_eye, l_ear, r_ear, l_shoulder, r_shoulder, l_elbow, r_elbow,
// l_wrist, r_wrist, l_hip, r_hip, l_knee, r_knee, l_ankle, r_ankle.
inline constexpr int kCocoKeypoints = 17;
struct Keypoint2d {
  double x = 0, y = 0, score = 0;  // pixels of the frame
};
using Coco2d = std::array<Keypoint2d, kCocoKeypoints>;
using Coco3d = std::array<Eigen::Vector3d, kCocoKeypoints>;  // y up, z toward the camera

// The peak of each heatmap (channels x h x w, row-major), refined a quarter cell toward the
// higher neighbour, in the coordinates of a frame of frameW x frameH.
Coco2d decodeHeatmaps(const float* maps, int h, int w, int frameW, int frameH);
// The 15 joints from COCO keypoints (hips, spine, thorax and neck interpolated on the trunk;
// the head between the ears, or at the nose when the ears are not seen).
animator::motion::PoseFrame cocoToJoints(const Coco3d& k, const Coco2d* scores = nullptr);

struct PoseVideoOptions {
  std::filesystem::path video, model;
  std::optional<std::filesystem::path> lift;
  int inputW = 192, inputH = 256;
  bool normalize = true;  // ImageNet mean/std after scaling to 0..1
  int liftFrames = 27;
};
struct PoseVideoReport {
  std::size_t frames = 0;
  double fps = 0, meanScore = 0;
  int width = 0, height = 0;
};
animator::motion::PoseSequence poseFromVideo(const PoseVideoOptions& opt, PoseVideoReport* report,
                                             const std::function<void(double)>& progress = {});

}  // namespace duet::tools
