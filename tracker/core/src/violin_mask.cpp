#include "tracker/violin_mask.hpp"

#include <algorithm>
#include <cmath>

namespace tracker {

void fields(duet::config::Visitor& r, ViolinMaskConfig& c) {
  r.boolean("mask", c.enabled, "opt-in for a piano microphone that hears the loudspeakers: the violin part's bins are "
          "masked out of the onset features (live: at the reported position, where the animator "
          "plays; rehearsal: at each frame's own place). Off by default: on the bench's real music "
          "it gained little and cost the loopback duet's timing in one variant "
          "(`tracker/README.md`); a bundle without a violin part is never affected");
  r.integer("harmonics", c.harmonics, 1, 32, "partials masked per violin note");
  r.number("beforeSeconds", c.beforeSeconds, {0, 2}, "a violin note is masked from this long before its onset (the animator may lead)");
  r.number("afterSeconds", c.afterSeconds, {0, 2}, "and until this long after its end (release and the analysis window)");
  r.boolean("onsetsOnly", c.onsetsOnly, "mask the onset part only; false masks the spectrum and chroma too (measured worse)");
  r.boolean("keepPianoBins", c.keepPianoBins, "bins the piano part sounds in at the same time are not masked (they carry the piano's own "
          "onsets)");
}

void readConfig(duet::config::Reader& r, ViolinMaskConfig& c) {
  fields(r, c);
  r.finish();
}

ViolinMask::ViolinMask(const ViolinMaskConfig& cfg, const FeatureConfig& features,
                       const std::vector<duet::midi::Note>& violinNotes, const duet::MonotoneMap& rehearsalToReference,
                       std::size_t rehearsalFrames, const std::vector<duet::midi::Note>& pianoNotes)
    : m_fc(features), m_onsetsOnly(cfg.onsetsOnly) {
  if (!cfg.enabled || violinNotes.empty()) return;
  const FeatureExtractor fx(features);
  m_bins = fx.bins();
  m_dims = fx.dimensions();
  m_chromaOf.resize(static_cast<std::size_t>(m_bins));
  for (int b = 0; b < m_bins; ++b) m_chromaOf[static_cast<std::size_t>(b)] = fx.pitchClass(b);
  // Each bin's band: half-way to its neighbours' centres.
  std::vector<double> lo(static_cast<std::size_t>(m_bins)), hi(static_cast<std::size_t>(m_bins));
  for (int b = 0; b < m_bins; ++b) {
    const double c = fx.binHz(b);
    lo[static_cast<std::size_t>(b)] = b > 0 ? 0.5 * (c + fx.binHz(b - 1)) : 0.0;
    hi[static_cast<std::size_t>(b)] = b + 1 < m_bins ? 0.5 * (c + fx.binHz(b + 1)) : 1e9;
  }
  auto binOf = [&](double hz) -> int {
    for (int b = 0; b < m_bins; ++b)
      if (hz >= lo[static_cast<std::size_t>(b)] && hz < hi[static_cast<std::size_t>(b)]) return b;
    return -1;
  };
  // The bins of each MIDI pitch's first partials.
  std::vector<std::vector<std::uint16_t>> pitchBins(128);
  for (int p = 0; p < 128; ++p) {
    const double f0 = 440.0 * std::pow(2.0, (p - 69) / 12.0);
    for (int h = 1; h <= cfg.harmonics; ++h) {
      const int b = binOf(f0 * h);
      if (b < 0) continue;
      auto& v = pitchBins[static_cast<std::size_t>(p)];
      if (std::find(v.begin(), v.end(), b) == v.end()) v.push_back(static_cast<std::uint16_t>(b));
    }
  }
  auto sorted = [](std::vector<duet::midi::Note> v) {
    std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.onSeconds < b.onSeconds; });
    return v;
  };
  const auto notes = sorted(violinNotes);
  const auto piano = cfg.keepPianoBins ? sorted(pianoNotes) : std::vector<duet::midi::Note>{};
  const double hop = features.hopSeconds();
  m_start.assign(rehearsalFrames + 1, 0);
  std::vector<char> on(static_cast<std::size_t>(m_bins)), keep(static_cast<std::size_t>(m_bins));
  // Marks the bins of the notes sounding around reference time t (from beforeSeconds before
  // their onset to afterSeconds after their end); `first` skips notes long over.
  auto mark = [&](const std::vector<duet::midi::Note>& v, std::size_t& first, double t, std::vector<char>& out) {
    while (first < v.size() && v[first].offSeconds + cfg.afterSeconds + 30.0 < t) ++first;
    for (std::size_t k = first; k < v.size() && v[k].onSeconds - cfg.beforeSeconds <= t; ++k)
      if (t <= v[k].offSeconds + cfg.afterSeconds)
        for (auto b : pitchBins[v[k].pitch]) out[b] = 1;
  };
  std::size_t firstViolin = 0, firstPiano = 0;
  for (std::size_t j = 0; j < rehearsalFrames; ++j) {
    m_start[j] = static_cast<std::uint32_t>(m_list.size());
    const double t = rehearsalToReference((double(j) + 1) * hop);  // the frame's end, on the reference
    std::fill(on.begin(), on.end(), 0);
    std::fill(keep.begin(), keep.end(), 0);
    mark(notes, firstViolin, t, on);
    mark(piano, firstPiano, t, keep);
    for (int b = 0; b < m_bins; ++b)
      if (on[static_cast<std::size_t>(b)] && !keep[static_cast<std::size_t>(b)]) m_list.push_back(static_cast<std::uint16_t>(b));
  }
  m_start[rehearsalFrames] = static_cast<std::uint32_t>(m_list.size());
  if (m_list.empty()) m_start.clear();
}

namespace {
void rescale(float* v, int n, double norm) noexcept {
  double s = 0;
  for (int i = 0; i < n; ++i) s += double(v[i]) * v[i];
  if (s <= 0) return;
  const float k = static_cast<float>(norm / std::sqrt(s));
  for (int i = 0; i < n; ++i) v[i] *= k;
}
}  // namespace

void ViolinMask::apply(std::size_t frame, float* f) const noexcept {
  if (frame + 1 >= m_start.size()) return;
  const std::uint32_t a = m_start[frame], e = m_start[frame + 1];
  if (a == e) return;
  float* spec = f;
  float* onset = f + m_bins + 1;
  if (m_onsetsOnly) {
    for (std::uint32_t i = a; i < e; ++i) onset[m_list[i]] = 0.f;
    rescale(onset, m_bins + 1, std::sqrt(m_fc.onsetWeight));
    return;
  }
  for (std::uint32_t i = a; i < e; ++i) {
    spec[m_list[i]] = 0.f;
    onset[m_list[i]] = 0.f;
  }
  // Each part back to its weight, as FeatureExtractor::process made it (its "nothing here"
  // dimension included, so a frame with nothing left reads as empty).
  if (m_fc.chromaWeight > 0) {
    float* chroma = f + 2 * (m_bins + 1);
    std::fill(chroma, chroma + 13, 0.f);
    for (int b = 0; b < m_bins; ++b) chroma[m_chromaOf[static_cast<std::size_t>(b)]] += spec[b];
    chroma[12] = spec[m_bins];  // the floor, on the spectrum part's scale
    rescale(chroma, 13, std::sqrt(m_fc.chromaWeight));
  }
  rescale(spec, m_bins + 1, std::sqrt(std::max(0.0, m_fc.spectrumWeight())));
  rescale(onset, m_bins + 1, std::sqrt(m_fc.onsetWeight));
}

void ViolinMask::applyAll(float* rows, std::size_t count) const noexcept {
  for (std::size_t j = 0; j < count; ++j) apply(j, rows + j * static_cast<std::size_t>(m_dims));
}

}  // namespace tracker
