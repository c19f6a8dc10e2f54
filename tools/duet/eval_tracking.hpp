#pragma once
// The paper's assessment of a concert (its Section 7.1), from a duet recording alone: the live
// piano and the virtual violin, on one timeline.
//
//  1. Align the recorded live piano to the reference piano (tracker/alignment.hpp: the
//     features and basic-pitch's onsets, offline multiscale DTW): a map P
//     from the score's time to live time (where each score frame first sounded). It says where
//     the violin *should* have sounded: a violin note at score time tau belongs at P(tau) (the
//     paper's "estimated violin": the reference violin warped onto the pianist's timing).
//  2. Align the recorded violin to the reference violin: a map V; the note sounded at V(tau),
//     refined by matching the spectra around the onset rigidly (attacks happen in real time).
//  3. The latency at each violin onset: delta = V(tau) - P(tau) (> 0: the violin is late), in
//     ms and in 16th notes of the pianist's local tempo (the score's bpm at tau divided by the
//     slope of P). Its average absolute deviation is the paper's figure of merit.
//
// Pure: audio in, numbers out. `duet eval tracking` reads the files and draws the figure (the
// paper's Figure 9: latency in 16ths and tempo in bpm over time, bar lines marked).
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/alignment.hpp"
#include "tracker/dtw.hpp"
#include "tracker/features.hpp"

namespace duet::tools {

struct DuetRecording {
  std::vector<float> livePiano, liveViolin;  // mono, features.sampleRate, one timeline
  std::vector<float> refPiano, refViolin;    // rendered from the score, same rate
};

struct LatencyPoint {
  double liveS = 0;    // where the note should have sounded
  double refS = 0;     // the note's score time
  double latencyS = 0; // sounded - should have
  double sixteenths = 0;
  double bpm = 0;      // the pianist's tempo there
};

struct DuetAssessment {
  std::vector<LatencyPoint> onsets;
  std::vector<std::pair<double, double>> tempo;  // (live s, bpm), every 0.25 s
  std::vector<std::pair<int, double>> bars;      // (bar number, live s of its downbeat)
  double meanAbsMs = 0, medianAbsMs = 0, signedMeanMs = 0, p95AbsMs = 0, meanAbs16ths = 0;
  double within50 = 0;
  double pianoCost = 0, violinCost = 0;  // mean DTW costs (0 = identical features)
  nlohmann::json toJson() const;
};

// The alignment of a concert's recording: the piano microphone hears the violin from the
// loudspeakers, and basic-pitch transcribes it too, so a tenth of each frame stays the features
// (hall and leak cases: 92.0% within 100 ms with the onsets alone, 97.6-99.8% with 0.75-0.9;
// tracker/README.md, "Offline alignment").
tracker::AlignmentConfig concertAlignment();

DuetAssessment assessDuet(const DuetRecording& rec, const midi::File& score, int violinTrack,
                          const tracker::FeatureConfig& features, const tracker::AlignmentConfig& alignment = concertAlignment(),
                          const tracker::DtwConfig& dtw = {},
                          const std::function<void(const std::string&)>& say = {});

void plotDuet(const DuetAssessment& a, const std::filesystem::path& png, const std::string& title);

}  // namespace duet::tools
