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
// Weight file (little-endian): the 8 bytes "DUETLSTM", then uint32 version (1), D (inputs), H
// (hidden), O (outputs), delay (frames), sampleRate, fps, fftSize; then float32 arrays, row-major:
// inMean[D], inStd[D], Wih[4H][D], Whh[4H][H], bih[4H], bhh[4H], Wfc[O][H], bfc[O], outMean[O],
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

class AudioModel {
 public:
  // Throws duet::Error naming the file and what is wrong (magic, version, sizes, truncation,
  // non-finite weights).
  static AudioModel load(const std::filesystem::path& path);
  // A model with random weights (tests, benchmarks).
  static AudioModel random(int inputs, int hidden, int outputs, int delay, unsigned seed);
  void save(const std::filesystem::path& path) const;

  // Raw network: z-scored features (T x D) -> z-scored outputs (T x O), no delay applied.
  Eigen::MatrixXf forward(const Eigen::MatrixXf& normalisedFeatures) const;
  // Poses for features from melSpectrogram(): one per feature frame, times k / fps, the delay
  // undone (the last `delay` frames see padding after the end), then median-filtered per joint
  // over `medianFrames` (as pose data are in the paper's pipeline; 1: raw).
  PoseSequence predict(const Eigen::MatrixXf& melFeatures, int medianFrames = 5) const;

  int inputs() const { return m_d; }
  int hidden() const { return m_h; }
  int outputs() const { return m_o; }
  int delay() const { return m_delay; }
  const MelConfig& mel() const { return m_mel; }

 private:
  int m_d = 0, m_h = 0, m_o = 0, m_delay = 0;
  MelConfig m_mel;
  Eigen::VectorXf m_inMean, m_inStd, m_bih, m_bhh, m_bfc, m_outMean, m_outStd;
  Eigen::MatrixXf m_wih, m_whh, m_wfc;
};

}  // namespace animator::motion
