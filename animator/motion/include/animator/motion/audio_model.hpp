#pragma once
// The paper's audio-to-body model: the violin's sound in, the violinist's 15 joints out.
//
//  - input: a 128-band log-mel spectrogram at 30 fps (MelSpectrogram: 22.05 kHz mono, 2048-point
//    Hann window, hop 735 samples, HTK mel bands 30 Hz - 10 kHz, log10(power + 1e-6)), z-scored
//    with the training set's mean and deviation per band;
//  - an LSTM of 200 hidden units (PyTorch's gate order i, f, g, o) and a fully connected layer
//    to 45 outputs (15 joints x 3, z-scored with the training poses' statistics);
//  - the output is delayed by 6 frames: the pose of frame t comes out at step t + 6, so the model
//    hears 200 ms of what follows before it moves.
// Inference in Eigen; the input projection of every frame is one matrix product, the recurrence
// one matrix-vector product per frame.
//
// Beyond the paper (optional, weight file version 2): A = 3 more rows of the fully connected layer
// give, per frame, the logit that the right wrist turns there (a bowing attack) along x, y and z.
// predict() then picks the attacks (probability >= the file's threshold, the largest within
// +-2 frames) and makes the wrist's coordinate monotone between consecutive attacks of its axis
// (shapeStrokes), so the bow turns where the model hears a new stroke instead of wherever the
// regression wobbles. The pose regression alone scores below the beat baseline on the paper's
// attack F1 (bench/README.md); this is what lifts it above.
//
// Weight file (little-endian): the 8 bytes "DUETLSTM", then uint32 version (1 or 2), D (inputs),
// H (hidden), O (outputs), delay (frames), sampleRate, fps, fftSize; version 2 adds uint32 A
// (attack heads: 0 or 3) and float32 attackThreshold; then float32 arrays, row-major: inMean[D],
// inStd[D], Wih[4H][D], Whh[4H][H], bih[4H], bhh[4H], Wfc[O+A][H], bfc[O+A], outMean[O],
// outStd[O]. scripts/train-motion writes it (python3-torch); AudioModel::save writes the same.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "animator/motion/pose.hpp"

namespace animator::motion {

struct MelConfig {
  int sampleRate = 22050;
  double fps = 30;
  int fftSize = 2048;
  int bands = 128;
  double minHz = 30, maxHz = 10000;
};

// Frames of log-mel features, one row per frame (frame k centred at k / fps).
Eigen::MatrixXf melSpectrogram(const std::vector<float>& mono, const MelConfig& cfg = {});

// A float32 little-endian row-major matrix file (the data set's .features.f32 / .poses.f32).
// Throws duet::Error naming the file when it is missing or shorter than rows x cols.
Eigen::MatrixXf readFloat32Rows(const std::filesystem::path& path, Eigen::Index rows, Eigen::Index cols);

// The frames where p reaches `threshold` and is the largest within +-radius (the first of equal
// values): the attacks an attack head predicts.
std::vector<int> pickAttacks(const std::vector<float>& p, float threshold, int radius = 2);
// The closest monotone sequence (least squares; pool adjacent violators), increasing or not.
std::vector<double> isotonic(const std::vector<double>& y, bool increasing);
// `s` made monotone between consecutive attacks with alternating direction (the start direction
// the one closer to `s` in L1); `ramp` per frame keeps each stroke strictly monotone, so that the
// first difference changes sign exactly at the attacks (attacks at the ends are ignored).
std::vector<double> shapeStrokes(const std::vector<double>& s, const std::vector<int>& attacks, double ramp = 1e-5);

struct PredictOptions {
  int medianFrames = 5;       // per joint, as pose data are in the paper's pipeline; 1: raw
  bool shapeStrokes = true;   // use the attack heads, when the model has them
};

class AudioModel {
 public:
  // Throws duet::Error naming the file and what is wrong (magic, version, sizes, truncation,
  // non-finite weights).
  static AudioModel load(const std::filesystem::path& path);
  // A model with random weights (tests, benchmarks); `heads` attack heads (0 or 3).
  static AudioModel random(int inputs, int hidden, int outputs, int delay, unsigned seed, int heads = 0);
  void save(const std::filesystem::path& path) const;

  // Raw network: z-scored features (T x D) -> z-scored outputs and attack logits (T x (O + A)),
  // no delay applied.
  Eigen::MatrixXf forward(const Eigen::MatrixXf& normalisedFeatures) const;
  // Poses for features from melSpectrogram(): one per feature frame, times k / fps, the delay
  // undone (the last `delay` frames see padding after the end), median-filtered per joint, then
  // with attack heads the right wrist's strokes shaped (see above).
  PoseSequence predict(const Eigen::MatrixXf& melFeatures, const PredictOptions& options = {}) const;

  int inputs() const { return m_d; }
  int hidden() const { return m_h; }
  int outputs() const { return m_o; }
  int delay() const { return m_delay; }
  int attackHeads() const { return m_heads; }
  float attackThreshold() const { return m_threshold; }
  const MelConfig& mel() const { return m_mel; }

 private:
  int m_d = 0, m_h = 0, m_o = 0, m_delay = 0, m_heads = 0;
  float m_threshold = 0.5f;
  MelConfig m_mel;
  Eigen::VectorXf m_inMean, m_inStd, m_bih, m_bhh, m_bfc, m_outMean, m_outStd;
  Eigen::MatrixXf m_wih, m_whh, m_wfc;
};

}  // namespace animator::motion
