#pragma once
// Pose sequences: 15 joints in 3-D on the reference timeline, the body motion the avatar plays.
//
// CSV (documented in animator/README.md): a header `time_s` then `<joint>_x,<joint>_y,<joint>_z`
// for the joints in kJointNames' order; metres; y up, z toward the audience, x to the
// performer's left. Rows in increasing time (30 fps by default).
//
// As in the paper, a sequence is normalised (centred over the hips, turned to face the audience,
// scaled to a standard height) and then median-filtered per joint over 5 frames.
#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace animator::motion {

enum Joint : int {
  kHips, kRHip, kRKnee, kLHip, kLKnee, kSpine, kThorax, kNeck, kHead,
  kLShoulder, kLElbow, kLWrist, kRShoulder, kRElbow, kRWrist, kJointCount
};
inline constexpr std::array<const char*, kJointCount> kJointNames = {
    "hips", "r_hip", "r_knee", "l_hip", "l_knee", "spine", "thorax", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist"};

using PoseFrame = std::array<Eigen::Vector3d, kJointCount>;

struct PoseSequence {
  std::vector<double> times;      // seconds on the reference timeline, increasing
  std::vector<PoseFrame> frames;  // one per time
  std::size_t size() const { return frames.size(); }
  // The pose at reference time t: linear between frames, held outside.
  PoseFrame at(double t) const;
};

// Throws duet::Error naming the file, the line and the problem (header, column count, a
// non-number, NaN, time not increasing).
PoseSequence readPoseCsv(const std::filesystem::path& path);
void writePoseCsv(const std::filesystem::path& path, const PoseSequence& seq);

struct NormaliseConfig {
  double height = 0.60;  // hips -> head distance after scaling (metres; an adult's is ~0.6)
  bool faceAudience = true;
  bool centre = true;
};
// Centres the mean hips at x = z = 0 (and the lowest knee at y = 0.5), turns the mean shoulder
// line to +x (so the performer faces +z), and scales the median hips->head distance to
// cfg.height. A sequence with no usable frames is returned unchanged.
void normalise(PoseSequence& seq, const NormaliseConfig& cfg = {});
// A standing violinist's playing posture (normalised): the violin up on the left shoulder, the
// left hand at the scroll, the bow arm at `bow` (-1 = at the frog, +1 = at the tip).
PoseFrame playingPose(double bow = 0);

// Per joint and coordinate, the median of a window of `width` frames (odd; edges use what is
// there).
void medianFilter(PoseSequence& seq, int width = 5);

}  // namespace animator::motion
