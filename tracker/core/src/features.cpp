#include "tracker/features.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace tracker {
void fields(duet::config::Visitor& r, FeatureConfig& c) {
  r.integer("sampleRate", c.sampleRate, 8000, 96000, "analysis rate; every input is converted to it (the polyphase resampler, "
          "`common/resampler.hpp`; libsamplerate for odd ratios)");
  r.integer("hopSamples", c.hopSamples, 32, 8192, "hop: 441 at 22050 Hz = 20 ms, one frame and one packet per hop");
  r.integer("windowSamples", c.windowSamples, 256, 16384, "FFT window (Hann), 93 ms, ending at the frame time (causal)");
  r.number("linearBelowHz", c.linearBelowHz, {0, 2000}, "FFT bins below this stay linear; above, one bin per semitone");
  r.number("maxHz", c.maxHz, {1000, 48000}, "highest frequency used");
  r.number("compression", c.compression, {0, 1e6, true}, "s = log(1 + compression · power)");
  r.number("onsetWeight", c.onsetWeight, {0, 1}, "share of the rectified spectral difference (onsets) in the frame cost");
  r.number("chromaWeight", c.chromaWeight, {0, 1}, "share of a 12-bin chroma of the spectrum (robust to another piano and octave balance); "
          "the spectrum gets what the other parts leave");
  r.number("silenceDb", c.silenceDb, {-140, 0}, "frames quieter than this (RMS, dBFS) are silence");
  r.number("spectrumFloor", c.spectrumFloor, {0, 1e6, true}, "the spectrum part's \"nothing here\" dimension: a silent frame is (0, ..., 0, floor), "
          "normalised (see `tracker/core/include/tracker/features.hpp`)");
  r.number("onsetFloor", c.onsetFloor, {0, 1e6, true}, "the onset part's \"nothing here\" dimension, as `spectrumFloor`");
  r.number("noiseSubtract", c.noiseSubtract, {0, 100}, "stationary noise removal: this times the per-bin minimum power over `noiseWindowSeconds` "
          "is subtracted before compression (0: off)");
  r.number("noiseWindowSeconds", c.noiseWindowSeconds, {0.5, 120}, "window of that minimum");
  r.number("onsetDecaySeconds", c.onsetDecaySeconds, {0, 5}, "onsets decay with this time constant instead of vanishing the next frame, so the frames "
          "after an onset still say which notes began (0: off)");
  r.number("embeddingWeight", c.embeddingWeight, {0, 1}, "share of the learned frame embedding (`tracker/embedding.hpp`: the same music on another "
          "piano, in a hall, with the violin leaking, lands close); 0: none, the model is not "
          "loaded. A bundle made without this key keeps 0");
  r.string("embedding", c.embedding, "the embedding's weight file: a name is `models/<name>.bin` in the data folder; a path "
          "contains `/` or ends in `.bin`. Its analysis (rate, hop, window, bins) must be the "
          "features'");
  r.number("transcriptionWeight", c.transcriptionWeight, {0, 1}, "share of the transcription part: basic-pitch's onset activations for the 88 keys, "
          "streamed (`tracker/transcriber.hpp`); 0: none, the model is not loaded. The network looks "
          "ahead, so every part of a frame comes out `delayFrames()` late (10 frames, 200 ms, at the "
          "defaults) on both sides and the tracker carries its position forward by that delay at the "
          "tempo. Needs `sampleRate` 22050. A bundle made without this key keeps 0");
  r.string("transcription", c.transcription, "the model's folder: a name is `models/<name>/` in the data folder; a path contains `/`");
  r.integer("transcriptionLookahead", c.transcriptionLookahead, 0, 16, "frames (11.6 ms) of audio the stream's CQT waits for past a frame's centre; its latency "
          "is this + 10 frames (the onset head's own look-ahead). Less is sooner and worse: 2 frames "
          "gave 37.6% within 100 ms offline on a generated piece where 8 gave 64.8% and 16 70.1%");
  r.number("transcriptionFloor", c.transcriptionFloor, {1e-6, 10}, "the transcription part's \"nothing here\" value: a frame with no onsets is (0, ..., 0, "
          "floor), normalised");
  r.check(!(c.transcriptionWeight > 0 && c.transcription.empty()), r.dotted("transcription") + " must name a model when transcriptionWeight > 0");
  r.check(!(c.transcriptionWeight > 0 && c.sampleRate != TranscriberModel::kSampleRate), r.dotted("sampleRate") + " must be 22050 when transcriptionWeight > 0 (the transcription model's rate)");
  r.check(!(c.embeddingWeight > 0 && c.embedding.empty()), r.dotted("embedding") + " must name a model when embeddingWeight > 0");
  r.check(!(c.windowSamples < c.hopSamples), r.dotted("windowSamples") + " must be >= hopSamples");
  r.check(!(c.maxHz > c.sampleRate / 2.0), r.dotted("maxHz") + " must be <= sampleRate / 2");
  r.check(!(c.onsetWeight + c.chromaWeight + c.embeddingWeight + c.transcriptionWeight > 1.0), r.dotted("onsetWeight") + " + chromaWeight + embeddingWeight + transcriptionWeight must be <= 1");
}

void readConfig(duet::config::Reader& r, FeatureConfig& c) {
  fields(r, c);
  r.finish();
}

void readBundleConfig(const nlohmann::json& featureConfig, duet::config::Reader& r, FeatureConfig& c) {
  if (featureConfig.is_object()) {
    if (!featureConfig.contains("onsetDecaySeconds")) c.onsetDecaySeconds = 0.0;
    if (!featureConfig.contains("embeddingWeight")) c.embeddingWeight = 0.0;
    if (!featureConfig.contains("transcriptionWeight")) c.transcriptionWeight = 0.0;
  }
  readConfig(r, c);
}

nlohmann::json toJson(const FeatureConfig& c) { return duet::config::write(c); }

FeatureExtractor::FeatureExtractor(const FeatureConfig& cfg) : m_cfg(cfg) {
  const int n = cfg.windowSamples;
  const double binHz = double(cfg.sampleRate) / n;
  m_binOfFft.assign(n / 2 + 1, -1);
  const int linearBins = static_cast<int>(std::floor(cfg.linearBelowHz / binHz));
  int maxBin = 0;
  for (int k = 1; k <= n / 2; ++k) {
    const double f = k * binHz;
    if (f > cfg.maxHz) break;
    int b;
    if (k <= linearBins) {
      b = k - 1;
    } else {
      const double ref = std::max(cfg.linearBelowHz, binHz);
      b = linearBins + static_cast<int>(std::lround(12.0 * std::log2(f / ref)));
      b = std::max(b, linearBins);
    }
    m_binOfFft[k] = b;
    maxBin = std::max(maxBin, b);
  }
  m_bins = maxBin + 1;
  m_dims = 2 * (m_bins + 1) + (cfg.chromaWeight > 0 ? 13 : 0);
  m_chromaOf.resize(static_cast<std::size_t>(m_bins));
  for (int b = 0; b < m_bins; ++b) {
    const double midi = 69.0 + 12.0 * std::log2(this->binHz(b) / 440.0);
    m_chromaOf[static_cast<std::size_t>(b)] = ((static_cast<int>(std::lround(midi)) % 12) + 12) % 12;
  }
  m_window.resize(n);
  for (int i = 0; i < n; ++i) m_window[i] = 0.5f - 0.5f * std::cos(2.0 * M_PI * i / n);
  m_ring.assign(n, 0.f);
  m_frame.resize(n);
  m_spec.assign(m_bins, 0.f);
  m_prevSpec.assign(m_bins, 0.f);
  m_onsetMem.assign(m_bins, 0.f);
  m_onsetKeep = cfg.onsetDecaySeconds > 0 ? static_cast<float>(std::exp(-cfg.hopSeconds() / cfg.onsetDecaySeconds)) : 0.f;
  m_blockFrames = std::max(1, static_cast<int>(std::lround(0.5 / cfg.hopSeconds())));
  m_blocks = std::max(1, static_cast<int>(std::lround(cfg.noiseWindowSeconds / 0.5)));
  m_blockMin.assign(m_bins, 1e30f);
  m_blockMins.assign(static_cast<std::size_t>(m_blocks) * m_bins, 1e30f);
  m_fft = std::make_unique<duet::fft::RealFft>(n);
  if (cfg.spectrumWeight() < -1e-9)
    throw duet::Error("features: onsetWeight + chromaWeight + embeddingWeight + transcriptionWeight must be <= 1");
  if (cfg.embeddingWeight > 0) {
    m_model = EmbeddingModel::shared(EmbeddingModel::resolve(cfg.embedding));
    if (m_model->bins != m_bins || m_model->sampleRate != cfg.sampleRate || m_model->hopSamples != cfg.hopSamples ||
        m_model->windowSamples != cfg.windowSamples)
      throw duet::Error("features: the frame-embedding model '" + cfg.embedding + "' was trained on " +
                        std::to_string(m_model->bins) + " spectrum bins at " + std::to_string(m_model->sampleRate) + " Hz, hop " +
                        std::to_string(m_model->hopSamples) + ", window " + std::to_string(m_model->windowSamples) +
                        "; these settings give " + std::to_string(m_bins) + " bins at " + std::to_string(cfg.sampleRate) +
                        " Hz, hop " + std::to_string(cfg.hopSamples) + ", window " + std::to_string(cfg.windowSamples));
    m_embIn = std::make_unique<EmbeddingInput>(m_bins + 1, m_model->specLags, m_model->onsets);
    m_embX.assign(static_cast<std::size_t>(m_model->inDims()), 0.f);
    m_embBias.resize(static_cast<std::size_t>(m_model->outDims));
    for (int k = 0; k < m_model->outDims; ++k)
      m_embBias[static_cast<std::size_t>(k)] =
          duet::dot(m_model->w.data() + static_cast<std::size_t>(k) * m_embX.size(), m_model->mean.data(), m_model->inDims());
    m_embH.assign(static_cast<std::size_t>(m_model->hidden), 0.f);
    m_embHBias.resize(m_embH.size());
    for (int k = 0; k < m_model->hidden; ++k)
      m_embHBias[static_cast<std::size_t>(k)] =
          duet::dot(m_model->w1.data() + static_cast<std::size_t>(k) * m_embX.size(), m_model->mean.data(), m_model->inDims()) -
          m_model->b1[static_cast<std::size_t>(k)];
    m_unitSpec.assign(static_cast<std::size_t>(m_bins + 1), 0.f);
    m_unitOnset.assign(static_cast<std::size_t>(m_bins + 1), 0.f);
    m_embOffset = m_dims;
    m_dims += m_model->outDims + 1;
  }
  if (cfg.transcriptionWeight > 0) {
    if (cfg.sampleRate != TranscriberModel::kSampleRate)
      throw duet::Error("features: the transcription part needs sampleRate 22050, not " + std::to_string(cfg.sampleRate));
    const std::filesystem::path dir = TranscriberModel::dirFor(cfg.transcription);
    StreamingTranscriberConfig sc;
    sc.cqtLookaheadFrames = cfg.transcriptionLookahead;
    m_stream = std::make_unique<StreamingTranscriber>(TranscriberModel::shared(dir), sc);
    // Frame q's transcription reads the activations around its window's centre, ((q + 1) hop -
    // window / 2) / 256, and the one after: the delay makes sure the stream has given both.
    const int needSamples = TranscriberModel::kHop * (m_stream->latencyFrames() + 2) + 1 - cfg.windowSamples / 2;
    m_delay = std::max(0, (needSamples + cfg.hopSamples - 1) / cfg.hopSamples);
    m_trOffset = m_dims;
    m_dims += TranscriberModel::kNotes + 1;
    m_act.assign(static_cast<std::size_t>(kActRing) * TranscriberModel::kNotes, 0.f);
    m_popNote.assign(TranscriberModel::kNotes, 0.f);
    m_popOnset.assign(TranscriberModel::kNotes, 0.f);
    m_pending.assign(static_cast<std::size_t>(m_delay + 1) * static_cast<std::size_t>(m_dims), 0.f);
    m_pendingDb.assign(static_cast<std::size_t>(m_delay + 1), -240.0);
  }
}

FeatureExtractor::~FeatureExtractor() = default;

void FeatureExtractor::reset() noexcept {
  std::fill(m_ring.begin(), m_ring.end(), 0.f);
  std::fill(m_prevSpec.begin(), m_prevSpec.end(), 0.f);
  std::fill(m_onsetMem.begin(), m_onsetMem.end(), 0.f);
  std::fill(m_blockMin.begin(), m_blockMin.end(), 1e30f);
  std::fill(m_blockMins.begin(), m_blockMins.end(), 1e30f);
  m_blockPos = m_blocksFilled = m_blockHead = 0;
  m_ringPos = 0;
  if (m_embIn) m_embIn->reset();
  if (m_stream) {
    m_stream->reset();
    std::fill(m_act.begin(), m_act.end(), 0.f);
    m_actNewest = -1;
  }
  m_calls = 0;
}

double FeatureExtractor::process(const float* hop, float* out) noexcept {
  if (!m_stream) return computeFrame(hop, out);
  constexpr int kNotes = TranscriberModel::kNotes;
  m_stream->push(hop, static_cast<std::size_t>(m_cfg.hopSamples));
  long long k = 0;
  while (m_stream->pop(k, m_popNote.data(), m_popOnset.data())) {
    std::copy_n(m_popOnset.data(), kNotes, &m_act[static_cast<std::size_t>(k % kActRing) * kNotes]);
    m_actNewest = k;
  }
  const auto dims = static_cast<std::size_t>(m_dims);
  const long long i = m_calls++;
  const auto slots = static_cast<long long>(m_delay + 1);
  m_pendingDb[static_cast<std::size_t>(i % slots)] = computeFrame(hop, &m_pending[static_cast<std::size_t>(i % slots) * dims]);
  const long long q = std::max(0LL, i - m_delay);  // the frame that comes out
  const auto slot = static_cast<std::size_t>(q % slots);
  std::copy_n(&m_pending[slot * dims], m_trOffset, out);
  // Its transcription: the onset activations at its window's centre, interpolated.
  float* t = out + m_trOffset;
  const double x = std::max(0.0, (double(q + 1) * m_cfg.hopSamples - m_cfg.windowSamples / 2.0) / TranscriberModel::kHop);
  const auto k0 = std::min(static_cast<long long>(x), std::max(0LL, m_actNewest));
  const long long k1 = std::min(k0 + 1, std::max(0LL, m_actNewest));
  const float f = k1 > k0 ? static_cast<float>(x - double(k0)) : 0.f;
  const bool any = m_actNewest >= 0;
  const float* a0 = &m_act[static_cast<std::size_t>(k0 % kActRing) * kNotes];
  const float* a1 = &m_act[static_cast<std::size_t>(k1 % kActRing) * kNotes];
  double e = m_cfg.transcriptionFloor * m_cfg.transcriptionFloor;
  for (int n = 0; n < kNotes; ++n) {
    t[n] = any ? a0[n] * (1.f - f) + a1[n] * f : 0.f;
    e += double(t[n]) * t[n];
  }
  t[kNotes] = static_cast<float>(m_cfg.transcriptionFloor);
  const float g = static_cast<float>(std::sqrt(m_cfg.transcriptionWeight / e));
  for (int n = 0; n <= kNotes; ++n) t[n] *= g;
  return m_pendingDb[slot];
}

DUET_SIMD_CLONES double FeatureExtractor::computeFrame(const float* hop, float* out) noexcept {
  const int n = m_cfg.windowSamples;
  const int h = m_cfg.hopSamples;
  // The ring in two straight runs (a modulo per sample was a fifth of the extractor's time).
  const auto un = static_cast<std::size_t>(n);
  for (std::size_t i = 0, uh = static_cast<std::size_t>(h); i < uh;) {
    const std::size_t run = std::min(uh - i, un - m_ringPos);
    std::copy(hop + i, hop + i + run, m_ring.begin() + static_cast<std::ptrdiff_t>(m_ringPos));
    i += run;
    m_ringPos = (m_ringPos + run) % un;
  }
  float* in = m_fft->input();
  // Oldest samples first: m_ring[m_ringPos..n), then [0..m_ringPos).
  const auto pos = static_cast<std::ptrdiff_t>(m_ringPos);
  std::copy(m_ring.begin() + pos, m_ring.end(), in);
  std::copy(m_ring.begin(), m_ring.begin() + pos, in + (n - pos));
  double part[4] = {0, 0, 0, 0};
  for (int i = 0; i + 4 <= n; i += 4)
    for (int j = 0; j < 4; ++j) part[j] += double(in[i + j]) * in[i + j];
  for (int i = n - n % 4; i < n; ++i) part[0] += double(in[i]) * in[i];
  const double energy = (part[0] + part[1]) + (part[2] + part[3]);
  for (int i = 0; i < n; ++i) in[i] *= m_window[i];
  const double rms = std::sqrt(energy / n);
  const double db = 20.0 * std::log10(rms + 1e-12);
  m_fft->forward();
  const std::complex<float>* spectrum = m_fft->spectrum();
  std::fill(m_spec.begin(), m_spec.end(), 0.f);
  for (int k = 1; k <= n / 2; ++k) {
    const int b = m_binOfFft[k];
    if (b < 0) continue;
    m_spec[b] += std::norm(spectrum[k]);
  }
  const bool silent = db < m_cfg.silenceDb;
  const float k = static_cast<float>(m_cfg.noiseSubtract);
  const bool blockDone = ++m_blockPos >= m_blockFrames;
  for (int b = 0; b < m_bins; ++b) {
    m_blockMin[b] = std::min(m_blockMin[b], m_spec[b]);
    float floor = m_blockMin[b];
    for (int k2 = 0; k2 < m_blocksFilled; ++k2) floor = std::min(floor, m_blockMins[static_cast<std::size_t>(k2) * m_bins + b]);
    const float clean = std::max(0.f, m_spec[b] - k * floor);
    if (blockDone) {
      m_blockMins[static_cast<std::size_t>(m_blockHead) * m_bins + b] = m_blockMin[b];
      m_blockMin[b] = 1e30f;
    }
    m_spec[b] = silent ? 0.f : static_cast<float>(std::log1p(m_cfg.compression * clean));
  }
  if (blockDone) {
    m_blockPos = 0;
    m_blockHead = (m_blockHead + 1) % m_blocks;
    m_blocksFilled = std::min(m_blocksFilled + 1, m_blocks);
  }

  // Spectrum part.
  float* spec = out;
  float* onset = out + m_bins + 1;
  double ss = 0.0, os = 0.0;
  for (int b = 0; b < m_bins; ++b) {
    spec[b] = m_spec[b];
    ss += double(m_spec[b]) * m_spec[b];
    const float d = m_spec[b] - m_prevSpec[b];
    m_onsetMem[b] = std::max(d > 0.f ? d : 0.f, m_onsetMem[b] * m_onsetKeep);
    onset[b] = m_onsetMem[b];
    os += double(onset[b]) * onset[b];
  }
  spec[m_bins] = static_cast<float>(m_cfg.spectrumFloor);
  onset[m_bins] = static_cast<float>(m_cfg.onsetFloor);
  ss += m_cfg.spectrumFloor * m_cfg.spectrumFloor;
  os += m_cfg.onsetFloor * m_cfg.onsetFloor;
  if (m_cfg.chromaWeight > 0) {
    float* chroma = out + 2 * (m_bins + 1);
    std::fill(chroma, chroma + 13, 0.f);
    for (int b = 0; b < m_bins; ++b) chroma[m_chromaOf[b]] += m_spec[b];
    chroma[12] = static_cast<float>(m_cfg.spectrumFloor);
    double cs = 0;
    for (int c = 0; c < 13; ++c) cs += double(chroma[c]) * chroma[c];
    const float kc = static_cast<float>(std::sqrt(m_cfg.chromaWeight) / std::sqrt(cs));
    for (int c = 0; c < 13; ++c) chroma[c] *= kc;
  }
  if (m_model) {
    // The embedding sees the unit parts, whatever their weights.
    const float us = static_cast<float>(1.0 / std::sqrt(ss)), uo = static_cast<float>(1.0 / std::sqrt(os));
    for (int b = 0; b <= m_bins; ++b) {
      m_unitSpec[static_cast<std::size_t>(b)] = spec[b] * us;
      m_unitOnset[static_cast<std::size_t>(b)] = onset[b] * uo;
    }
    m_embIn->push(m_unitSpec.data(), m_unitOnset.data(), m_embX.data());
    float* e = out + m_embOffset;
    const int outDims = m_model->outDims, inDims = m_model->inDims();
    const int hidden = m_model->hidden;
    for (int u = 0; u < hidden; ++u)
      m_embH[static_cast<std::size_t>(u)] = std::max(
          0.f, duet::dot(m_model->w1.data() + static_cast<std::size_t>(u) * static_cast<std::size_t>(inDims), m_embX.data(), inDims) -
                   m_embHBias[static_cast<std::size_t>(u)]);
    double es = 0;
    for (int j = 0; j < outDims; ++j) {
      e[j] = duet::dot(m_model->w.data() + static_cast<std::size_t>(j) * static_cast<std::size_t>(inDims), m_embX.data(), inDims) -
             m_embBias[static_cast<std::size_t>(j)];
      if (hidden > 0)
        e[j] += duet::dot(m_model->w2.data() + static_cast<std::size_t>(j) * static_cast<std::size_t>(hidden), m_embH.data(), hidden);
      es += double(e[j]) * e[j];
    }
    // A small constant: a frame at the mean (rare) is still a unit vector.
    e[outDims] = 1e-3f;
    es += 1e-6;
    const float ke = static_cast<float>(std::sqrt(m_cfg.embeddingWeight) / std::sqrt(es));
    for (int j = 0; j <= outDims; ++j) e[j] *= ke;
  }
  const float ks = static_cast<float>(std::sqrt(std::max(0.0, m_cfg.spectrumWeight())) / std::sqrt(ss));
  const float ko = static_cast<float>(std::sqrt(m_cfg.onsetWeight) / std::sqrt(os));
  for (int b = 0; b <= m_bins; ++b) {
    spec[b] *= ks;
    onset[b] *= ko;
  }
  std::swap(m_spec, m_prevSpec);  // both preallocated: a pointer swap, no allocation
  return db;
}

void FeatureExtractor::setTempo(double ratio) noexcept {
  if (m_embIn) m_embIn->setTempo(ratio);
  if (m_cfg.onsetDecaySeconds <= 0) return;
  const double r = std::clamp(ratio, 0.5, 2.0);
  m_onsetKeep = static_cast<float>(std::exp(-m_cfg.hopSeconds() * r / m_cfg.onsetDecaySeconds));
}

double FeatureExtractor::binHz(int bin) const {
  const double binHz = double(m_cfg.sampleRate) / m_cfg.windowSamples;
  const int linearBins = static_cast<int>(std::floor(m_cfg.linearBelowHz / binHz));
  if (bin < linearBins) return (bin + 1) * binHz;
  return std::max(m_cfg.linearBelowHz, binHz) * std::pow(2.0, (bin - linearBins) / 12.0);
}

ChromaProjector::ChromaProjector(const FeatureExtractor& fx) : m_bins(fx.bins()) {
  m_class.resize(static_cast<std::size_t>(m_bins));
  for (int b = 0; b < m_bins; ++b) m_class[static_cast<std::size_t>(b)] = fx.pitchClass(b);
}

void ChromaProjector::accumulate(const float* full, float* out) const noexcept {
  for (int b = 0; b < m_bins; ++b) {
    out[m_class[b]] += full[b];
    out[12 + m_class[b]] += full[m_bins + 1 + b];
  }
  out[24] += full[m_bins];
  out[25] += full[2 * m_bins + 1];
}

void ChromaProjector::normalise(float* v) noexcept {
  double n = 0;
  for (int i = 0; i < kDims; ++i) n += double(v[i]) * v[i];
  const float k = n > 0 ? static_cast<float>(1.0 / std::sqrt(n)) : 0.f;
  for (int i = 0; i < kDims; ++i) v[i] *= k;
}

std::vector<float> FeatureExtractor::computeAll(const std::vector<float>& signal, std::size_t* frames) {
  reset();
  const std::size_t h = static_cast<std::size_t>(m_cfg.hopSamples);
  const std::size_t count = signal.size() / h;
  std::vector<float> out(count * m_dims);
  for (std::size_t t = 0; t < count; ++t) process(signal.data() + t * h, out.data() + t * m_dims);
  if (frames) *frames = count;
  return out;
}

DUET_SIMD_CLONES void frameCosts(const float* live, const float* rows, int dims, std::size_t lo, std::size_t hi,
                                 float* out) noexcept {
  for (std::size_t j = lo; j < hi; ++j) out[j] = frameCost(live, rows + j * static_cast<std::size_t>(dims), dims);
}

}  // namespace tracker
