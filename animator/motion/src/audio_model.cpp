#include "animator/motion/audio_model.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <random>

#include "common/error.hpp"
#include "common/fft.hpp"

namespace animator::motion {
using duet::Error;

Eigen::MatrixXf melSpectrogram(const std::vector<float>& mono, const MelConfig& cfg) {
  const int n = cfg.fftSize, bins = n / 2 + 1;
  const double hop = cfg.sampleRate / cfg.fps;
  const auto frames = static_cast<Eigen::Index>(std::floor(double(mono.size()) / hop)) + 1;
  // Triangular filters, edges equally spaced on the HTK mel scale.
  auto mel = [](double hz) { return 2595.0 * std::log10(1.0 + hz / 700.0); };
  auto hz = [](double m) { return 700.0 * (std::pow(10.0, m / 2595.0) - 1.0); };
  std::vector<double> edges(static_cast<std::size_t>(cfg.bands) + 2);
  for (std::size_t i = 0; i < edges.size(); ++i)
    edges[i] = hz(mel(cfg.minHz) + (mel(cfg.maxHz) - mel(cfg.minHz)) * double(i) / double(edges.size() - 1));
  Eigen::MatrixXf filters = Eigen::MatrixXf::Zero(cfg.bands, bins);
  for (int b = 0; b < cfg.bands; ++b)
    for (int k = 0; k < bins; ++k) {
      const double f = double(k) * cfg.sampleRate / n;
      const double lo = edges[b], mid = edges[b + 1], hi = edges[b + 2];
      if (f > lo && f < hi) filters(b, k) = static_cast<float>(f <= mid ? (f - lo) / (mid - lo) : (hi - f) / (hi - mid));
    }
  std::vector<float> window(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) window[static_cast<std::size_t>(i)] = static_cast<float>(0.5 - 0.5 * std::cos(2 * std::numbers::pi * i / n));
  duet::fft::RealFft fft(n);
  float* in = fft.input();
  const std::complex<float>* out = fft.spectrum();
  Eigen::MatrixXf result(frames, cfg.bands);
  Eigen::VectorXf power(bins);
  for (Eigen::Index k = 0; k < frames; ++k) {
    const auto centre = static_cast<long>(std::lround(double(k) * hop));
    for (int i = 0; i < n; ++i) {
      const long s = centre - n / 2 + i;
      in[i] = s >= 0 && s < static_cast<long>(mono.size()) ? mono[static_cast<std::size_t>(s)] * window[static_cast<std::size_t>(i)] : 0.0f;
    }
    fft.forward();
    for (int b = 0; b < bins; ++b) power[b] = std::norm(out[b]);
    result.row(k) = ((filters * power).array() + 1e-6f).log10().transpose();
  }
  return result;
}

Eigen::MatrixXf readFloat32Rows(const std::filesystem::path& path, Eigen::Index rows, Eigen::Index cols) {
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(rows, cols);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open");
  if (!in.read(reinterpret_cast<char*>(m.data()), static_cast<std::streamsize>(rows * cols * 4)))
    throw Error(path.string() + ": shorter than " + std::to_string(rows) + " x " + std::to_string(cols) + " float32 values");
  return m;
}

namespace {
constexpr char kMagic[8] = {'D', 'U', 'E', 'T', 'L', 'S', 'T', 'M'};

struct Reader {
  std::ifstream in;
  std::string name;
  std::uint32_t u32() {
    std::uint32_t v = 0;
    if (!in.read(reinterpret_cast<char*>(&v), 4)) throw Error(name + ": the weight file is truncated (header)");
    return v;
  }
  void floats(float* dst, std::size_t count, const char* what) {
    if (!in.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(count * 4)))
      throw Error(name + ": the weight file is truncated (in " + what + ")");
    for (std::size_t i = 0; i < count; ++i)
      if (!std::isfinite(dst[i])) throw Error(name + ": " + what + " holds a non-finite weight");
  }
};
// Row-major on disk, Eigen column-major in memory.
void readMatrix(Reader& r, Eigen::MatrixXf& m, Eigen::Index rows, Eigen::Index cols, const char* what) {
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> tmp(rows, cols);
  r.floats(tmp.data(), static_cast<std::size_t>(rows * cols), what);
  m = tmp;
}
void readVector(Reader& r, Eigen::VectorXf& v, Eigen::Index n, const char* what) {
  v.resize(n);
  r.floats(v.data(), static_cast<std::size_t>(n), what);
}
void writeU32(std::ofstream& out, std::uint32_t v) { out.write(reinterpret_cast<const char*>(&v), 4); }
void writeMatrix(std::ofstream& out, const Eigen::MatrixXf& m) {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> tmp = m;
  out.write(reinterpret_cast<const char*>(tmp.data()), static_cast<std::streamsize>(tmp.size() * 4));
}
void writeVector(std::ofstream& out, const Eigen::VectorXf& v) {
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
}
float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }
}  // namespace

AudioModel AudioModel::load(const std::filesystem::path& path) {
  Reader r{std::ifstream(path, std::ios::binary), path.string()};
  if (!r.in) throw Error(path.string() + ": cannot open the model's weight file");
  char magic[8] = {};
  if (!r.in.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0)
    throw Error(path.string() + ": not a Duet motion model (no DUETLSTM header)");
  const std::uint32_t version = r.u32();
  if (version != 1 && version != 2)
    throw Error(path.string() + ": model format version " + std::to_string(version) + " is not supported (this build reads 1 and 2)");
  AudioModel m;
  const std::uint32_t d = r.u32(), h = r.u32(), o = r.u32(), delay = r.u32();
  m.m_mel.sampleRate = static_cast<int>(r.u32());
  m.m_mel.fps = r.u32();
  m.m_mel.fftSize = static_cast<int>(r.u32());
  if (version == 2) {
    const std::uint32_t heads = r.u32();
    if (heads != 0 && heads != 3)
      throw Error(path.string() + ": " + std::to_string(heads) + " attack heads (a model has 0 or 3: x, y, z)");
    m.m_heads = static_cast<int>(heads);
    r.floats(&m.m_threshold, 1, "attackThreshold");
    if (!(m.m_threshold > 0 && m.m_threshold < 1)) throw Error(path.string() + ": attackThreshold must be in (0, 1)");
  }
  if (d == 0 || d > 4096 || h == 0 || h > 4096 || o == 0 || o > 4096 || delay > 1000)
    throw Error(path.string() + ": implausible model sizes (D " + std::to_string(d) + ", H " + std::to_string(h) + ", O " +
                std::to_string(o) + ", delay " + std::to_string(delay) + ")");
  if (m.m_mel.sampleRate < 8000 || m.m_mel.sampleRate > 192000 || m.m_mel.fps < 1 || m.m_mel.fps > 240 ||
      m.m_mel.fftSize < 64 || m.m_mel.fftSize > 65536)
    throw Error(path.string() + ": implausible feature settings");
  if (o != kJointCount * 3) throw Error(path.string() + ": the model has " + std::to_string(o) + " outputs; the pose needs 45");
  m.m_d = static_cast<int>(d);
  m.m_h = static_cast<int>(h);
  m.m_o = static_cast<int>(o);
  m.m_delay = static_cast<int>(delay);
  m.m_mel.bands = m.m_d;
  readVector(r, m.m_inMean, d, "inMean");
  readVector(r, m.m_inStd, d, "inStd");
  readMatrix(r, m.m_wih, 4 * h, d, "Wih");
  readMatrix(r, m.m_whh, 4 * h, h, "Whh");
  readVector(r, m.m_bih, 4 * h, "bih");
  readVector(r, m.m_bhh, 4 * h, "bhh");
  readMatrix(r, m.m_wfc, o + m.m_heads, h, "Wfc");
  readVector(r, m.m_bfc, o + m.m_heads, "bfc");
  readVector(r, m.m_outMean, o, "outMean");
  readVector(r, m.m_outStd, o, "outStd");
  if (r.in.peek() != std::char_traits<char>::eof()) throw Error(path.string() + ": trailing bytes after the weights");
  if ((m.m_inStd.array() <= 0).any()) throw Error(path.string() + ": inStd must be > 0");
  return m;
}

AudioModel AudioModel::random(int inputs, int hidden, int outputs, int delay, unsigned seed, int heads) {
  if (heads != 0 && heads != 3) throw Error("motion model: attack heads must be 0 or 3");
  AudioModel m;
  m.m_heads = heads;
  m.m_d = inputs;
  m.m_h = hidden;
  m.m_o = outputs;
  m.m_delay = delay;
  m.m_mel.bands = inputs;
  std::mt19937 rng(seed);
  const float k = 1.0f / std::sqrt(float(hidden));
  std::uniform_real_distribution<float> u(-k, k);
  auto fill = [&](auto& x) {
    for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = u(rng);
  };
  m.m_wih.resize(4 * hidden, inputs);
  m.m_whh.resize(4 * hidden, hidden);
  m.m_wfc.resize(outputs + heads, hidden);
  m.m_bih.resize(4 * hidden);
  m.m_bhh.resize(4 * hidden);
  m.m_bfc.resize(outputs + heads);
  fill(m.m_wih);
  fill(m.m_whh);
  fill(m.m_wfc);
  fill(m.m_bih);
  fill(m.m_bhh);
  fill(m.m_bfc);
  m.m_inMean = Eigen::VectorXf::Constant(inputs, -3.0f);
  m.m_inStd = Eigen::VectorXf::Constant(inputs, 2.0f);
  m.m_outMean = Eigen::VectorXf::Zero(outputs);
  for (int j = 0; j < outputs / 3; ++j) m.m_outMean[3 * j + 1] = 1.0f;
  m.m_outStd = Eigen::VectorXf::Constant(outputs, 0.1f);
  return m;
}

void AudioModel::save(const std::filesystem::path& path) const {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string() + ": cannot write the model");
  out.write(kMagic, 8);
  for (std::uint32_t v : {2u, std::uint32_t(m_d), std::uint32_t(m_h), std::uint32_t(m_o), std::uint32_t(m_delay),
                          std::uint32_t(m_mel.sampleRate), std::uint32_t(m_mel.fps), std::uint32_t(m_mel.fftSize),
                          std::uint32_t(m_heads)})
    writeU32(out, v);
  out.write(reinterpret_cast<const char*>(&m_threshold), 4);
  writeVector(out, m_inMean);
  writeVector(out, m_inStd);
  writeMatrix(out, m_wih);
  writeMatrix(out, m_whh);
  writeVector(out, m_bih);
  writeVector(out, m_bhh);
  writeMatrix(out, m_wfc);
  writeVector(out, m_bfc);
  writeVector(out, m_outMean);
  writeVector(out, m_outStd);
  if (!out) throw Error(path.string() + ": write failed");
}

Eigen::MatrixXf AudioModel::forward(const Eigen::MatrixXf& x) const {
  if (x.cols() != m_d) throw Error("motion model: features have " + std::to_string(x.cols()) + " bands, the model wants " + std::to_string(m_d));
  const Eigen::Index steps = x.rows(), h = m_h;
  // Every frame's input projection at once (one GEMM), then the recurrence.
  Eigen::MatrixXf pre = m_wih * x.transpose();  // 4H x T
  pre.colwise() += m_bih + m_bhh;
  Eigen::VectorXf hState = Eigen::VectorXf::Zero(h), c = Eigen::VectorXf::Zero(h), gates(4 * h);
  Eigen::MatrixXf hidden(h, steps);
  for (Eigen::Index t = 0; t < steps; ++t) {
    gates.noalias() = pre.col(t);
    gates.noalias() += m_whh * hState;
    for (Eigen::Index k = 0; k < h; ++k) {
      const float i = sigmoid(gates[k]), f = sigmoid(gates[h + k]), g = std::tanh(gates[2 * h + k]), o = sigmoid(gates[3 * h + k]);
      c[k] = f * c[k] + i * g;
      hState[k] = o * std::tanh(c[k]);
    }
    hidden.col(t) = hState;
  }
  Eigen::MatrixXf y = m_wfc * hidden;  // O x T
  y.colwise() += m_bfc;
  return y.transpose();
}

PoseSequence AudioModel::predict(const Eigen::MatrixXf& mel, const PredictOptions& options) const {
  const Eigen::Index frames = mel.rows();
  if (frames == 0) return {};
  // z-score, and `delay` frames of the last frame's features after the end.
  Eigen::MatrixXf x(frames + m_delay, m_d);
  for (Eigen::Index t = 0; t < x.rows(); ++t) {
    const auto src = mel.row(std::min(t, frames - 1)).transpose();
    x.row(t) = ((src - m_inMean).array() / m_inStd.array()).transpose();
  }
  const Eigen::MatrixXf y = forward(x);
  PoseSequence seq;
  for (Eigen::Index k = 0; k < frames; ++k) {
    const Eigen::VectorXf out =
        (y.row(k + m_delay).head(m_o).transpose().array() * m_outStd.array() + m_outMean.array()).matrix();
    PoseFrame f;
    for (int j = 0; j < kJointCount; ++j) f[static_cast<std::size_t>(j)] = out.segment<3>(3 * j).cast<double>();
    seq.times.push_back(double(k) / m_mel.fps);
    seq.frames.push_back(f);
  }
  if (options.medianFrames > 1) medianFilter(seq, options.medianFrames);
  if (m_heads == 3 && options.shapeStrokes) {
    std::vector<float> p(static_cast<std::size_t>(frames));
    std::vector<double> s(p.size());
    for (int axis = 0; axis < 3; ++axis) {
      for (Eigen::Index k = 0; k < frames; ++k) {
        p[static_cast<std::size_t>(k)] = sigmoid(y(k + m_delay, m_o + axis));
        s[static_cast<std::size_t>(k)] = seq.frames[static_cast<std::size_t>(k)][kRWrist][axis];
      }
      const auto shaped = shapeStrokes(s, pickAttacks(p, m_threshold));
      for (std::size_t k = 0; k < shaped.size(); ++k) seq.frames[k][kRWrist][axis] = shaped[k];
    }
  }
  return seq;
}

std::vector<int> pickAttacks(const std::vector<float>& p, float threshold, int radius) {
  std::vector<int> out;
  const int n = static_cast<int>(p.size());
  for (int t = 0; t < n; ++t) {
    if (p[static_cast<std::size_t>(t)] < threshold) continue;
    bool peak = true;
    for (int u = std::max(0, t - radius); u <= std::min(n - 1, t + radius) && peak; ++u) {
      const float q = p[static_cast<std::size_t>(u)], v = p[static_cast<std::size_t>(t)];
      if (q > v || (u < t && q == v)) peak = false;
    }
    if (peak) out.push_back(t);
  }
  return out;
}

std::vector<double> isotonic(const std::vector<double>& y, bool increasing) {
  // Blocks of pooled values: (mean, count); a block that falls below its predecessor merges.
  std::vector<std::pair<double, std::size_t>> blocks;
  blocks.reserve(y.size());
  for (double v : y) {
    blocks.emplace_back(increasing ? v : -v, 1);
    while (blocks.size() > 1 && blocks[blocks.size() - 2].first > blocks.back().first) {
      const auto last = blocks.back();
      blocks.pop_back();
      auto& prev = blocks.back();
      prev.first = (prev.first * double(prev.second) + last.first * double(last.second)) / double(prev.second + last.second);
      prev.second += last.second;
    }
  }
  std::vector<double> out;
  out.reserve(y.size());
  for (const auto& [v, n] : blocks) out.insert(out.end(), n, increasing ? v : -v);
  return out;
}

std::vector<double> shapeStrokes(const std::vector<double>& s, const std::vector<int>& attacks, double ramp) {
  if (s.size() < 3) return s;
  std::vector<std::size_t> bounds{0};
  for (int a : attacks)
    if (a > 0 && static_cast<std::size_t>(a) + 1 < s.size() && static_cast<std::size_t>(a) > bounds.back())
      bounds.push_back(static_cast<std::size_t>(a));
  bounds.push_back(s.size() - 1);
  std::vector<double> best;
  double bestErr = 0;
  for (int first : {1, -1}) {
    std::vector<double> out = s;
    int d = first;
    double lastEnd = 0;  // the previous stroke's value at the shared frame
    for (std::size_t b = 0; b + 1 < bounds.size(); ++b) {
      const std::size_t a = bounds[b], e = bounds[b + 1];
      const std::vector<double> seg(s.begin() + static_cast<std::ptrdiff_t>(a), s.begin() + static_cast<std::ptrdiff_t>(e) + 1);
      const auto mono = isotonic(seg, d > 0);
      for (std::size_t i = 0; i < mono.size(); ++i) out[a + i] = mono[i] + d * ramp * double(i);
      // The turn frame is the extreme of both strokes it joins (a maximum after a rise), so the
      // first difference changes sign exactly there.
      if (b > 0) out[a] = d < 0 ? std::max(lastEnd, out[a]) + ramp : std::min(lastEnd, out[a]) - ramp;
      lastEnd = out[e];
      d = -d;
    }
    double err = 0;
    for (std::size_t i = 0; i < s.size(); ++i) err += std::abs(out[i] - s[i]);
    if (best.empty() || err < bestErr) {
      best = std::move(out);
      bestErr = err;
    }
  }
  return best;
}

}  // namespace animator::motion
