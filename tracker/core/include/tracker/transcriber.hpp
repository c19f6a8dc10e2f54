#pragma once
// A transcription front end: Spotify's basic-pitch (Bittner et al., "A lightweight
// instrument-agnostic model for polyphonic note transcription and multipitch estimation",
// ICASSP 2022), run from the weights its npm package ships (models/basic-pitch/, Apache-2.0).
//
// Per 2-s window of 22050 Hz mono audio (43 844 samples, 172 frames of 256 samples):
//   a constant-Q transform inside the model (9 octaves of 36 bins from 27.5 Hz, strided
//   correlations with a half-band decimation between octaves), 10 log10 |X|^2 normalised to [0, 1]
//   over the window, a folded batch norm, harmonic stacking (0.5, 1, 2 ... 7), then six small
//   convolutions giving per-frame sigmoids: the pitch contour (264 bins), the note activations
//   (88 keys, A0 = 0) and the onset activations (88).
// The graph and its pitfalls are written up in tracker/research/basic-pitch.md.
//
// transcribe() windows a whole signal so that output frame k is centred on input sample 256 k:
// windows start every 142 frames, with 15 frames of context kept on either side of the frames
// each contributes (basic-pitch's own inference keeps the same 15-frame margins, but advances by
// 141.27 frames, so its frames drift off the grid at every window boundary).
//
// NoteTranscriber is not real-time: each window is normalised as a whole, so a frame depends on
// audio up to 1.8 s after it, and a window costs about 0.5 G multiply-adds. StreamingTranscriber
// (below) is the live form. Both are pure (no threads, no devices).
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace tracker {

struct TranscriberModel {
  static constexpr int kSampleRate = 22050;
  static constexpr int kHop = 256;
  static constexpr int kWindow = 43844;  // 2 s - one hop
  static constexpr int kFrames = 172;    // per window
  static constexpr int kTaps = 256;      // CQT kernel and decimation filter length
  static constexpr int kOctaves = 9, kBinsPerOctave = 36, kBins = 309;
  static constexpr int kContour = 264, kNotes = 88;

  struct Conv {  // a 2-D convolution over (time, frequency), TF "SAME" padding, stride 1 in time
    int kt = 0, kf = 0, cin = 0, cout = 0, strideF = 1;
    std::vector<float> w;  // [kt][kf][cin][cout]
    std::vector<float> b;  // [cout]
  };

  std::vector<float> cqtRe, cqtIm;  // [kTaps][kBinsPerOctave], the top octave's kernels
  std::vector<float> lowpass;       // [kTaps], the decimation filter
  std::vector<float> binScale;      // [kBins], sqrt of each bin's filter length
  float logFloor = 0, logScale = 0, bnScale = 0, bnOffset = 0;
  Conv stack1, contour, note1, note2, onset1, onset2;

  // Reads <dir>/model.json (the TF.js graph's weight manifest) and its weight shard, by name.
  // Throws duet::Error naming the file and the problem (missing, truncated, a tensor's shape).
  static TranscriberModel read(const std::filesystem::path& dir);
  // read() once per directory per process.
  static std::shared_ptr<const TranscriberModel> shared(const std::filesystem::path& dir);
  // The shipped model: models/basic-pitch in the data folder (common/data_dir.hpp).
  static std::filesystem::path defaultDir();
  // A config's model: a name under models/ in the data folder, or (with a '/') a folder.
  static std::filesystem::path dirFor(const std::string& nameOrFolder);
};

struct NoteActivations {
  static constexpr double kHopSeconds = double(TranscriberModel::kHop) / TranscriberModel::kSampleRate;
  std::size_t frames = 0;   // frame k is centred on input sample 256 k
  std::vector<float> note;  // frames x 88, in (0, 1)
  std::vector<float> onset; // frames x 88, in (0, 1)
  // Linear interpolation of a key's activations at a time in seconds (clamped to the frames).
  float noteAt(int key, double seconds) const;
};

class NoteTranscriber {
 public:
  explicit NoteTranscriber(std::shared_ptr<const TranscriberModel> model);

  // One window: x holds kWindow samples; note and onset get kFrames x 88 values, contour (when
  // not null) kFrames x 264.
  void window(const float* x, float* note, float* onset, float* contour = nullptr);

  // A whole signal at 22050 Hz (any length; silence is padded around it).
  NoteActivations transcribe(const float* x, std::size_t n);

  // The same signal as a streaming front end with `lookaheadFrames` of future would see it:
  // every `blockFrames` frames a window that ends lookaheadFrames after the block (the rest of
  // it history) gives that block's frames. A block depends on no audio later than its last
  // frame + lookaheadFrames hops, so the front end's latency is lookaheadFrames hops for a
  // block's last frame and lookaheadFrames + blockFrames - 1 for its first. lookaheadFrames in
  // [0, kFrames - blockFrames], blockFrames in [1, kFrames]; costs kFrames / blockFrames windows
  // per window of output.
  NoteActivations transcribeCausal(const float* x, std::size_t n, int lookaheadFrames, int blockFrames);

 private:
  void cqt(const float* x);
  std::shared_ptr<const TranscriberModel> m_model;
  std::vector<float> m_oct, m_next, m_pad;          // decimation chain
  std::vector<double> m_re, m_im;                   // [kFrames][324]
  std::vector<float> m_spec;                        // [kFrames][kBins], normalised log
  std::vector<float> m_hs;                          // [kFrames][kContour][8]
  std::vector<float> m_a, m_b, m_c, m_d, m_patch, m_padded;  // layer buffers
};

// The same network as a stream, each frame computed once, for a live input. Its semantics are
// its own (not the windowed form's): a frame's CQT is taken when the input has reached
// `cqtLookaheadFrames` hops past the frame's centre, each octave reflected at the last sample
// there is, as at a window's end (the lower octaves' kernels reach up to 1.5 s ahead); the
// log spectrum is normalised by the minimum and maximum of the last 2 s (172 frames) instead of a
// window's; convolutions start from zeros at the stream's start. Frame k comes out when the input
// reaches 256 (k + latencyFrames()) + 1 samples. Feed a rehearsal through the same class so that
// both sides share these semantics.
//
// Allocation-free after construction; push() costs ~3 M multiply-adds per 256 samples. The
// CQT's look-ahead matters: on a generated piece (gen1, tonejs' piano live, a hall, the violin
// leaking) the onsets' offline DTW ceiling was 37.6% within 100 ms with 2 frames, 64.8% with 8
// and 70.1% with 16, against 68.2% for the windowed form.
struct StreamingTranscriberConfig {
  int cqtLookaheadFrames = 8;  // [0, 16]
};

class StreamingTranscriber {
 public:
  static constexpr int kNetworkLookahead = 10;  // onset head: 1 + note chain 1 + 2 + 3 + 3
  StreamingTranscriber(std::shared_ptr<const TranscriberModel> model, const StreamingTranscriberConfig& cfg = {});
  int latencyFrames() const { return m_cfg.cqtLookaheadFrames + kNetworkLookahead; }
  void reset();
  // Appends samples (22050 Hz mono) and computes every frame they complete.
  void push(const float* x, std::size_t n);
  // The completed frames not yet taken, oldest first: returns false when none is left; frame is
  // its index (centred on input sample 256 frame); note and onset get 88 values each.
  bool pop(long long& frame, float* note, float* onset);
  // The whole signal followed by latencyFrames() hops of silence, as NoteActivations.
  NoteActivations transcribe(const float* x, std::size_t n);

 private:
  struct Layer {  // one convolution over a ring of its input rows (each zero-padded in F)
    const TranscriberModel::Conv* conv = nullptr;
    int fin = 0, fout = 0, padF = 0, pt = 0, rowLen = 0;
    long long pushed = 0;
    std::vector<float> ring;  // kt rows of rowLen
    std::vector<float> out;
  };
  static Layer makeLayer(const TranscriberModel::Conv& c, int fin);  // kt <= 8
  static void resetLayer(Layer& l);
  // Pushes an input row; returns the output row (fout x cout) when one is complete, else null.
  static const float* pushRow(Layer& l, const float* row, bool relu);
  float level(int o, long long i) const;
  void step();  // the next HS row, through the network

  std::shared_ptr<const TranscriberModel> m_model;
  StreamingTranscriberConfig m_cfg;
  static constexpr int kRing = 8192;  // samples kept per decimation level
  std::vector<float> m_levels;        // kOctaves x kRing, final samples by absolute index
  std::vector<float> m_prov;          // kOctaves x kRing, the provisional tail
  long long m_final[TranscriberModel::kOctaves] = {};
  long long m_avail[TranscriberModel::kOctaves] = {};
  long long m_input = 0;  // samples pushed
  long long m_rows = 0;   // HS rows made
  std::vector<float> m_logRows;        // 172 x kBins, the last 2 s of log spectra
  std::vector<float> m_rowMin, m_rowMax;
  std::vector<float> m_spec, m_hs, m_concat;
  std::vector<double> m_re, m_im;
  std::vector<float> m_buf, m_lowpass, m_kre, m_kim;  // scratch; the CQT kernels as [bin][tap]
  Layer m_stack1, m_contour, m_note1, m_note2, m_onset1, m_onset2;
  std::vector<float> m_noteRing, m_onset1Ring;  // by row index, kRowRing rows
  static constexpr int kRowRing = 32;
  std::vector<float> m_outNote, m_outOnset;  // completed frames, kOut rows
  std::vector<long long> m_outFrame;
  static constexpr int kOut = 256;
  long long m_outHead = 0, m_outTail = 0;  // frames [tail, head) are waiting
};

}  // namespace tracker
