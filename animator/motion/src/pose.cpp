#include "animator/motion/pose.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>

#include "common/csv.hpp"
#include "common/error.hpp"

namespace animator::motion {

PoseFrame PoseSequence::at(double t) const {
  PoseFrame f;
  for (auto& v : f) v.setZero();
  if (frames.empty()) return f;
  if (t <= times.front()) return frames.front();
  if (t >= times.back()) return frames.back();
  const auto it = std::upper_bound(times.begin(), times.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - times.begin());
  const double a = (t - times[i - 1]) / (times[i] - times[i - 1]);
  for (int j = 0; j < kJointCount; ++j) f[j] = (1 - a) * frames[i - 1][j] + a * frames[i][j];
  return f;
}

PoseSequence readPoseCsv(const std::filesystem::path& path) {
  const auto t = duet::csv::Table::read(path, "pose file");
  std::vector<std::string> expected = {"time_s"};
  for (const char* j : kJointNames) {
    for (const char* c : {"_x", "_y", "_z"}) expected.push_back(std::string(j) + c);
  }
  if (t.header() != expected) {
    std::string text = expected[0];
    for (std::size_t i = 1; i < expected.size(); ++i) text += "," + expected[i];
    throw duet::Error(path.string() + ":1: the header must be '" + text.substr(0, 60) +
                      "...' (time_s, then x,y,z of the 15 joints in the documented order)");
  }
  PoseSequence seq;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    const double time = t.number(r, 0);
    if (!seq.times.empty() && time <= seq.times.back())
      throw duet::Error(t.where(r) + ": time " + t.cell(r, 0) + " does not increase");
    PoseFrame f;
    for (std::size_t j = 0; j < kJointCount; ++j)
      f[j] = Eigen::Vector3d(t.number(r, 1 + 3 * j), t.number(r, 2 + 3 * j), t.number(r, 3 + 3 * j));
    seq.times.push_back(time);
    seq.frames.push_back(f);
  }
  if (seq.frames.empty()) throw duet::Error(path.string() + ": no pose frames");
  return seq;
}

void writePoseCsv(const std::filesystem::path& path, const PoseSequence& seq) {
  std::ofstream out(path);
  if (!out) throw duet::Error(path.string() + ": cannot write the pose file");
  out << "time_s";
  for (const char* j : kJointNames) out << "," << j << "_x," << j << "_y," << j << "_z";
  out << "\n";
  char buf[64];
  for (std::size_t i = 0; i < seq.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.4f", seq.times[i]);
    out << buf;
    for (const auto& p : seq.frames[i]) {
      std::snprintf(buf, sizeof buf, ",%.5f,%.5f,%.5f", p.x(), p.y(), p.z());
      out << buf;
    }
    out << "\n";
  }
  if (!out) throw duet::Error(path.string() + ": write failed");
}

PoseFrame playingPose(double bow) {
  PoseFrame f;
  f[kHips] = {0, 0.95, 0};
  f[kRHip] = {-0.09, 0.92, 0};
  f[kLHip] = {0.09, 0.92, 0};
  f[kRKnee] = {-0.10, 0.50, 0.02};
  f[kLKnee] = {0.10, 0.50, 0.02};
  f[kSpine] = {0, 1.06, 0};
  f[kThorax] = {0, 1.22, 0};
  f[kNeck] = {0, 1.44, 0};
  f[kHead] = {0.02, 1.54, 0.02};
  f[kLShoulder] = {0.18, 1.40, 0};
  f[kRShoulder] = {-0.18, 1.40, 0};
  // The violin points forward-left from the chin; the left hand holds its neck near the scroll.
  f[kLElbow] = {0.26, 1.14, 0.22};
  f[kLWrist] = {0.38, 1.40, 0.38};
  // The bow arm: at the frog the hand is near the strings, at the tip out to the right.
  const double t = 0.5 * (std::clamp(bow, -1.0, 1.0) + 1.0);
  auto lerp = [t](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return Eigen::Vector3d(a + t * (b - a)); };
  f[kRElbow] = lerp({-0.16, 1.16, 0.20}, {-0.40, 1.12, 0.10});
  f[kRWrist] = lerp({0.06, 1.33, 0.30}, {-0.52, 1.20, 0.22});
  return f;
}

namespace {
double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}
}  // namespace

void normalise(PoseSequence& seq, const NormaliseConfig& cfg) {
  if (seq.frames.empty()) return;
  // Facing: the mean shoulder line (performer's right -> left) is turned onto +x about y.
  if (cfg.faceAudience) {
    Eigen::Vector3d across = Eigen::Vector3d::Zero();
    for (const auto& f : seq.frames) across += (f[kLShoulder] - f[kRShoulder]) + (f[kLHip] - f[kRHip]);
    across.y() = 0;
    if (across.norm() > 1e-9) {
      const double angle = std::atan2(across.z(), across.x());  // rotate by +angle about y: x -> across
      const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
      for (auto& f : seq.frames)
        for (auto& p : f) p = r * p;
    }
  }
  // Scale: the median hips -> head distance becomes cfg.height.
  std::vector<double> h;
  for (const auto& f : seq.frames) h.push_back((f[kHead] - f[kHips]).norm());
  const double mh = median(h);
  const double scale = mh > 1e-6 && cfg.height > 0 ? cfg.height / mh : 1.0;
  for (auto& f : seq.frames)
    for (auto& p : f) p *= scale;
  if (cfg.centre) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    double lowest = 1e300;
    for (const auto& f : seq.frames) {
      mean += f[kHips];
      lowest = std::min({lowest, f[kLKnee].y(), f[kRKnee].y()});
    }
    mean /= double(seq.frames.size());
    // Knees of a standing adult are ~0.5 m up; a seated violinist's too, near enough.
    const Eigen::Vector3d shift(-mean.x(), 0.5 * cfg.height / 0.6 - lowest, -mean.z());
    for (auto& f : seq.frames)
      for (auto& p : f) p += shift;
  }
}

void medianFilter(PoseSequence& seq, int width) {
  if (width < 3 || seq.frames.size() < 3) return;
  const int half = width / 2;
  const auto src = seq.frames;
  const int n = static_cast<int>(src.size());
  std::vector<double> w;
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - half), b = std::min(n - 1, i + half);
    for (int j = 0; j < kJointCount; ++j)
      for (int c = 0; c < 3; ++c) {
        w.clear();
        for (int k = a; k <= b; ++k) w.push_back(src[static_cast<std::size_t>(k)][j][c]);
        seq.frames[static_cast<std::size_t>(i)][j][c] = median(w);
      }
  }
}

}  // namespace animator::motion
