#include "duet/pose_video.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.hpp"

namespace duet::tools {
using animator::motion::PoseFrame;
namespace mo = animator::motion;

Coco2d decodeHeatmaps(const float* maps, int h, int w, int frameW, int frameH) {
  Coco2d out;
  for (int j = 0; j < kCocoKeypoints; ++j) {
    const float* m = maps + static_cast<std::size_t>(j) * h * w;
    const auto best = static_cast<int>(std::max_element(m, m + h * w) - m);
    const int r = best / w, c = best % w;
    double x = c, y = r;
    if (c > 0 && c + 1 < w) x += 0.25 * (m[best + 1] > m[best - 1] ? 1 : m[best + 1] < m[best - 1] ? -1 : 0);
    if (r > 0 && r + 1 < h) y += 0.25 * (m[best + w] > m[best - w] ? 1 : m[best + w] < m[best - w] ? -1 : 0);
    out[static_cast<std::size_t>(j)] = {(x + 0.5) * frameW / w, (y + 0.5) * frameH / h, m[best]};
  }
  return out;
}

PoseFrame cocoToJoints(const Coco3d& k, const Coco2d* scores) {
  using namespace mo;
  PoseFrame f;
  const Eigen::Vector3d hips = 0.5 * (k[11] + k[12]), shoulders = 0.5 * (k[5] + k[6]);
  f[kHips] = hips;
  f[kRHip] = k[12];
  f[kRKnee] = k[14];
  f[kLHip] = k[11];
  f[kLKnee] = k[13];
  f[kSpine] = hips + 0.25 * (shoulders - hips);
  f[kThorax] = hips + 0.6 * (shoulders - hips);
  f[kNeck] = shoulders + 0.09 * (shoulders - hips);
  const bool ears = !scores || ((*scores)[3].score > 0.1 && (*scores)[4].score > 0.1);
  f[kHead] = ears ? Eigen::Vector3d(0.5 * (k[3] + k[4])) : k[0];
  f[kLShoulder] = k[5];
  f[kLElbow] = k[7];
  f[kLWrist] = k[9];
  f[kRShoulder] = k[6];
  f[kRElbow] = k[8];
  f[kRWrist] = k[10];
  return f;
}

namespace {
cv::dnn::Net readModel(const std::filesystem::path& p, const char* what) {
  if (!std::filesystem::exists(p)) throw Error(p.string() + ": " + what + " model not found");
  try {
    return cv::dnn::readNet(p.string());
  } catch (const cv::Exception& e) {
    throw Error(p.string() + ": cannot load the " + what + " model: " + e.msg);
  }
}
}  // namespace

mo::PoseSequence poseFromVideo(const PoseVideoOptions& opt, PoseVideoReport* report, const std::function<void(double)>& progress) {
  if (!std::filesystem::exists(opt.video)) throw Error(opt.video.string() + ": video not found");
  cv::VideoCapture cap(opt.video.string());
  if (!cap.isOpened()) throw Error(opt.video.string() + ": cannot read the video (OpenCV/FFmpeg)");
  const double fps = cap.get(cv::CAP_PROP_FPS) > 0 ? cap.get(cv::CAP_PROP_FPS) : 30.0;
  const double total = cap.get(cv::CAP_PROP_FRAME_COUNT);
  auto net = readModel(opt.model, "keypoint");
  std::vector<Coco2d> seq2d;
  cv::Mat frame, rgb;
  int fw = 0, fh = 0;
  double scoreSum = 0;
  while (cap.read(frame)) {
    fw = frame.cols;
    fh = frame.rows;
    cv::cvtColor(frame, rgb, cv::COLOR_BGR2RGB);
    cv::Mat blob = cv::dnn::blobFromImage(rgb, 1.0 / 255, cv::Size(opt.inputW, opt.inputH), cv::Scalar(), false, false, CV_32F);
    if (opt.normalize) {
      const float mean[3] = {0.485f, 0.456f, 0.406f}, stdev[3] = {0.229f, 0.224f, 0.225f};
      for (int c = 0; c < 3; ++c) {
        cv::Mat plane(opt.inputH, opt.inputW, CV_32F, blob.ptr<float>(0, c));
        plane = (plane - mean[c]) / stdev[c];
      }
    }
    cv::Mat out;
    try {
      net.setInput(blob);
      out = net.forward();
    } catch (const cv::Exception& first) {
      // OpenCV 4.6 fuses an elementwise product after a convolution as if it were per channel;
      // some graphs only run with layer fusion off. Try once more that way.
      bool ok = false;
      if (seq2d.empty()) {
        try {
          net.enableFusion(false);
          net.setInput(blob);
          out = net.forward();
          ok = true;
        } catch (const cv::Exception&) {
        }
      }
      if (!ok) throw Error(opt.model.string() + ": the keypoint model failed on frame " + std::to_string(seq2d.size()) + ": " + first.msg);
    }
    Coco2d k;
    if (out.dims == 4 && out.size[1] == kCocoKeypoints) {
      k = decodeHeatmaps(out.ptr<float>(), out.size[2], out.size[3], fw, fh);
    } else if (out.total() == kCocoKeypoints * 3) {
      const float* p = out.ptr<float>();
      for (int j = 0; j < kCocoKeypoints; ++j) k[static_cast<std::size_t>(j)] = {p[3 * j + 1] * fw, p[3 * j] * fh, p[3 * j + 2]};
    } else {
      throw Error(opt.model.string() + ": the keypoint model's output has " + std::to_string(out.total()) +
                  " values: expected 17 heatmaps (1x17xhxw) or 17 x (y, x, score)");
    }
    for (const auto& kp : k) scoreSum += kp.score;
    seq2d.push_back(k);
    if (progress && total > 0 && seq2d.size() % 30 == 0) progress(double(seq2d.size()) / total);
  }
  if (seq2d.empty()) throw Error(opt.video.string() + ": the video has no frames");

  // 3-D: lifted, or the image plane (y up, z toward the camera: the audience).
  std::vector<Coco3d> seq3d(seq2d.size());
  if (opt.lift) {
    auto lift = readModel(*opt.lift, "lifting");
    const int t = std::max(1, opt.liftFrames), half = t / 2;
    for (std::size_t i = 0; i < seq2d.size(); ++i) {
      const int sizes[4] = {1, t, kCocoKeypoints, 2};
      cv::Mat in(4, sizes, CV_32F);
      for (int d = 0; d < t; ++d) {
        const auto src = static_cast<std::size_t>(std::clamp<long>(static_cast<long>(i) + d - half, 0, static_cast<long>(seq2d.size()) - 1));
        for (int j = 0; j < kCocoKeypoints; ++j) {
          const auto& kp = seq2d[src][static_cast<std::size_t>(j)];
          in.ptr<float>(0, d, j)[0] = static_cast<float>(kp.x / fw * 2 - 1);
          in.ptr<float>(0, d, j)[1] = static_cast<float>(kp.y / fw * 2 - double(fh) / fw);
        }
      }
      cv::Mat out;
      try {
        lift.setInput(in);
        out = lift.forward();
      } catch (const cv::Exception& e) {
        throw Error(opt.lift->string() + ": the lifting model failed (it takes 1x" + std::to_string(t) + "x17x2; see --lift-frames): " + e.msg);
      }
      if (out.total() != kCocoKeypoints * 3 && out.total() != static_cast<std::size_t>(t) * kCocoKeypoints * 3)
        throw Error(opt.lift->string() + ": the lifting model's output has " + std::to_string(out.total()) + " values: expected 17 x 3 (or T x 17 x 3)");
      const float* p = out.ptr<float>() + (out.total() == kCocoKeypoints * 3 ? 0 : static_cast<std::size_t>(half) * kCocoKeypoints * 3);
      for (int j = 0; j < kCocoKeypoints; ++j)  // camera (x right, y down, z away) -> ours (x, up, toward)
        seq3d[i][static_cast<std::size_t>(j)] = {p[3 * j], -p[3 * j + 1], -p[3 * j + 2]};
    }
  } else {
    for (std::size_t i = 0; i < seq2d.size(); ++i)
      for (int j = 0; j < kCocoKeypoints; ++j) {
        const auto& kp = seq2d[i][static_cast<std::size_t>(j)];
        seq3d[i][static_cast<std::size_t>(j)] = {(kp.x - fw / 2.0) / fh, -(kp.y - fh / 2.0) / fh, 0.0};
      }
  }
  mo::PoseSequence seq;
  for (std::size_t i = 0; i < seq3d.size(); ++i) {
    seq.times.push_back(double(i) / fps);
    seq.frames.push_back(cocoToJoints(seq3d[i], &seq2d[i]));
  }
  if (report) {
    report->frames = seq.size();
    report->fps = fps;
    report->width = fw;
    report->height = fh;
    report->meanScore = scoreSum / double(seq2d.size() * kCocoKeypoints);
  }
  return seq;
}

}  // namespace duet::tools
