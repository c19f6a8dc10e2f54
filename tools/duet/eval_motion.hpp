#pragma once
// The paper's motion metrics (Section 7.2), between a predicted and a true pose sequence:
//  - L1: the mean absolute difference of every joint coordinate, over the frames of the truth
//    (the prediction sampled at the truth's frame times);
//  - bowing attacks: on each axis, a frame where the right wrist's first difference changes sign
//    (the bow turns). A predicted attack within +-delta frames of a true one is a hit, at most
//    one per true attack (matched in time order); F1 per axis and their mean;
//  - the beat baseline: every beat of the score predicted as an attack, scored the same way.
// Pure: sequences in, numbers out.
#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "animator/motion/pose.hpp"

namespace duet::tools {

// Frames (indices) where the series' first difference changes sign. A zero difference keeps
// the previous direction (a held bow is not a turn).
std::vector<int> attackFrames(const std::vector<double>& series);

struct AttackScore {
  std::size_t truth = 0, predicted = 0, hits = 0;
  double precision = 0, recall = 0, f1 = 0;
};
// Greedy one-to-one matching within +-delta frames. No attacks on either side: F1 = 1; on one
// side only: 0.
AttackScore scoreAttacks(const std::vector<int>& truth, const std::vector<int>& predicted, int delta);

struct MotionScore {
  std::size_t frames = 0;
  double l1 = 0;
  int delta = 1;
  std::array<AttackScore, 3> axes;      // x, y, z of the right wrist
  std::array<AttackScore, 3> baseline;  // every beat an attack (empty without beats)
  bool haveBaseline = false;
  nlohmann::json toJson() const;
};

// `beatsS`: beat times in seconds on the truth's timeline (may be empty: no baseline).
MotionScore scoreMotion(const animator::motion::PoseSequence& predicted, const animator::motion::PoseSequence& truth,
                        int delta, const std::vector<double>& beatsS);

// The right wrist's x, y and z over time, prediction and truth, attacks marked.
void plotMotion(const animator::motion::PoseSequence& predicted, const animator::motion::PoseSequence& truth,
                int delta, const std::filesystem::path& png, const std::string& title);

// Beat times: one number (seconds) per line; a first line that is not a number is a header.
std::vector<double> readBeats(const std::filesystem::path& path);

}  // namespace duet::tools
