#pragma once
// `duet prepare`: reads the reference MIDI, assigns roles, synthesizes the reference piano,
// aligns the rehearsal to it with multiscale DTW, precomputes the rehearsal features and writes
// a piece bundle (see common/bundle.hpp).
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "animator/motion/generator.hpp"

#include "duet/roles.hpp"
#include "tracker/alignment.hpp"
#include "tracker/dtw.hpp"
#include "tracker/features.hpp"

namespace duet::tools {

struct PrepareOptions {
  std::filesystem::path midi;
  std::optional<std::filesystem::path> rehearsal;
  std::filesystem::path out;
  std::filesystem::path soundfont;  // for the reference piano
  RoleChoice roles;
  tracker::FeatureConfig features;
  tracker::AlignmentConfig alignment;  // the representation of the rehearsal's alignment to the reference
  tracker::DtwConfig dtw;
  std::string title;
  // The violin in the room: the tracker's microphone hears the animator's violin from the
  // loudspeakers. The bundle then also holds the rehearsal's features with the violin part
  // mixed in at the rehearsal's timing, this many dB under the piano (through `soundfont`, the
  // animator's default sound), and the tracker takes the cheaper of the two at every frame.
  // NaN: none (a bundle without a violin part never has it).
  double violinReferenceDb = 6.0;
  // Optional body motion: a pose CSV (normalised and median-filtered here). With motionAudio
  // (the soundtrack of the video the poses came from) its times are on that recording's
  // timeline and are put onto the reference's by DTW against the rendered reference (all parts).
  // Without a pose file the score-driven generator makes the motion from the violin part
  // (motion.csv, source "generated"); a bundle without a violin part gets none.
  std::optional<std::filesystem::path> motion, motionAudio;
  double motionFps = 30;
  animator::motion::GeneratorConfig generator;
};

struct PrepareReport {
  bundle::Roles roles;
  std::vector<std::string> warnings;
  double referenceSeconds = 0, rehearsalSeconds = 0;
  double alignSeconds = 0;   // wall time of the alignment (its frames and the DTW)
  std::size_t dtwCells = 0;
  double meanCost = 0;
  std::size_t motionFrames = 0;
  double motionAlignCost = -1;  // mean DTW cost of the motion's audio against the reference
};

PrepareReport prepare(const PrepareOptions& opt, const std::function<void(const std::string&)>& progress);

}  // namespace duet::tools
