#pragma once
// A learned frame embedding: a linear projection of the feature extractor's unit spectrum part
// (now and a few frames back) and its unit onset part, trained so that the same music played on
// different pianos, in different rooms, with noise and with the violin leaking in, lands close,
// and different music close by in time lands far (a discriminant analysis whose classes are the
// moments of a piece; see tracker/README.md "A representation for any piano").
//
//   x(t) = [s(t - lag_0), ..., s(t - lag_n), o(t)]   s, o: the unit spectrum / onset parts
//   z    = x(t) - mean
//   e(t) = W z + W2 relu(W1 z + b1)                   (outDims), then normalised
//
// Version 1 files are the linear projection alone (no hidden layer); version 2 adds the hidden
// layer of `hidden` units (a residual on the projection, trained by scripts/train_embedding.py).
//
// The model is a versioned binary file (models/frame-embedding-v1.bin, made by
// duet-train-embedding); FeatureConfig::embedding names it and a bundle's manifest records the
// name, so the live side computes the same projection as the rehearsal did.
//
// EmbeddingTrainer holds the training: scatter matrices of aligned pairs (the same moment in two
// renderings: "within") and of nearby pairs (two moments 0.1-2 s apart: "between"), and the
// generalised eigenproblem  Sb v = lambda (Sw + eps I) v  whose leading vectors are W's rows.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace tracker {

struct EmbeddingModel {
  static constexpr std::uint32_t kVersion = 2;  // reads 1 and 2; writes 1 without a hidden layer
  int bins = 0;                 // spectrum bins of the features it was trained on (+1 floor each part)
  int sampleRate = 22050, hopSamples = 441, windowSamples = 2048;  // ... and their analysis
  std::vector<int> specLags;    // frames back of each spectrum copy in the input (0 = now)
  bool onsets = true;           // the onset part is in the input
  int outDims = 0;
  std::vector<float> mean;      // inDims()
  std::vector<float> w;         // outDims x inDims, row-major
  std::vector<float> eigenvalues;  // outDims, informational (between / within variance)
  int hidden = 0;               // units of the hidden layer; 0: the linear projection alone
  std::vector<float> b1;        // hidden
  std::vector<float> w1;        // hidden x inDims, row-major
  std::vector<float> w2;        // outDims x hidden, row-major

  int partDims() const { return bins + 1; }
  int inDims() const { return partDims() * (static_cast<int>(specLags.size()) + (onsets ? 1 : 0)); }
  int maxLag() const;

  // Throws duet::Error naming the file and the problem (magic, version, sizes, NaN, trailing bytes).
  static EmbeddingModel read(const std::filesystem::path& path);
  void write(const std::filesystem::path& path) const;
  // read() once per path per process (the features of a rehearsal and of the live side share it).
  static std::shared_ptr<const EmbeddingModel> shared(const std::filesystem::path& path);
  // A FeatureConfig::embedding value: a path (contains '/' or ends in ".bin") or a model name,
  // looked up as models/<name>.bin in the data folder (common/data_dir.hpp).
  static std::filesystem::path resolve(const std::string& nameOrPath);
};

// Assembles x(t) from the stream of unit parts: a ring of the last 2 maxLag + 1 spectrum parts.
// Realtime-safe after construction.
class EmbeddingInput {
 public:
  EmbeddingInput(int partDims, std::vector<int> specLags, bool onsets);
  void reset() noexcept;
  // The lags are in the rehearsal's time: at a tempo ratio r (rehearsal seconds per live
  // second) lag L reads the live frame L / r back (as the onset memory does), so a slow take's
  // context covers the same music as the rehearsal's. r in [0.5, 2]; 1 = as trained.
  void setTempo(double ratio) noexcept;
  // spec, onset: unit parts (partDims floats each). Writes dims() floats to x.
  void push(const float* spec, const float* onset, float* x) noexcept;
  int dims() const { return m_part * (static_cast<int>(m_lags.size()) + (m_onsets ? 1 : 0)); }

 private:
  int m_part;
  std::vector<int> m_lags, m_live;  // trained lags; the live frames they read now
  bool m_onsets;
  int m_len, m_head = 0, m_filled = 0;
  std::vector<float> m_ring;  // m_len x m_part
};

class EmbeddingTrainer {
 public:
  explicit EmbeddingTrainer(int inDims);
  // The same moment in two renderings (both also count toward the mean the model subtracts).
  void addSame(const float* xa, const float* xb);
  // Two different moments (near in time; of the same or two renderings).
  void addDifferent(const float* xa, const float* xb);
  std::size_t samePairs() const { return m_nSame; }
  std::size_t differentPairs() const { return m_nDiff; }
  // The leading outDims directions; regularisation = eps as a share of Sw's mean diagonal.
  // Fills mean, w and eigenvalues of `model` (its bins / lags / onsets are the caller's).
  void solve(int outDims, double regularisation, EmbeddingModel& model) const;

 private:
  int m_n;
  std::vector<double> m_sw, m_sb, m_sum;  // n x n, n x n, n
  std::size_t m_nSame = 0, m_nDiff = 0, m_nSum = 0;
};

}  // namespace tracker
