#include "tracker/embedding.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>

#include "common/data_dir.hpp"
#include "common/error.hpp"

namespace tracker {
namespace {
constexpr char kMagic[8] = {'D', 'U', 'E', 'T', 'E', 'M', 'B', '\0'};

template <class T>
void put(std::ofstream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}
void putFloats(std::ofstream& out, const std::vector<float>& v) {
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(float)));
}
struct In {
  std::ifstream in;
  std::string name;
  template <class T>
  T get(const char* what) {
    T v{};
    if (!in.read(reinterpret_cast<char*>(&v), sizeof v)) throw duet::Error(name + ": truncated (" + what + ")");
    return v;
  }
  std::vector<float> floats(std::size_t n, const char* what) {
    std::vector<float> v(n);
    if (!in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(float))))
      throw duet::Error(name + ": truncated (" + what + ")");
    for (float f : v)
      if (!std::isfinite(f)) throw duet::Error(name + ": " + what + " has a value that is not a finite number");
    return v;
  }
};
}  // namespace

int EmbeddingModel::maxLag() const {
  int m = 0;
  for (int l : specLags) m = std::max(m, l);
  return m;
}

EmbeddingModel EmbeddingModel::read(const std::filesystem::path& path) {
  In r{std::ifstream(path, std::ios::binary), path.string()};
  if (!r.in) throw duet::Error(path.string() + ": cannot open the frame-embedding model");
  char magic[8];
  if (!r.in.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0)
    throw duet::Error(path.string() + ": not a frame-embedding model (bad magic)");
  const auto version = r.get<std::uint32_t>("version");
  if (version < 1 || version > kVersion)
    throw duet::Error(path.string() + ": frame-embedding model version " + std::to_string(version) +
                      ", this build reads versions 1 to " + std::to_string(kVersion));
  EmbeddingModel m;
  const auto bins = r.get<std::uint32_t>("bins");
  const auto lags = r.get<std::uint32_t>("lag count");
  const auto onsets = r.get<std::uint32_t>("onsets flag");
  const auto out = r.get<std::uint32_t>("output dimensions");
  const auto rate = r.get<std::uint32_t>("sample rate");
  const auto hop = r.get<std::uint32_t>("hop");
  const auto window = r.get<std::uint32_t>("window");
  if (rate < 8000 || rate > 96000 || hop == 0 || hop > 8192 || window < hop || window > 16384)
    throw duet::Error(path.string() + ": implausible analysis (rate " + std::to_string(rate) + ", hop " + std::to_string(hop) +
                      ", window " + std::to_string(window) + ")");
  m.sampleRate = static_cast<int>(rate);
  m.hopSamples = static_cast<int>(hop);
  m.windowSamples = static_cast<int>(window);
  if (bins == 0 || bins > 4096 || lags == 0 || lags > 16 || onsets > 1 || out == 0 || out > 1024)
    throw duet::Error(path.string() + ": implausible sizes (bins " + std::to_string(bins) + ", lags " + std::to_string(lags) +
                      ", outputs " + std::to_string(out) + ")");
  m.bins = static_cast<int>(bins);
  m.onsets = onsets == 1;
  m.outDims = static_cast<int>(out);
  for (std::uint32_t i = 0; i < lags; ++i) {
    const auto l = r.get<std::uint32_t>("lags");
    if (l > 500) throw duet::Error(path.string() + ": a spectrum lag of " + std::to_string(l) + " frames (at most 500)");
    m.specLags.push_back(static_cast<int>(l));
  }
  if (m.outDims > m.inDims())
    throw duet::Error(path.string() + ": " + std::to_string(out) + " outputs from " + std::to_string(m.inDims()) + " inputs");
  // A file named by a bundle's manifest may be anything: bound what it can make us allocate.
  if (static_cast<std::size_t>(m.inDims()) * static_cast<std::size_t>(m.outDims) > (std::size_t{1} << 22))
    throw duet::Error(path.string() + ": " + std::to_string(m.inDims()) + " x " + std::to_string(out) +
                      " weights (at most 4M)");
  const auto n = static_cast<std::size_t>(m.inDims());
  m.eigenvalues = r.floats(static_cast<std::size_t>(m.outDims), "eigenvalues");
  m.mean = r.floats(n, "mean");
  m.w = r.floats(n * static_cast<std::size_t>(m.outDims), "weights");
  if (version >= 2) {
    const auto h = r.get<std::uint32_t>("hidden units");
    if (h == 0 || h > 4096 || static_cast<std::size_t>(h) * (n + static_cast<std::size_t>(m.outDims)) > (std::size_t{1} << 22))
      throw duet::Error(path.string() + ": implausible hidden layer (" + std::to_string(h) + " units)");
    m.hidden = static_cast<int>(h);
    m.b1 = r.floats(h, "hidden biases");
    m.w1 = r.floats(static_cast<std::size_t>(h) * n, "hidden weights");
    m.w2 = r.floats(static_cast<std::size_t>(m.outDims) * h, "output weights");
  }
  if (r.in.peek() != std::char_traits<char>::eof()) throw duet::Error(path.string() + ": trailing bytes after the weights");
  return m;
}

void EmbeddingModel::write(const std::filesystem::path& path) const {
  if (static_cast<int>(mean.size()) != inDims() || static_cast<int>(w.size()) != inDims() * outDims ||
      static_cast<int>(eigenvalues.size()) != outDims)
    throw duet::Error("frame-embedding model: inconsistent sizes, not written to " + path.string());
  const auto h = static_cast<std::size_t>(std::max(0, hidden));
  if (b1.size() != h || w1.size() != h * mean.size() || w2.size() != h * static_cast<std::size_t>(outDims))
    throw duet::Error("frame-embedding model: inconsistent hidden layer, not written to " + path.string());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw duet::Error(path.string() + ": cannot write");
  out.write(kMagic, 8);
  put(out, static_cast<std::uint32_t>(hidden > 0 ? 2 : 1));
  put(out, static_cast<std::uint32_t>(bins));
  put(out, static_cast<std::uint32_t>(specLags.size()));
  put(out, static_cast<std::uint32_t>(onsets ? 1 : 0));
  put(out, static_cast<std::uint32_t>(outDims));
  put(out, static_cast<std::uint32_t>(sampleRate));
  put(out, static_cast<std::uint32_t>(hopSamples));
  put(out, static_cast<std::uint32_t>(windowSamples));
  for (int l : specLags) put(out, static_cast<std::uint32_t>(l));
  putFloats(out, eigenvalues);
  putFloats(out, mean);
  putFloats(out, w);
  if (hidden > 0) {
    put(out, static_cast<std::uint32_t>(hidden));
    putFloats(out, b1);
    putFloats(out, w1);
    putFloats(out, w2);
  }
  out.flush();
  if (!out) throw duet::Error(path.string() + ": write failed (disk full?)");
}

std::shared_ptr<const EmbeddingModel> EmbeddingModel::shared(const std::filesystem::path& path) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const EmbeddingModel>> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  const std::string key = std::filesystem::weakly_canonical(path).string();
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  auto m = std::make_shared<const EmbeddingModel>(read(path));
  cache.emplace(key, m);
  return m;
}

std::filesystem::path EmbeddingModel::resolve(const std::string& nameOrPath) {
  if (nameOrPath.find('/') != std::string::npos ||
      (nameOrPath.size() > 4 && nameOrPath.compare(nameOrPath.size() - 4, 4, ".bin") == 0))
    return nameOrPath;
  return duet::dataFile("models/" + nameOrPath + ".bin");
}

EmbeddingInput::EmbeddingInput(int partDims, std::vector<int> specLags, bool onsets)
    : m_part(partDims), m_lags(std::move(specLags)), m_live(m_lags), m_onsets(onsets) {
  int maxLag = 0;
  for (int l : m_lags) maxLag = std::max(maxLag, l);
  m_len = 2 * maxLag + 1;  // room for the lags at half the rehearsal's tempo
  m_ring.assign(static_cast<std::size_t>(m_len) * static_cast<std::size_t>(m_part), 0.f);
}

void EmbeddingInput::reset() noexcept {
  std::fill(m_ring.begin(), m_ring.end(), 0.f);
  m_head = m_filled = 0;
}

void EmbeddingInput::setTempo(double ratio) noexcept {
  const double r = std::clamp(ratio, 0.5, 2.0);
  for (std::size_t i = 0; i < m_lags.size(); ++i)
    m_live[i] = std::min(m_len - 1, static_cast<int>(std::lround(m_lags[i] / r)));
}

void EmbeddingInput::push(const float* spec, const float* onset, float* x) noexcept {
  const auto part = static_cast<std::size_t>(m_part);
  std::copy(spec, spec + m_part, m_ring.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(m_head) * part));
  m_filled = std::min(m_filled + 1, m_len);
  for (std::size_t i = 0; i < m_lags.size(); ++i) {
    // Before the stream has lag frames, the oldest frame there is stands in (the start of a
    // recording looks like silence before it, which is what the oldest frame then is).
    const int lag = std::min(m_live[i], m_filled - 1);
    const int slot = (m_head - lag + m_len) % m_len;
    const float* src = m_ring.data() + static_cast<std::size_t>(slot) * part;
    std::copy(src, src + m_part, x + i * part);
  }
  if (m_onsets) std::copy(onset, onset + m_part, x + m_lags.size() * part);
  m_head = (m_head + 1) % m_len;
}

EmbeddingTrainer::EmbeddingTrainer(int inDims)
    : m_n(inDims),
      m_sw(static_cast<std::size_t>(inDims) * static_cast<std::size_t>(inDims), 0.0),
      m_sb(m_sw.size(), 0.0),
      m_sum(static_cast<std::size_t>(inDims), 0.0) {}

namespace {
void addOuter(std::vector<double>& s, const float* a, const float* b, int n) {
  // Upper triangle of (a - b)(a - b)^T; solve() mirrors it.
  thread_local std::vector<double> d;
  d.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) d[static_cast<std::size_t>(i)] = double(a[i]) - double(b[i]);
  for (int i = 0; i < n; ++i) {
    const double di = d[static_cast<std::size_t>(i)];
    if (di == 0.0) continue;
    double* row = s.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(n);
    for (int j = i; j < n; ++j) row[j] += di * d[static_cast<std::size_t>(j)];
  }
}
}  // namespace

void EmbeddingTrainer::addSame(const float* xa, const float* xb) {
  addOuter(m_sw, xa, xb, m_n);
  for (int i = 0; i < m_n; ++i) m_sum[static_cast<std::size_t>(i)] += double(xa[i]) + double(xb[i]);
  m_nSum += 2;
  ++m_nSame;
}

void EmbeddingTrainer::addDifferent(const float* xa, const float* xb) {
  addOuter(m_sb, xa, xb, m_n);
  ++m_nDiff;
}

void EmbeddingTrainer::solve(int outDims, double regularisation, EmbeddingModel& model) const {
  if (m_nSame == 0 || m_nDiff == 0) throw duet::Error("frame embedding: no training pairs");
  if (outDims < 1 || outDims > m_n) throw duet::Error("frame embedding: outDims must be in [1, " + std::to_string(m_n) + "]");
  const int n = m_n;
  Eigen::MatrixXd sw(n, n), sb(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = i; j < n; ++j) {
      const std::size_t k = static_cast<std::size_t>(i) * static_cast<std::size_t>(n) + static_cast<std::size_t>(j);
      sw(i, j) = sw(j, i) = m_sw[k] / double(m_nSame);
      sb(i, j) = sb(j, i) = m_sb[k] / double(m_nDiff);
    }
  const double eps = std::max(1e-12, regularisation * sw.diagonal().mean());
  sw.diagonal().array() += eps;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(sb, sw);
  if (es.info() != Eigen::Success) throw duet::Error("frame embedding: the eigenproblem did not converge");
  // Eigen sorts ascending: the leading directions are the last columns. Each v has v' Sw v = 1.
  model.outDims = outDims;
  model.mean.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) model.mean[static_cast<std::size_t>(i)] = static_cast<float>(m_sum[static_cast<std::size_t>(i)] / double(m_nSum));
  model.w.resize(static_cast<std::size_t>(outDims) * static_cast<std::size_t>(n));
  model.eigenvalues.resize(static_cast<std::size_t>(outDims));
  for (int k = 0; k < outDims; ++k) {
    const int col = n - 1 - k;
    model.eigenvalues[static_cast<std::size_t>(k)] = static_cast<float>(es.eigenvalues()(col));
    for (int i = 0; i < n; ++i)
      model.w[static_cast<std::size_t>(k) * static_cast<std::size_t>(n) + static_cast<std::size_t>(i)] =
          static_cast<float>(es.eigenvectors()(i, col));
  }
}

}  // namespace tracker
