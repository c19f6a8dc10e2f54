#include "tracker/transcriber.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>

#include "common/data_dir.hpp"
#include "common/dot.hpp"
#include "common/error.hpp"

namespace tracker {
namespace {

using M = TranscriberModel;
constexpr int kAllBins = M::kOctaves * M::kBinsPerOctave;  // 324, the lowest 15 are dropped
constexpr int kHarmonics = 8;
// Harmonics 0.5, 1, 2 ... 7 as shifts along the CQT's bins: round(36 log2 h).
constexpr int kShift[kHarmonics] = {-36, 0, 36, 57, 72, 84, 93, 101};
constexpr int kFirstKept = 15;   // of the 142 frames a window contributes
constexpr int kKeptFrames = 142;

struct Tensor {
  std::vector<int> shape;
  std::vector<float> v;
};

std::map<std::string, Tensor> readTensors(const std::filesystem::path& dir) {
  const auto jsonPath = dir / "model.json";
  std::ifstream js(jsonPath);
  if (!js) throw duet::Error(jsonPath.string() + ": cannot open the transcription model");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(js);
  } catch (const nlohmann::json::exception& e) {
    throw duet::Error(jsonPath.string() + ": not JSON (" + e.what() + ")");
  }
  const auto& groups = j.value("weightsManifest", nlohmann::json::array());
  if (!groups.is_array() || groups.size() != 1 || !groups[0].contains("paths") || groups[0]["paths"].size() != 1 ||
      !groups[0]["paths"][0].is_string() || !groups[0].contains("weights") || !groups[0]["weights"].is_array())
    throw duet::Error(jsonPath.string() + ": expected one weights group with one shard");
  const auto shardPath = dir / groups[0]["paths"][0].get<std::string>();
  std::ifstream sh(shardPath, std::ios::binary);
  if (!sh) throw duet::Error(shardPath.string() + ": cannot open the weight shard");
  std::vector<char> bytes((std::istreambuf_iterator<char>(sh)), std::istreambuf_iterator<char>());
  std::map<std::string, Tensor> out;
  std::size_t off = 0;
  for (const auto& w : groups[0]["weights"]) {
    if (!w.is_object() || !w.contains("name") || !w.contains("shape") || !w.contains("dtype"))
      throw duet::Error(jsonPath.string() + ": a weight entry lacks its name, shape or dtype");
    std::size_t n = 1;
    Tensor t;
    for (const auto& d : w["shape"]) {
      const int v = d.get<int>();
      if (v < 0 || v > (1 << 24)) throw duet::Error(jsonPath.string() + ": a weight has an absurd shape");
      t.shape.push_back(v);
      n *= static_cast<std::size_t>(v);
    }
    const std::string dtype = w["dtype"].get<std::string>();
    if (dtype != "float32" && dtype != "int32")
      throw duet::Error(jsonPath.string() + ": weight " + w["name"].get<std::string>() + " has dtype " + dtype +
                        " (only float32 and int32 are read)");
    if (off + 4 * n > bytes.size())
      throw duet::Error(shardPath.string() + ": truncated (" + std::to_string(bytes.size()) + " bytes, the manifest needs more)");
    if (dtype == "float32") {
      t.v.resize(n);
      std::memcpy(t.v.data(), bytes.data() + off, 4 * n);
      out.emplace(w["name"].get<std::string>(), std::move(t));
    }
    off += 4 * n;
  }
  if (off != bytes.size())
    throw duet::Error(shardPath.string() + ": " + std::to_string(bytes.size() - off) + " bytes more than the manifest describes");
  return out;
}

const Tensor& need(const std::map<std::string, Tensor>& t, const std::filesystem::path& dir, const std::string& name,
                   std::vector<int> shape) {
  const auto it = t.find("StatefulPartitionedCall/model_1/" + name);
  if (it == t.end()) throw duet::Error((dir / "model.json").string() + ": no tensor " + name);
  if (it->second.shape != shape) throw duet::Error((dir / "model.json").string() + ": tensor " + name + " has an unexpected shape");
  for (float f : it->second.v)
    if (!std::isfinite(f)) throw duet::Error((dir / "model.json").string() + ": tensor " + name + " has a value that is not finite");
  return it->second;
}

float scalar(const std::map<std::string, Tensor>& t, const std::filesystem::path& dir, const std::string& name, std::vector<int> shape) {
  return need(t, dir, name, std::move(shape)).v.at(0);
}

M::Conv conv(const std::map<std::string, Tensor>& t, const std::filesystem::path& dir, const std::string& w, const std::string& b,
             int kt, int kf, int cin, int cout, int strideF) {
  M::Conv c;
  c.kt = kt;
  c.kf = kf;
  c.cin = cin;
  c.cout = cout;
  c.strideF = strideF;
  c.w = need(t, dir, w, {kt, kf, cin, cout}).v;
  c.b = need(t, dir, b, {cout}).v;
  return c;
}

float sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

// A window of the signal from sample `start` (which may be negative), zeros outside it.
void copyWindow(const float* x, std::size_t n, long long start, float* win) {
  for (int i = 0; i < M::kWindow; ++i) {
    const long long s = start + i;
    win[i] = s >= 0 && s < static_cast<long long>(n) ? x[s] : 0.f;
  }
}

enum class Act { kRelu, kSigmoid };

// out[T][Fout][cout] = act(b + sum in[t + dt - pt][f * s + df - pf][ci] w[dt][df][ci][co]), zero
// outside, as TF's "SAME" convolution (cross-correlation; no kernel flip).
void conv2d(const float* in, int T, int F, const M::Conv& c, Act act, float* out, std::vector<float>& padded,
            std::vector<float>& patch) {
  const int fout = (F + c.strideF - 1) / c.strideF;
  const int padF = std::max((fout - 1) * c.strideF + c.kf - F, 0);
  const int pf = padF / 2, pt = (c.kt - 1) / 2;
  const int fp = F + padF, tp = T + c.kt - 1;
  padded.assign(static_cast<std::size_t>(tp) * fp * c.cin, 0.f);
  for (int t = 0; t < T; ++t)
    std::memcpy(&padded[(static_cast<std::size_t>(t + pt) * fp + pf) * c.cin], in + static_cast<std::size_t>(t) * F * c.cin,
                sizeof(float) * static_cast<std::size_t>(F) * c.cin);
  const int k = c.kt * c.kf * c.cin, run = c.kf * c.cin;
  constexpr int kBlock = 8;  // output times per GEMM
  patch.resize(static_cast<std::size_t>(kBlock) * fout * k);
  using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMat> w(c.w.data(), k, c.cout);
  const Eigen::Map<const Eigen::RowVectorXf> bias(c.b.data(), c.cout);
  for (int t0 = 0; t0 < T; t0 += kBlock) {
    const int nt = std::min(kBlock, T - t0);
    for (int i = 0; i < nt; ++i)
      for (int f = 0; f < fout; ++f) {
        float* row = &patch[(static_cast<std::size_t>(i) * fout + f) * k];
        for (int dt = 0; dt < c.kt; ++dt)
          std::memcpy(row + dt * run, &padded[(static_cast<std::size_t>(t0 + i + dt) * fp + f * c.strideF) * c.cin],
                      sizeof(float) * run);
      }
    const Eigen::Map<const RowMat> p(patch.data(), nt * fout, k);
    Eigen::Map<RowMat> o(out + static_cast<std::size_t>(t0) * fout * c.cout, nt * fout, c.cout);
    o.noalias() = p * w;
    o.rowwise() += bias;
    if (act == Act::kRelu)
      o = o.cwiseMax(0.f);
    else
      o = o.unaryExpr([](float v) { return sigmoid(v); });
  }
}

}  // namespace

TranscriberModel TranscriberModel::read(const std::filesystem::path& dir) {
  const auto t = readTensors(dir);
  M m;
  m.cqtRe = need(t, dir, "cq_t2010v2_1/conv1d/ExpandDims_1", {1, kTaps, 1, kBinsPerOctave}).v;
  m.cqtIm = need(t, dir, "cq_t2010v2_1/conv1d_1/ExpandDims_1", {1, kTaps, 1, kBinsPerOctave}).v;
  m.lowpass = need(t, dir, "cq_t2010v2_1/conv1d_2/ExpandDims_1", {1, kTaps, 1, 1}).v;
  m.binScale = need(t, dir, "cq_t2010v2_1/Sqrt", {kBins, 1, 1}).v;
  m.logFloor = scalar(t, dir, "normalized_log_1/add/y", {});
  m.logScale = scalar(t, dir, "normalized_log_1/truediv", {});
  m.bnScale = scalar(t, dir, "batch_normalization/FusedBatchNormV3/Scaled", {1});
  m.bnOffset = scalar(t, dir, "batch_normalization/FusedBatchNormV3/Offset", {1});
  m.stack1 = conv(t, dir, "conv2d_1/Conv2D_weights", "conv2d_1/Conv2D_bn_offset", 3, 39, kHarmonics, 8, 1);
  m.contour = conv(t, dir, "contours-reduced/Conv2D/ReadVariableOp", "contours-reduced/BiasAdd/ReadVariableOp", 5, 5, 8, 1, 1);
  m.note1 = conv(t, dir, "conv2d_2/Conv2D/ReadVariableOp", "conv2d_2/BiasAdd/ReadVariableOp", 7, 7, 1, 32, 3);
  m.note2 = conv(t, dir, "conv2d_3/Conv2D/ReadVariableOp", "conv2d_3/BiasAdd/ReadVariableOp", 7, 3, 32, 1, 1);
  m.onset1 = conv(t, dir, "conv2d_4/Conv2D_weights", "conv2d_4/Conv2D_bn_offset", 5, 5, kHarmonics, 32, 3);
  m.onset2 = conv(t, dir, "conv2d_5/Conv2D/ReadVariableOp", "conv2d_5/BiasAdd/ReadVariableOp", 3, 3, 33, 1, 1);
  if (!(m.logFloor > 0) || !(m.logScale > 0)) throw duet::Error((dir / "model.json").string() + ": the log's constants are not positive");
  return m;
}

std::shared_ptr<const TranscriberModel> TranscriberModel::shared(const std::filesystem::path& dir) {
  static std::mutex mu;
  static std::map<std::string, std::shared_ptr<const TranscriberModel>> cache;
  const std::lock_guard<std::mutex> lock(mu);
  auto& slot = cache[std::filesystem::absolute(dir).lexically_normal().string()];
  if (!slot) slot = std::make_shared<const TranscriberModel>(read(dir));
  return slot;
}

std::filesystem::path TranscriberModel::defaultDir() { return dirFor("basic-pitch"); }

std::filesystem::path TranscriberModel::dirFor(const std::string& nameOrFolder) {
  if (nameOrFolder.find('/') != std::string::npos) return nameOrFolder;
  return duet::dataFile("models/" + nameOrFolder + "/model.json").parent_path();
}

float NoteActivations::noteAt(int key, double seconds) const {
  if (frames == 0 || key < 0 || key >= M::kNotes) return 0.f;
  const double x = std::clamp(seconds / kHopSeconds, 0.0, double(frames - 1));
  const auto i = static_cast<std::size_t>(x);
  const std::size_t i1 = std::min(i + 1, frames - 1);
  const float a = static_cast<float>(x - double(i));
  return note[i * M::kNotes + key] * (1 - a) + note[i1 * M::kNotes + key] * a;
}

NoteTranscriber::NoteTranscriber(std::shared_ptr<const TranscriberModel> model) : m_model(std::move(model)) {
  if (!m_model) throw duet::Error("NoteTranscriber: no model");
}

// The CQT of one window into m_re / m_im ([kFrames][324], lowest octave first): each octave a
// correlation with the top octave's kernels at a hop of 256 >> o over the signal decimated o
// times, reflect-padded by half a kernel.
void NoteTranscriber::cqt(const float* x) {
  const M& m = *m_model;
  m_re.assign(static_cast<std::size_t>(M::kFrames) * kAllBins, 0.0);
  m_im.assign(m_re.size(), 0.0);
  m_oct.assign(x, x + M::kWindow);
  using RowMatD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  RowMatD kern(M::kTaps, 2 * M::kBinsPerOctave);
  for (int k = 0; k < M::kTaps; ++k)
    for (int b = 0; b < M::kBinsPerOctave; ++b) {
      kern(k, b) = m.cqtRe[static_cast<std::size_t>(k) * M::kBinsPerOctave + b];
      kern(k, M::kBinsPerOctave + b) = m.cqtIm[static_cast<std::size_t>(k) * M::kBinsPerOctave + b];
    }
  RowMatD patch(M::kFrames, M::kTaps), res;
  constexpr int half = M::kTaps / 2;
  for (int o = 0; o < M::kOctaves; ++o) {
    const int len = static_cast<int>(m_oct.size()), hop = M::kHop >> o;
    if (len <= half) throw duet::Error("NoteTranscriber: an octave is shorter than half a kernel");  // not with kWindow
    m_pad.resize(static_cast<std::size_t>(len) + 2 * half);
    for (int i = 0; i < len + 2 * half; ++i) {
      int s = i - half;
      if (s < 0) s = -s;
      if (s >= len) s = 2 * (len - 1) - s;
      m_pad[static_cast<std::size_t>(i)] = m_oct[static_cast<std::size_t>(s)];
    }
    for (int t = 0; t < M::kFrames; ++t) {
      const std::size_t at = static_cast<std::size_t>(t) * hop;
      for (int k = 0; k < M::kTaps; ++k) patch(t, k) = at + k < m_pad.size() ? m_pad[at + k] : 0.0;
    }
    res.noalias() = patch * kern;
    const int base = (M::kOctaves - 1 - o) * M::kBinsPerOctave;
    for (int t = 0; t < M::kFrames; ++t)
      for (int b = 0; b < M::kBinsPerOctave; ++b) {
        m_re[static_cast<std::size_t>(t) * kAllBins + base + b] = res(t, b);
        m_im[static_cast<std::size_t>(t) * kAllBins + base + b] = -res(t, M::kBinsPerOctave + b);
      }
    if (o + 1 == M::kOctaves) break;
    // Decimate by 2: a 256-tap half-band low-pass over the signal zero-padded by 127 each side.
    const int outLen = (len - 2) / 2 + 1;
    m_next.resize(static_cast<std::size_t>(outLen));
    for (int n = 0; n < outLen; ++n) {
      double acc = 0;
      const int s0 = 2 * n - (M::kTaps / 2 - 1);
      const int k0 = std::max(0, -s0), k1 = std::min(M::kTaps, len - s0);
      for (int k = k0; k < k1; ++k) acc += double(m.lowpass[static_cast<std::size_t>(k)]) * m_oct[static_cast<std::size_t>(s0 + k)];
      m_next[static_cast<std::size_t>(n)] = static_cast<float>(acc);
    }
    m_oct.swap(m_next);
  }
}

void NoteTranscriber::window(const float* x, float* note, float* onset, float* contour) {
  const M& m = *m_model;
  cqt(x);
  // Magnitude of the kept bins, 10 log10 |X|^2, normalised to [0, 1] over the window, batch norm.
  m_spec.resize(static_cast<std::size_t>(M::kFrames) * M::kBins);
  float lo = INFINITY, hi = -INFINITY;
  for (int t = 0; t < M::kFrames; ++t)
    for (int b = 0; b < M::kBins; ++b) {
      const std::size_t src = static_cast<std::size_t>(t) * kAllBins + kFirstKept + b;
      const double s = m.binScale[static_cast<std::size_t>(b)];
      const double re = m_re[src] * s, im = m_im[src] * s;
      const float mag = static_cast<float>(std::sqrt(re * re + im * im));
      const float l = std::log(mag * mag + m.logFloor) * m.logScale;
      m_spec[static_cast<std::size_t>(t) * M::kBins + b] = l;
      lo = std::min(lo, l);
    }
  for (float& v : m_spec) {
    v -= lo;
    hi = std::max(hi, v);
  }
  for (float& v : m_spec) v = (hi > 0 ? v / hi : 0.f) * m.bnScale + m.bnOffset;
  // Harmonic stacking: channel h is the spectrum shifted by kShift[h] bins, zero outside.
  m_hs.assign(static_cast<std::size_t>(M::kFrames) * M::kContour * kHarmonics, 0.f);
  for (int t = 0; t < M::kFrames; ++t)
    for (int f = 0; f < M::kContour; ++f)
      for (int h = 0; h < kHarmonics; ++h) {
        const int src = f + kShift[h];
        if (src >= 0 && src < M::kBins)
          m_hs[(static_cast<std::size_t>(t) * M::kContour + f) * kHarmonics + h] = m_spec[static_cast<std::size_t>(t) * M::kBins + src];
      }
  const int T = M::kFrames;
  m_a.resize(static_cast<std::size_t>(T) * M::kContour * 8);
  conv2d(m_hs.data(), T, M::kContour, m.stack1, Act::kRelu, m_a.data(), m_padded, m_patch);
  m_b.resize(static_cast<std::size_t>(T) * M::kContour);
  conv2d(m_a.data(), T, M::kContour, m.contour, Act::kSigmoid, m_b.data(), m_padded, m_patch);
  if (contour) std::copy(m_b.begin(), m_b.end(), contour);
  m_c.resize(static_cast<std::size_t>(T) * M::kNotes * 32);
  conv2d(m_b.data(), T, M::kContour, m.note1, Act::kRelu, m_c.data(), m_padded, m_patch);
  conv2d(m_c.data(), T, M::kNotes, m.note2, Act::kSigmoid, note, m_padded, m_patch);
  conv2d(m_hs.data(), T, M::kContour, m.onset1, Act::kRelu, m_c.data(), m_padded, m_patch);
  // The onset head sees the note activations first, then the 32 onset features.
  m_d.resize(static_cast<std::size_t>(T) * M::kNotes * 33);
  for (std::size_t i = 0; i < static_cast<std::size_t>(T) * M::kNotes; ++i) {
    m_d[i * 33] = note[i];
    std::copy_n(&m_c[i * 32], 32, &m_d[i * 33 + 1]);
  }
  conv2d(m_d.data(), T, M::kNotes, m.onset2, Act::kSigmoid, onset, m_padded, m_patch);
}

NoteActivations NoteTranscriber::transcribe(const float* x, std::size_t n) {
  NoteActivations a;
  a.frames = (n + M::kHop - 1) / M::kHop;
  a.note.assign(a.frames * M::kNotes, 0.f);
  a.onset.assign(a.note.size(), 0.f);
  std::vector<float> win(M::kWindow), note(static_cast<std::size_t>(M::kFrames) * M::kNotes), onset(note.size());
  for (std::size_t first = 0; first < a.frames; first += kKeptFrames) {
    // Frame j of this window is output frame first + j - kFirstKept.
    const long long start = static_cast<long long>(first) * M::kHop - static_cast<long long>(kFirstKept) * M::kHop;
    copyWindow(x, n, start, win.data());
    window(win.data(), note.data(), onset.data());
    for (int j = kFirstKept; j < kFirstKept + kKeptFrames; ++j) {
      const std::size_t k = first + static_cast<std::size_t>(j - kFirstKept);
      if (k >= a.frames) break;
      std::copy_n(&note[static_cast<std::size_t>(j) * M::kNotes], M::kNotes, &a.note[k * M::kNotes]);
      std::copy_n(&onset[static_cast<std::size_t>(j) * M::kNotes], M::kNotes, &a.onset[k * M::kNotes]);
    }
  }
  return a;
}

NoteActivations NoteTranscriber::transcribeCausal(const float* x, std::size_t n, int lookaheadFrames, int blockFrames) {
  if (blockFrames < 1 || blockFrames > M::kFrames || lookaheadFrames < 0 || lookaheadFrames > M::kFrames - blockFrames)
    throw duet::Error("NoteTranscriber: a look-ahead of " + std::to_string(lookaheadFrames) + " and blocks of " +
                      std::to_string(blockFrames) + " frames do not fit in a window of " + std::to_string(M::kFrames));
  NoteActivations a;
  a.frames = (n + M::kHop - 1) / M::kHop;
  a.note.assign(a.frames * M::kNotes, 0.f);
  a.onset.assign(a.note.size(), 0.f);
  std::vector<float> win(M::kWindow), note(static_cast<std::size_t>(M::kFrames) * M::kNotes), onset(note.size());
  const int last = M::kFrames - 1 - lookaheadFrames;  // the window frame of the block's last frame
  for (std::size_t first = 0; first < a.frames; first += static_cast<std::size_t>(blockFrames)) {
    // Window frame j is output frame first + blockFrames - 1 - last + j.
    const long long shift = static_cast<long long>(first) + blockFrames - 1 - last;
    const long long start = shift * M::kHop;
    copyWindow(x, n, start, win.data());
    window(win.data(), note.data(), onset.data());
    for (int j = last - blockFrames + 1; j <= last; ++j) {
      const long long k = shift + j;
      if (k < 0 || k >= static_cast<long long>(a.frames)) continue;
      std::copy_n(&note[static_cast<std::size_t>(j) * M::kNotes], M::kNotes, &a.note[static_cast<std::size_t>(k) * M::kNotes]);
      std::copy_n(&onset[static_cast<std::size_t>(j) * M::kNotes], M::kNotes, &a.onset[static_cast<std::size_t>(k) * M::kNotes]);
    }
  }
  return a;
}


// ---- the streaming form ----------------------------------------------------------------------

namespace {
// One output row of a convolution: rows[dt] is input row t - pt + dt, zero-padded in F. The
// output channels are the vector lanes (8 at a time), so there is no im2col and no GEMM call
// per row; a fixed summation order (no FMA) gives the same bits on every CPU.
DUET_SIMD_CLONES void convRow(const float* const* rows, const M::Conv& c, int fout, float* out) noexcept {
  using v8 = float __attribute__((vector_size(32)));
  const int cin = c.cin, cout = c.cout, run = c.kf * c.cin;
  if (cout % 8 == 0) {
    // Eight output positions at a time: eight independent sums share each weight vector (one
    // sum alone waits on its own additions).
    constexpr int kF = 8;
    const int step = c.strideF * cin;
    for (int f0 = 0; f0 < fout; f0 += kF) {
      const int nf = std::min(kF, fout - f0);
      for (int g = 0; g < cout; g += 8) {
        v8 acc[kF];
        for (int i = 0; i < kF; ++i) std::memcpy(&acc[i], &c.b[static_cast<std::size_t>(g)], sizeof(v8));
        for (int dt = 0; dt < c.kt; ++dt) {
          const float* x = rows[dt] + f0 * step;
          const float* w = c.w.data() + static_cast<std::size_t>(dt) * run * cout + g;
          if (nf == kF) {
            for (int j = 0; j < run; ++j) {
              v8 wv;
              std::memcpy(&wv, w + static_cast<std::size_t>(j) * cout, sizeof wv);
              for (int i = 0; i < kF; ++i) acc[i] += x[i * step + j] * wv;
            }
          } else {
            for (int j = 0; j < run; ++j) {
              v8 wv;
              std::memcpy(&wv, w + static_cast<std::size_t>(j) * cout, sizeof wv);
              for (int i = 0; i < nf; ++i) acc[i] += x[i * step + j] * wv;
            }
          }
        }
        for (int i = 0; i < nf; ++i) std::memcpy(out + static_cast<std::size_t>(f0 + i) * cout + g, &acc[i], sizeof(v8));
      }
    }
  } else {
    for (int f = 0; f < fout; ++f)
      for (int co = 0; co < cout; ++co) {
        float acc = c.b[static_cast<std::size_t>(co)];
        for (int dt = 0; dt < c.kt; ++dt) {
          const float* x = rows[dt] + f * c.strideF * cin;
          const float* w = c.w.data() + static_cast<std::size_t>(dt) * run * cout + co;
          if (cout == 1) {
            acc += duet::dot(x, w, run);
          } else {
            for (int j = 0; j < run; ++j) acc += x[j] * w[static_cast<std::size_t>(j) * cout];
          }
        }
        out[static_cast<std::size_t>(f) * cout + co] = acc;
      }
  }
}
}  // namespace

StreamingTranscriber::Layer StreamingTranscriber::makeLayer(const TranscriberModel::Conv& c, int fin) {
  if (c.kt > 8) throw duet::Error("StreamingTranscriber: a layer spans more than 8 frames");
  Layer l;
  l.conv = &c;
  l.fin = fin;
  l.fout = (fin + c.strideF - 1) / c.strideF;
  l.padF = std::max((l.fout - 1) * c.strideF + c.kf - fin, 0);
  l.pt = (c.kt - 1) / 2;
  l.rowLen = (fin + l.padF) * c.cin;
  l.ring.assign(static_cast<std::size_t>(c.kt) * l.rowLen, 0.f);
  l.out.assign(static_cast<std::size_t>(l.fout) * c.cout, 0.f);
  return l;
}

void StreamingTranscriber::resetLayer(Layer& l) {
  std::fill(l.ring.begin(), l.ring.end(), 0.f);
  l.pushed = 0;
}

const float* StreamingTranscriber::pushRow(Layer& l, const float* row, bool relu) {
  const M::Conv& c = *l.conv;
  const long long r = l.pushed++;
  float* slot = &l.ring[static_cast<std::size_t>(r % c.kt) * l.rowLen];
  std::memcpy(slot + (l.padF / 2) * c.cin, row, sizeof(float) * static_cast<std::size_t>(l.fin) * c.cin);
  const long long t = r - l.pt;  // the output row this input completes
  if (t < 0) return nullptr;
  const float* rows[8];
  for (int dt = 0; dt < c.kt; ++dt) {
    const long long in = t - l.pt + dt;  // rows before the stream's start are zero slots
    rows[dt] = &l.ring[static_cast<std::size_t>(((in % c.kt) + c.kt) % c.kt) * l.rowLen];
  }
  convRow(rows, c, l.fout, l.out.data());
  for (float& v : l.out) v = relu ? std::max(v, 0.f) : sigmoid(v);
  return l.out.data();
}

StreamingTranscriber::StreamingTranscriber(std::shared_ptr<const TranscriberModel> model, const StreamingTranscriberConfig& cfg)
    : m_model(std::move(model)), m_cfg(cfg) {
  if (!m_model) throw duet::Error("StreamingTranscriber: no model");
  if (cfg.cqtLookaheadFrames < 0 || cfg.cqtLookaheadFrames > 16)
    throw duet::Error("StreamingTranscriber: cqtLookaheadFrames must be in [0, 16], not " + std::to_string(cfg.cqtLookaheadFrames));
  const M& m = *m_model;
  m_levels.assign(static_cast<std::size_t>(M::kOctaves) * kRing, 0.f);
  m_prov.assign(m_levels.size(), 0.f);
  m_logRows.assign(static_cast<std::size_t>(M::kFrames) * M::kBins, 0.f);
  m_rowMin.assign(M::kFrames, 0.f);
  m_rowMax.assign(M::kFrames, 0.f);
  m_spec.assign(M::kBins, 0.f);
  m_hs.assign(static_cast<std::size_t>(M::kContour) * kHarmonics, 0.f);
  m_concat.assign(static_cast<std::size_t>(M::kNotes) * 33, 0.f);
  m_re.assign(kAllBins, 0.0);
  m_im.assign(kAllBins, 0.0);
  m_buf.assign(2 * static_cast<std::size_t>(kRing) + 2 * M::kTaps, 0.f);
  m_lowpass = m.lowpass;
  m_kre.resize(static_cast<std::size_t>(M::kBinsPerOctave) * M::kTaps);
  m_kim.resize(m_kre.size());
  for (int k = 0; k < M::kTaps; ++k)
    for (int b = 0; b < M::kBinsPerOctave; ++b) {
      m_kre[static_cast<std::size_t>(b) * M::kTaps + k] = m.cqtRe[static_cast<std::size_t>(k) * M::kBinsPerOctave + b];
      m_kim[static_cast<std::size_t>(b) * M::kTaps + k] = m.cqtIm[static_cast<std::size_t>(k) * M::kBinsPerOctave + b];
    }
  m_stack1 = makeLayer(m.stack1, M::kContour);
  m_contour = makeLayer(m.contour, M::kContour);
  m_note1 = makeLayer(m.note1, M::kContour);
  m_note2 = makeLayer(m.note2, M::kNotes);
  m_onset1 = makeLayer(m.onset1, M::kContour);
  m_onset2 = makeLayer(m.onset2, M::kNotes);
  m_noteRing.assign(static_cast<std::size_t>(kRowRing) * M::kNotes, 0.f);
  m_onset1Ring.assign(static_cast<std::size_t>(kRowRing) * M::kNotes * 32, 0.f);
  m_outNote.assign(static_cast<std::size_t>(kOut) * M::kNotes, 0.f);
  m_outOnset.assign(m_outNote.size(), 0.f);
  m_outFrame.assign(kOut, 0);
  reset();
}

void StreamingTranscriber::reset() {
  std::fill(m_levels.begin(), m_levels.end(), 0.f);
  std::fill(std::begin(m_final), std::end(m_final), 0);
  std::fill(std::begin(m_avail), std::end(m_avail), 0);
  m_input = m_rows = 0;
  m_outHead = m_outTail = 0;
  for (Layer* l : {&m_stack1, &m_contour, &m_note1, &m_note2, &m_onset1, &m_onset2}) resetLayer(*l);
}

float StreamingTranscriber::level(int o, long long i) const {
  if (i < 0) return 0.f;
  if (i < m_final[o]) return m_levels[static_cast<std::size_t>(o) * kRing + static_cast<std::size_t>(i % kRing)];
  if (i < m_avail[o]) return m_prov[static_cast<std::size_t>(o) * kRing + static_cast<std::size_t>(i - m_final[o])];
  return 0.f;
}

void StreamingTranscriber::push(const float* x, std::size_t n) {
  while (n > 0) {
    // Up to the sample the next row waits for, so the rings never hold more than a row ahead.
    const long long need = static_cast<long long>(M::kHop) * (m_rows + m_cfg.cqtLookaheadFrames) + 1;
    const std::size_t take = static_cast<std::size_t>(std::clamp<long long>(need - m_input, 1, static_cast<long long>(n)));
    for (std::size_t i = 0; i < take; ++i, ++m_input) m_levels[static_cast<std::size_t>(m_input % kRing)] = x[i];
    x += take;
    n -= take;
    if (m_input >= need) step();
  }
}

DUET_SIMD_CLONES void StreamingTranscriber::step() {
  const M& m = *m_model;
  const long long s = m_rows++;
  // The decimation chain as far as the input reaches: final samples once, the tail (which
  // would change with more input) afresh, zeros beyond, as a zero-padded window's end.
  m_final[0] = m_avail[0] = static_cast<long long>(M::kHop) * (s + m_cfg.cqtLookaheadFrames) + 1;
  constexpr int half = M::kTaps / 2;
  // Each level's new samples as 256-tap dot products over a contiguous copy of the level above.
  float* buf = m_buf.data();
  for (int o = 1; o < M::kOctaves; ++o) {
    const long long fPrev = m_final[o - 1], aPrev = m_avail[o - 1];
    const long long fNew = fPrev >= half + 1 ? (fPrev - half - 1) / 2 + 1 : 0;
    const long long aNew = std::max(aPrev >= 2 ? (aPrev - 2) / 2 + 1 : 0, fNew);
    const long long first = m_final[o];  // samples [first, aNew) are (re)computed
    if (aNew > first) {
      const long long lo = 2 * first - (half - 1), hi = 2 * (aNew - 1) - (half - 1) + M::kTaps;
      for (long long i = lo; i < hi; ++i) buf[i - lo] = level(o - 1, i);
      float* ring = &m_levels[static_cast<std::size_t>(o) * kRing];
      float* prov = &m_prov[static_cast<std::size_t>(o) * kRing];
      for (long long n = first; n < aNew; ++n) {
        const float v = duet::dot(buf + (2 * (n - first)), m_lowpass.data(), M::kTaps);
        if (n < fNew)
          ring[static_cast<std::size_t>(n % kRing)] = v;
        else
          prov[static_cast<std::size_t>(n - fNew)] = v;
      }
    }
    m_final[o] = fNew;
    m_avail[o] = aNew;
  }
  // The CQT of frame s: each octave's kernels around its centre, sample s * (256 >> o). As at a
  // window's end, each octave is reflected at the last sample there is (the decimation, as in
  // the window, padded with zeros).
  for (int o = 0; o < M::kOctaves; ++o) {
    const long long c0 = s * (M::kHop >> o) - half, end = m_avail[o];
    for (int k = 0; k < M::kTaps; ++k) {
      long long i = c0 + k;
      if (i >= end) i = 2 * (end - 1) - i;
      buf[k] = level(o, i);
    }
    const int base = (M::kOctaves - 1 - o) * M::kBinsPerOctave;
    for (int b = 0; b < M::kBinsPerOctave; ++b) {
      m_re[static_cast<std::size_t>(base + b)] = duet::dot(&m_kre[static_cast<std::size_t>(b) * M::kTaps], buf, M::kTaps);
      m_im[static_cast<std::size_t>(base + b)] = -duet::dot(&m_kim[static_cast<std::size_t>(b) * M::kTaps], buf, M::kTaps);
    }
  }
  // 10 log10 |X|^2, normalised by the last 2 s; batch norm; harmonic stacking.
  const std::size_t slot = static_cast<std::size_t>(s % M::kFrames);
  float* lrow = &m_logRows[slot * M::kBins];
  float rmin = INFINITY, rmax = -INFINITY;
  for (int b = 0; b < M::kBins; ++b) {
    const double sc = m.binScale[static_cast<std::size_t>(b)];
    const double re = m_re[static_cast<std::size_t>(kFirstKept + b)] * sc, im = m_im[static_cast<std::size_t>(kFirstKept + b)] * sc;
    const float mag = static_cast<float>(std::sqrt(re * re + im * im));
    lrow[b] = std::log(mag * mag + m.logFloor) * m.logScale;
    rmin = std::min(rmin, lrow[b]);
    rmax = std::max(rmax, lrow[b]);
  }
  m_rowMin[slot] = rmin;
  m_rowMax[slot] = rmax;
  const long long rows = std::min<long long>(s + 1, M::kFrames);
  float lo = INFINITY, hi = -INFINITY;
  for (long long i = 0; i < rows; ++i) {
    lo = std::min(lo, m_rowMin[static_cast<std::size_t>(i)]);
    hi = std::max(hi, m_rowMax[static_cast<std::size_t>(i)]);
  }
  const float range = hi - lo;
  for (int b = 0; b < M::kBins; ++b) m_spec[static_cast<std::size_t>(b)] = (range > 0 ? (lrow[b] - lo) / range : 0.f) * m.bnScale + m.bnOffset;
  for (int f = 0; f < M::kContour; ++f)
    for (int h = 0; h < kHarmonics; ++h) {
      const int src = f + kShift[h];
      m_hs[static_cast<std::size_t>(f) * kHarmonics + h] = src >= 0 && src < M::kBins ? m_spec[static_cast<std::size_t>(src)] : 0.f;
    }
  // The network, one row per layer as its inputs complete.
  if (const float* o1 = pushRow(m_onset1, m_hs.data(), true)) {
    const long long t = m_onset1.pushed - 1 - m_onset1.pt;
    std::copy_n(o1, M::kNotes * 32, &m_onset1Ring[static_cast<std::size_t>(t % kRowRing) * M::kNotes * 32]);
  }
  const float* a = pushRow(m_stack1, m_hs.data(), true);
  const float* c = a ? pushRow(m_contour, a, false) : nullptr;
  const float* b = c ? pushRow(m_note1, c, true) : nullptr;
  const float* note = b ? pushRow(m_note2, b, false) : nullptr;
  if (!note) return;
  const long long t = m_note2.pushed - 1 - m_note2.pt;  // the note row just made
  std::copy_n(note, M::kNotes, &m_noteRing[static_cast<std::size_t>(t % kRowRing) * M::kNotes]);
  const float* o1 = &m_onset1Ring[static_cast<std::size_t>(t % kRowRing) * M::kNotes * 32];
  for (int k = 0; k < M::kNotes; ++k) {
    m_concat[static_cast<std::size_t>(k) * 33] = note[k];
    std::copy_n(o1 + k * 32, 32, &m_concat[static_cast<std::size_t>(k) * 33 + 1]);
  }
  const float* onset = pushRow(m_onset2, m_concat.data(), false);
  if (!onset) return;
  const long long f = m_onset2.pushed - 1 - m_onset2.pt;
  if (m_outHead - m_outTail == kOut) ++m_outTail;  // nobody took them: the oldest goes
  const std::size_t out = static_cast<std::size_t>(m_outHead % kOut) * M::kNotes;
  std::copy_n(&m_noteRing[static_cast<std::size_t>(f % kRowRing) * M::kNotes], M::kNotes, &m_outNote[out]);
  std::copy_n(onset, M::kNotes, &m_outOnset[out]);
  m_outFrame[static_cast<std::size_t>(m_outHead % kOut)] = f;
  ++m_outHead;
}

bool StreamingTranscriber::pop(long long& frame, float* note, float* onset) {
  if (m_outTail == m_outHead) return false;
  frame = m_outFrame[static_cast<std::size_t>(m_outTail % kOut)];
  const std::size_t at = static_cast<std::size_t>(m_outTail % kOut) * M::kNotes;
  std::copy_n(&m_outNote[at], M::kNotes, note);
  std::copy_n(&m_outOnset[at], M::kNotes, onset);
  ++m_outTail;
  return true;
}

NoteActivations StreamingTranscriber::transcribe(const float* x, std::size_t n) {
  reset();
  NoteActivations a;
  a.frames = (n + M::kHop - 1) / M::kHop;
  a.note.assign(a.frames * M::kNotes, 0.f);
  a.onset.assign(a.note.size(), 0.f);
  float note[M::kNotes], onset[M::kNotes];
  long long frame = 0;
  auto drain = [&] {
    while (pop(frame, note, onset))
      if (frame >= 0 && static_cast<std::size_t>(frame) < a.frames) {
        std::copy_n(note, M::kNotes, &a.note[static_cast<std::size_t>(frame) * M::kNotes]);
        std::copy_n(onset, M::kNotes, &a.onset[static_cast<std::size_t>(frame) * M::kNotes]);
      }
  };
  constexpr std::size_t kChunk = 64 * M::kHop;
  for (std::size_t at = 0; at < n; at += kChunk) {
    push(x + at, std::min(kChunk, n - at));
    drain();
  }
  const std::vector<float> silence(static_cast<std::size_t>(latencyFrames() + 2) * M::kHop, 0.f);
  push(silence.data(), silence.size());
  drain();
  return a;
}

}  // namespace tracker
