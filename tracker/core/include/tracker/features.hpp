#pragma once
// Frame features for tracking and alignment, after Dixon's MATCH and Arzt & Widmer:
// a semitone log-frequency spectrum (linear bins below `linearBelowHz`, where FFT resolution is
// coarser than a semitone, one bin per semitone above), its half-wave rectified difference from
// the previous frame (onsets; each bin's onset decays over onsetDecaySeconds, so the frames just
// after an onset still carry it) and a 12-bin chroma, each normalised to unit length, combined
// with weights into one unit vector so that the local cost between two frames is 1 - dot(a, b)
// in [0, 1].
//
// Each part gets one extra "nothing here" dimension: a silent frame's spectrum part is exactly
// (0, ..., 0, 1) and a frame without onsets has a difference part (0, ..., 0, 1), so silence
// matches silence and sustained sound matches sustained sound at cost 0.
//
// Stationary noise (hum, hiss, a fan, a room's floor) is removed per bin before compression by
// a minimum-statistics floor estimate, so a noisy hall and a clean rehearsal give alike vectors.
//
// Example (defaults): 22050 Hz, 2048-sample Hann window (93 ms), 441-sample hop (20 ms):
// 34 linear bins up to 370 Hz plus 58 semitone bins up to 10.5 kHz = 92 bins; the feature vector
// has 2 * (92 + 1) + 13 = 199 dimensions, and the embedding's 48 outputs + 1 make 248.
// Frame t covers the samples ending at t * hop (causal).
#include <memory>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/config.hpp"
#include "common/dot.hpp"
#include "common/fft.hpp"
#include "tracker/embedding.hpp"
#include "tracker/transcriber.hpp"

namespace tracker {

struct FeatureConfig {
  int sampleRate = 22050;
  int hopSamples = 441;
  int windowSamples = 2048;
  double linearBelowHz = 370.0;
  double maxHz = 10500.0;
  double compression = 1.0;      // s = log(1 + compression * power)
  double onsetWeight = 0.3;      // share of the onset part in the dot product, 0..1
  double chromaWeight = 0.15;    // share of a 12-bin chroma part (timbre- and octave-robust)
  double silenceDb = -55.0;      // frames with RMS below this (dBFS) count as silent
  double spectrumFloor = 0.5;    // the "nothing here" value in the spectrum part
  double onsetFloor = 1.0;       // the "nothing here" value in the onset part
  // Stationary noise removal (minimum statistics): the noise floor of each bin is the minimum
  // of its power over the last noiseWindowSeconds (in 0.5 s blocks); noiseSubtract times it is
  // removed from the power before compression. 0 disables it. A clean recording's floor is ~0.
  double noiseSubtract = 1.0;
  double noiseWindowSeconds = 8.0;
  // Onset memory: each bin's onset value decays with this time constant instead of vanishing
  // the next frame (after DLNCO features), so the frames after an onset still say which notes
  // began and how long ago; 0 disables it.
  double onsetDecaySeconds = 0.1;
  // A learned frame embedding (tracker/embedding.hpp) as a fourth part, after the chroma: its
  // share of the dot product (0: none, the model is not even loaded) and the model, a name under
  // models/ in the data folder or a path. The spectrum part gets what the other parts leave.
  double embeddingWeight = 0.5;
  std::string embedding = "frame-embedding-v1";
  // A transcription front end (tracker/transcriber.hpp: basic-pitch's network as a stream) as a
  // fifth part, last: its onset activations for the 88 keys and a "nothing here" value, with this
  // share of the dot product (0: none, the model is not loaded). The network looks ahead, so
  // every part of a frame is delayed until its transcription is ready (delayFrames(), 10 frames
  // = 200 ms at the defaults), on the rehearsal as on the live side, and the tracker carries the
  // position it finds forward by the delay at the tempo. sampleRate must be 22050.
  double transcriptionWeight = 0.0;
  std::string transcription = "basic-pitch";  // a folder under models/ in the data folder, or a path
  int transcriptionLookahead = 8;             // frames (11.6 ms) of audio its CQT waits for, [0, 16]
  double transcriptionFloor = 0.05;

  double hopSeconds() const { return double(hopSamples) / sampleRate; }
  // A frame is stamped at its window's end; what it holds is centred this long before.
  double centreSeconds() const { return 0.5 * windowSamples / sampleRate; }
  double spectrumWeight() const { return 1.0 - onsetWeight - chromaWeight - embeddingWeight - transcriptionWeight; }
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, FeatureConfig& c);
void readConfig(duet::config::Reader& r, FeatureConfig& c);
nlohmann::json toJson(const FeatureConfig& c);
// A bundle manifest's feature config: it holds the complete config of its time, so a key it lacks
// is newer than the bundle and takes the value that reproduces how its features were made
// (onsetDecaySeconds 0, embeddingWeight 0), not today's default.
void readBundleConfig(const nlohmann::json& featureConfig, duet::config::Reader& r, FeatureConfig& c);

// Streaming extractor. Not thread-safe; process() is realtime-safe (no allocation after
// construction, no locks, no syscalls).
class FeatureExtractor {
 public:
  explicit FeatureExtractor(const FeatureConfig& cfg);
  ~FeatureExtractor();
  FeatureExtractor(const FeatureExtractor&) = delete;
  FeatureExtractor& operator=(const FeatureExtractor&) = delete;

  int dimensions() const { return m_dims; }
  int bins() const { return m_bins; }
  // Where the embedding part starts in a feature vector (its size: dimensions() - offset); -1: none.
  int embeddingOffset() const { return m_model ? m_embOffset : -1; }
  // Centre frequency of a spectrum bin (for chroma folding).
  double binHz(int bin) const;
  // The pitch class (0 = C) a spectrum bin folds into in the chroma part.
  int pitchClass(int bin) const { return m_chromaOf[static_cast<std::size_t>(bin)]; }
  // Consumes exactly hopSamples new samples and writes one feature vector (dimensions() floats).
  // Returns the frame's RMS level in dBFS.
  double process(const float* hop, float* featureOut) noexcept;
  void reset() noexcept;
  // The live side's onset memory decays in the rehearsal's time: at a tempo ratio r (rehearsal
  // seconds per live second) its time constant is onsetDecaySeconds / r, so a slow take's tails
  // cover the same music as the rehearsal's and do not pull the alignment toward 1:1 after each
  // onset. The embedding's context lags follow the same ratio. Realtime-safe; 1 = the rehearsal's
  // own tempo.
  void setTempo(double ratio) noexcept;

  // Frames a vector comes out after its audio (0 without the transcription part): process()
  // call i returns frame i - delayFrames() (frame 0 while i is smaller).
  int delayFrames() const { return m_delay; }
  // Where the transcription part starts (its size: dimensions() - offset); -1: none.
  int transcriptionOffset() const { return m_stream ? m_trOffset : -1; }

  // Whole-signal convenience (offline): frames = floor(len / hop), delayed as process() is.
  std::vector<float> computeAll(const std::vector<float>& signal, std::size_t* frames);

 private:
  FeatureConfig m_cfg;
  int m_bins = 0, m_dims = 0;
  std::vector<int> m_binOfFft;        // FFT bin -> feature bin (-1: unused)
  std::vector<int> m_chromaOf;        // feature bin -> pitch class
  std::vector<float> m_window, m_ring, m_frame, m_spec, m_prevSpec, m_onsetMem;
  // Minimum statistics: per bin, the minimum of the current block and of the last blocks.
  std::vector<float> m_blockMin, m_blockMins;  // m_blockMins: blocks x bins
  int m_blockFrames = 25, m_blocks = 16, m_blockPos = 0, m_blocksFilled = 0, m_blockHead = 0;
  std::size_t m_ringPos = 0;
  float m_onsetKeep = 0.f;
  std::unique_ptr<duet::fft::RealFft> m_fft;
  std::shared_ptr<const EmbeddingModel> m_model;
  std::unique_ptr<EmbeddingInput> m_embIn;
  std::vector<float> m_embX, m_embBias, m_unitSpec, m_unitOnset;  // bias = W * mean
  std::vector<float> m_embH, m_embHBias;  // the hidden layer's units and W1 mean - b1 (version 2 models)
  int m_embOffset = 0;
  double computeFrame(const float* hop, float* out) noexcept;  // every part but the transcription
  std::unique_ptr<StreamingTranscriber> m_stream;
  int m_delay = 0, m_trOffset = 0;
  static constexpr int kActRing = 64;
  std::vector<float> m_act, m_popNote, m_popOnset;  // onset activations by transcriber frame
  long long m_actNewest = -1, m_calls = 0;
  std::vector<float> m_pending;  // (delay + 1) x dims: the frames waiting for their transcription
  std::vector<double> m_pendingDb;
};

// Low-resolution features for the rough position estimator: the spectrum part and the onset
// part of a full feature vector each folded to 12 pitch classes, plus the two "nothing here"
// dimensions, normalised: 26 dimensions. Frames are averaged over `poolFrames` before folding.
class ChromaProjector {
 public:
  explicit ChromaProjector(const FeatureExtractor& fx);
  static constexpr int kDims = 26;
  // Folds one full vector into out (kDims floats, not normalised; accumulate then normalise()).
  void accumulate(const float* full, float* out) const noexcept;
  static void normalise(float* v) noexcept;

 private:
  std::vector<int> m_class;  // spectrum bin -> pitch class
  int m_bins;
};

using duet::dot;

// Cost between two feature vectors: 1 - dot, clamped to [0, 1]. Realtime-safe.
inline float frameCost(const float* a, const float* b, int dims) noexcept {
  const float c = 1.f - dot(a, b, dims);
  return c < 0.f ? 0.f : (c > 1.f ? 1.f : c);
}

// out[j] = frameCost(live, rows + j * dims, dims) for j in [lo, hi). Realtime-safe.
void frameCosts(const float* live, const float* rows, int dims, std::size_t lo, std::size_t hi, float* out) noexcept;

}  // namespace tracker
