#pragma once
// Offline alignment of two recordings of the same music: `duet prepare` (a rehearsal to the
// score's synthesized reference) and `duet eval tracking` (a concert's piano and violin to their
// references) both go through alignRecordings().
//
// The representation: offline nothing has to wait, so basic-pitch's windowed onset activations
// (tracker/transcriber.hpp, NoteTranscriber::transcribe) are read at each feature frame's window
// centre with no delay at all and join the tracking features as another part:
//   frame = [ sqrt(1 - w) * features , sqrt(w) * unit(onsets[88], floor) ]
// a unit vector, so the DTW's local cost 1 - dot stays in [0, 1]. w = 0 is the features alone
// (no model is read), w = 1 the onsets alone. The onsets are the part that does not care which
// piano: a recorded grand in a hall and a soundfont render of the MIDI give the same keys'
// onsets, where their spectra differ (tracker/README.md, "Offline alignment").
//
// Example: a 5-minute rehearsal and its reference cost about 2 x 30 s of transcription here
// (about 10x real time each) and a second of DTW.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "tracker/dtw.hpp"
#include "tracker/features.hpp"
#include "tracker/transcriber.hpp"

namespace tracker {

// Defaults are duet prepare's, for a rehearsal of the piano alone (measured on 49 cases, five
// pianos, rooms and halls, eight real pianists: tracker/README.md, "Offline alignment"). A
// concert recording, where the violin leaks into the piano's microphone, is better aligned with
// some of the features kept (duet::tools::concertAlignment(), 0.9).
struct AlignmentConfig {
  double transcriptionWeight = 1.0;        // the onsets' share of each frame, [0, 1]; 1: the onsets alone
  std::string transcription = "basic-pitch";  // a model under models/, or a folder
  double transcriptionFloor = 0.05;        // the onset part's "nothing here" value
  // Staircases in the path at least this long become straight lines (tracker::straighten): a
  // held note or a rest aligned at the music's steady time. 0: the path as DTW gives it.
  double straightenSeconds = 0.0;
  // Onset anchors (anchorAtOnsets): where the path pairs an onset of one recording (a peak of its
  // strongest key's onset activation, at least anchorThreshold) with an onset of the other
  // within anchorToleranceSeconds, the two onsets are paired exactly, and between such anchors
  // the path becomes the straight line: between two onsets the music keeps its tempo, and what
  // DTW does inside a held chord or a rest (a staircase: one side lingers, the other catches
  // up) is arbitrary. Needs the transcription (a weight > 0).
  double anchorThreshold = 0.3;  // 0: no anchors
  double anchorToleranceSeconds = 0.06;
};
// The "alignment" section of a prepare / eval config. Reports errors through the reader.
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, AlignmentConfig& c);
void readConfig(duet::config::Reader& r, AlignmentConfig& c);
nlohmann::json toJson(const AlignmentConfig& c);
// The "dtw" section (radius, fullBelow).
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, DtwConfig& c);
void readConfig(duet::config::Reader& r, DtwConfig& c);
nlohmann::json toJson(const DtwConfig& c);

struct FrameMatrix {
  std::vector<float> data;  // rows x dims, row-major
  std::size_t rows = 0;
  int dims = 0;
  std::vector<float> onsetStrength;  // per row, the strongest key's onset activation; empty without a transcription
};

// The path re-drawn through onset anchors (AlignmentConfig::anchorThreshold, above): a and b are
// the two sides' onset strengths, one value per frame.
DtwPath anchorAtOnsets(const DtwPath& path, const std::vector<float>& a, const std::vector<float>& b, double threshold,
                       int toleranceFrames);

// Activation rows on the feature frames' grid: row i reads `a` at frame i's window centre
// ((i + 1) hop - window / 2, linearly interpolated). Each part with a weight > 0 (the notes,
// then the onsets) is its 88 values and `floor`, scaled to norm sqrt(weight); it is written at
// out + i * stride. Returns the number of values written per row (89 per part).
int activationRows(const NoteActivations& a, std::size_t rows, const FeatureConfig& fc, double noteWeight,
                   double onsetWeight, double floor, float* out, std::size_t stride);

// The alignment frames of features (rows x featureDims, unit vectors) and the activations of the
// same signal, combined as above.
FrameMatrix alignmentFrames(const std::vector<float>& features, std::size_t rows, int featureDims,
                            const NoteActivations* activations, const FeatureConfig& fc, const AlignmentConfig& ac);

// A signal (mono at fc.sampleRate) to alignment frames: the features of `fc` (without its online
// transcription part: offline the onsets come undelayed) and, when the weight is > 0, the
// windowed transcription. Throws duet::Error when the model cannot be read or fc.sampleRate is
// not the model's 22050 Hz.
FrameMatrix alignmentFrames(const std::vector<float>& signal, const FeatureConfig& fc, const AlignmentConfig& ac);

// The path from a's frames to b's: multiscale DTW, then straighten and the onset anchors as
// configured.
DtwPath alignFrames(const FrameMatrix& a, const FrameMatrix& b, const FeatureConfig& fc, const AlignmentConfig& ac,
                    const DtwConfig& dtw = {});

// The path from a's frames to b's (alignFrames over alignmentFrames of both). Throws when a
// side has fewer than two frames.
DtwPath alignRecordings(const std::vector<float>& a, const std::vector<float>& b, const FeatureConfig& fc,
                        const AlignmentConfig& ac, const DtwConfig& dtw = {});

}  // namespace tracker
