// Motion benchmark: the IK binding's cost per frame (target: <= 50 us) and the pose
// preprocessing (normalise + 5-frame median) on a 10-minute synthetic violinist at 30 fps.
// Prints figures; not a test.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "animator/motion/ik.hpp"
#include "animator/motion/pose.hpp"

using namespace animator::motion;
using Clock = std::chrono::steady_clock;

int main() {
  const double fps = 30;
  const int n = static_cast<int>(600 * fps);
  PoseSequence seq;
  for (int i = 0; i < n; ++i) {
    const double t = i / fps;
    PoseFrame f;
    const double sway = 0.03 * std::sin(2 * M_PI * t / 4.0), bow = std::sin(2 * M_PI * t / 1.3);
    f[kHips] = {sway, 0.95, 0};
    f[kRHip] = {sway - 0.09, 0.92, 0};
    f[kLHip] = {sway + 0.09, 0.92, 0};
    f[kRKnee] = {-0.10, 0.50, 0.02};
    f[kLKnee] = {0.10, 0.50, 0.02};
    f[kSpine] = {1.2 * sway, 1.06, 0};
    f[kThorax] = {1.5 * sway, 1.22, 0.01};
    f[kNeck] = {1.7 * sway, 1.44, 0.02};
    f[kHead] = {1.8 * sway, 1.54, 0.04};
    f[kLShoulder] = {1.5 * sway + 0.18, 1.40, 0};
    f[kRShoulder] = {1.5 * sway - 0.18, 1.40, 0};
    f[kLElbow] = {0.25, 1.18, 0.15};
    f[kLWrist] = {0.22 + 0.01 * std::sin(6 * t), 1.35, 0.38};
    f[kRElbow] = {-0.35 + 0.05 * bow, 1.20, 0.10};
    f[kRWrist] = {-0.20 + 0.25 * bow, 1.28 + 0.03 * bow, 0.30};
    seq.times.push_back(t);
    seq.frames.push_back(f);
  }
  auto t0 = Clock::now();
  normalise(seq);
  medianFilter(seq, 5);
  const double prepMs = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  IkSolver ik(Rig::standard());
  std::vector<double> us;
  us.reserve(seq.size());
  double sink = 0;
  for (const auto& f : seq.frames) {
    const auto a = Clock::now();
    const RigPose& p = ik.solve(f);
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - a).count());
    sink += p.head[kBRHand].x();
  }
  std::sort(us.begin(), us.end());
  std::printf("motion: %d frames (10 min at 30 fps)\n", n);
  std::printf("  normalise + 5-frame median: %.1f ms in all (%.2f us per frame)\n", prepMs, 1000 * prepMs / n);
  std::printf("  IK per frame: p50 %.2f us, p99 %.2f us, max %.1f us (target <= 50 us)\n", us[us.size() / 2],
              us[static_cast<std::size_t>(0.99 * us.size())], us.back());
  std::printf("  (checksum %.3f)\n", sink);
  return 0;
}
