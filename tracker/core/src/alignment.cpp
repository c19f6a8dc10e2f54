#include "tracker/alignment.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace tracker {

void fields(duet::config::Visitor& r, AlignmentConfig& c) {
  r.number("transcriptionWeight", c.transcriptionWeight, {0, 1}, "the rehearsal's alignment to the reference (`tracker/alignment.hpp`): the share of "
          "basic-pitch's windowed onset activations in each frame, the rest the features above; "
          "offline they come with no delay. 1: the onsets alone (no features); 0: the features "
          "alone, the model is not loaded. `duet eval tracking` defaults to 0.9: a concert's piano "
          "microphone hears the violin too. Measured in `tracker/README.md`, \"Offline alignment\"");
  r.string("transcription", c.transcription, "the model's folder, as `features.transcription`");
  r.number("transcriptionFloor", c.transcriptionFloor, {1e-6, 10}, "the onset part's \"nothing here\" value");
  r.number("straightenSeconds", c.straightenSeconds, {0, 60}, "staircases in the path at least this long (one side lingers, then the other catches up) "
          "become straight lines; 0: off. The anchors do more (0.5 s gave the adagio 63.7 -> 70.7% "
          "where the anchors gave 100%)");
  r.number("anchorThreshold", c.anchorThreshold, {0, 1}, "onset anchors: where the path pairs an onset of the one recording (a peak of its "
          "strongest key's onset activation at least this high) with one of the other within "
          "`anchorToleranceSeconds`, the two are paired exactly and between anchors the path is a "
          "straight line (held notes and rests at the music's steady time); 0: the DTW path as it "
          "is. Needs the transcription (a weight > 0)");
  r.number("anchorToleranceSeconds", c.anchorToleranceSeconds, {0, 1}, "how far from the path the other side's onset may be");
  r.check(!(c.transcriptionWeight > 0 && c.transcription.empty()), r.dotted("transcription") + " must name a model when transcriptionWeight > 0");
}

void readConfig(duet::config::Reader& r, AlignmentConfig& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const AlignmentConfig& c) { return duet::config::write(c); }

void fields(duet::config::Visitor& r, DtwConfig& c) {
  r.integer("radius", c.radius, 1, 1000, "band half-width of the multiscale DTW at each level, frames");
  int full = static_cast<int>(c.fullBelow);
  r.integer("fullBelow", full, 4, 20000, "sequences this short are aligned in full");
  c.fullBelow = static_cast<std::size_t>(full);
}

void readConfig(duet::config::Reader& r, DtwConfig& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const DtwConfig& c) { return duet::config::write(c); }

int activationRows(const NoteActivations& a, std::size_t rows, const FeatureConfig& fc, double noteWeight,
                   double onsetWeight, double floor, float* out, std::size_t stride) {
  constexpr int kNotes = TranscriberModel::kNotes;
  const int parts = (noteWeight > 0) + (onsetWeight > 0);
  if (parts == 0) return 0;
  const double hop = fc.hopSeconds(), centre = (fc.windowSamples / 2.0) / fc.sampleRate;
  const float zero[kNotes] = {};
  for (std::size_t i = 0; i < rows; ++i) {
    const double x = std::max(0.0, ((double(i) + 1) * hop - centre) / NoteActivations::kHopSeconds);
    const std::size_t k0 = a.frames == 0 ? 0 : std::min(static_cast<std::size_t>(x), a.frames - 1);
    const std::size_t k1 = a.frames == 0 ? 0 : std::min(k0 + 1, a.frames - 1);
    const float f = k1 > k0 ? static_cast<float>(x - double(k0)) : 0.f;
    float* p = out + i * stride;
    for (int part = 0; part < 2; ++part) {
      const double w = part == 0 ? noteWeight : onsetWeight;
      if (w <= 0) continue;
      const auto& v = part == 0 ? a.note : a.onset;
      const float* v0 = a.frames ? &v[k0 * kNotes] : zero;
      const float* v1 = a.frames ? &v[k1 * kNotes] : zero;
      double e = floor * floor;
      for (int k = 0; k < kNotes; ++k) {
        p[k] = v0[k] * (1.f - f) + v1[k] * f;
        e += double(p[k]) * p[k];
      }
      p[kNotes] = static_cast<float>(floor);
      const float g = static_cast<float>(std::sqrt(w / e));
      for (int k = 0; k <= kNotes; ++k) p[k] *= g;
      p += kNotes + 1;
    }
  }
  return parts * (kNotes + 1);
}

FrameMatrix alignmentFrames(const std::vector<float>& features, std::size_t rows, int featureDims,
                            const NoteActivations* activations, const FeatureConfig& fc, const AlignmentConfig& ac) {
  FrameMatrix m;
  m.rows = rows;
  if (activations) {
    std::vector<float> onsets(rows * (TranscriberModel::kNotes + 1));
    activationRows(*activations, rows, fc, 0.0, 1.0, 1.0, onsets.data(), TranscriberModel::kNotes + 1);
    m.onsetStrength.resize(rows);
    for (std::size_t i = 0; i < rows; ++i) {  // the part is (a, 1) / |(a, 1)|: a key's value over the floor's
      const float* o = &onsets[i * (TranscriberModel::kNotes + 1)];
      m.onsetStrength[i] = *std::max_element(o, o + TranscriberModel::kNotes) / o[TranscriberModel::kNotes];
    }
  }
  const double w = activations ? ac.transcriptionWeight : 0.0;
  if (w <= 0) {
    m.dims = featureDims;
    m.data = features;
    return m;
  }
  const int featDims = w < 1 ? featureDims : 0;  // w = 1: the onsets alone
  m.dims = featDims + TranscriberModel::kNotes + 1;
  m.data.assign(rows * static_cast<std::size_t>(m.dims), 0.f);
  const float g = static_cast<float>(std::sqrt(1.0 - w));
  for (std::size_t i = 0; i < rows; ++i)
    for (int k = 0; k < featDims; ++k)
      m.data[i * std::size_t(m.dims) + std::size_t(k)] = g * features[i * std::size_t(featureDims) + std::size_t(k)];
  activationRows(*activations, rows, fc, 0.0, w, ac.transcriptionFloor, m.data.data() + featDims, std::size_t(m.dims));
  return m;
}

FrameMatrix alignmentFrames(const std::vector<float>& signal, const FeatureConfig& fc, const AlignmentConfig& ac) {
  FeatureConfig plain = fc;
  plain.transcriptionWeight = 0;  // the online part waits for its frames; offline they come from the windowed form
  FeatureExtractor fx(plain);
  std::size_t rows = 0;
  const auto features = fx.computeAll(signal, &rows);
  if (ac.transcriptionWeight <= 0) return alignmentFrames(features, rows, fx.dimensions(), nullptr, fc, ac);
  if (fc.sampleRate != TranscriberModel::kSampleRate)
    throw duet::Error("alignment: the transcription model needs 22050 Hz audio (features.sampleRate is " +
                      std::to_string(fc.sampleRate) + "); set alignment.transcriptionWeight to 0 or the rate to 22050");
  NoteTranscriber tr(TranscriberModel::shared(TranscriberModel::dirFor(ac.transcription)));
  const auto act = tr.transcribe(signal.data(), signal.size());
  return alignmentFrames(features, rows, fx.dimensions(), &act, fc, ac);
}

namespace {
// Frames where s peaks: at least `threshold`, the largest within +-radius (the first of equals).
std::vector<int> peaks(const std::vector<float>& s, double threshold, int radius) {
  std::vector<int> out;
  const int n = static_cast<int>(s.size());
  for (int i = 0; i < n; ++i) {
    if (s[std::size_t(i)] < threshold) continue;
    bool top = true;
    for (int k = std::max(0, i - radius); k <= std::min(n - 1, i + radius) && top; ++k)
      top = k < i ? s[std::size_t(k)] < s[std::size_t(i)] : s[std::size_t(k)] <= s[std::size_t(i)];
    if (top) out.push_back(i);
  }
  return out;
}
}  // namespace

DtwPath anchorAtOnsets(const DtwPath& path, const std::vector<float>& a, const std::vector<float>& b, double threshold,
                       int toleranceFrames) {
  if (path.points.size() < 2 || a.empty() || b.empty() || threshold <= 0) return path;
  const auto pa = peaks(a, threshold, 3), pb = peaks(b, threshold, 3);
  // The path's mean column at each row.
  const int n = path.points.back().first + 1, m = path.points.back().second + 1;
  std::vector<double> sum(std::size_t(n), 0.0), cnt(std::size_t(n), 0.0);
  for (const auto& [i, j] : path.points) {
    sum[std::size_t(i)] += j;
    cnt[std::size_t(i)] += 1;
  }
  std::vector<std::pair<int, int>> anchors{path.points.front()};
  for (int i : pa) {
    if (i >= n || cnt[std::size_t(i)] == 0) continue;
    const double j = sum[std::size_t(i)] / cnt[std::size_t(i)];
    // The other side's onset nearest to where the path puts this one.
    const auto it = std::lower_bound(pb.begin(), pb.end(), j);
    int best = -1;
    for (auto c : {it, it == pb.begin() ? it : it - 1})
      if (c != pb.end() && (best < 0 || std::abs(*c - j) < std::abs(best - j))) best = *c;
    if (best < 0 || std::abs(best - j) > toleranceFrames || best >= m) continue;
    if (i > anchors.back().first && best > anchors.back().second) anchors.emplace_back(i, best);
  }
  const auto last = path.points.back();
  while (anchors.size() > 1 && (anchors.back().first >= last.first || anchors.back().second >= last.second)) anchors.pop_back();
  anchors.push_back(last);
  DtwPath out;
  out.meanCost = path.meanCost;
  out.cellsVisited = path.cellsVisited;
  for (std::size_t k = 0; k + 1 < anchors.size(); ++k) appendLine(out.points, anchors[k], anchors[k + 1]);
  out.points.push_back(last);
  return out;
}

DtwPath alignRecordings(const std::vector<float>& a, const std::vector<float>& b, const FeatureConfig& fc,
                        const AlignmentConfig& ac, const DtwConfig& dtw) {
  const auto fa = alignmentFrames(a, fc, ac);
  const auto fb = alignmentFrames(b, fc, ac);
  if (fa.rows < 2 || fb.rows < 2) throw duet::Error("alignment: a recording is too short to align (under two frames)");
  return alignFrames(fa, fb, fc, ac, dtw);
}

DtwPath alignFrames(const FrameMatrix& a, const FrameMatrix& b, const FeatureConfig& fc, const AlignmentConfig& ac,
                    const DtwConfig& dtw) {
  auto path = multiscaleDtw(a.data.data(), a.rows, b.data.data(), b.rows, a.dims, dtw);
  path = straighten(path, static_cast<int>(std::lround(ac.straightenSeconds / fc.hopSeconds())));
  if (ac.anchorThreshold > 0)
    path = anchorAtOnsets(path, a.onsetStrength, b.onsetStrength, ac.anchorThreshold,
                          static_cast<int>(std::lround(ac.anchorToleranceSeconds / fc.hopSeconds())));
  return path;
}

}  // namespace tracker
