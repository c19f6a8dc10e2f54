#include "duet/eval_tracking.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"
#include "plot/plot.hpp"

namespace duet::tools {
namespace {
// Aligns a live recording to its reference and returns the map reference time -> live time at
// which each reference frame *first* sounded: where the live side lingers (a held note played
// slower), the path pairs one reference frame with a run of live frames, and an onset is at the
// run's start, not its middle.
MonotoneMap align(const std::vector<float>& live, const std::vector<float>& ref, const tracker::FeatureConfig& fc,
                  const tracker::AlignmentConfig& ac, const tracker::DtwConfig& dtw, double* cost) {
  if (live.size() < 2 * std::size_t(fc.hopSamples) || ref.size() < 2 * std::size_t(fc.hopSamples))
    throw Error("eval tracking: a recording or a reference is too short to align");
  const auto path = tracker::alignRecordings(live, ref, fc, ac, dtw);
  *cost = path.meanCost;
  // Frames at their content's centre (tracker::pathToPoints says why).
  const double hop = fc.hopSeconds(), centre = fc.centreSeconds();
  std::vector<std::pair<double, double>> pts{{0.0, 0.0}};
  int lastJ = -1;
  for (const auto& [i, j] : path.points)  // sorted by i, then j: the first i of each j comes first
    if (j != lastJ) {
      const double x = (j + 1) * hop - centre, y = (i + 1) * hop - centre;
      if (x > 0 && y > 0) pts.emplace_back(x, y);
      lastJ = j;
    }
  return MonotoneMap(std::move(pts));
}
// DTW places a held note's extra live frames anywhere in the note, and where a slow attack makes
// the first frame of a note look like the end of the previous one it may put them just before
// the onset: the onset then comes out up to a run early. A note's attack and the end of the
// previous note happen in real time, not at the tempo, so the refiner matches the reference's
// spectra around the onset (-50..+250 ms, 5 ms hop, no onset part) rigidly against the live
// side within +-200 ms of the DTW's estimate and takes the best-matching offset.
class OnsetRefiner {
 public:
  OnsetRefiner(const std::vector<float>& live, const std::vector<float>& ref, const tracker::FeatureConfig& fc)
      : m_cfg(fine(fc)) {
    tracker::FeatureExtractor a(m_cfg), b(m_cfg);
    m_live = a.computeAll(live, &m_nl);
    m_ref = b.computeAll(ref, &m_nr);
    m_dims = static_cast<std::size_t>(a.dimensions());
  }
  double operator()(double tau, double estimate) const {
    const double hop = m_cfg.hopSeconds();
    const long j0 = std::lround(tau / hop) - 1, i0 = std::lround(estimate / hop) - 1;
    const long before = std::lround(0.05 / hop), after = std::lround(0.25 / hop), reach = std::lround(0.2 / hop);
    if (j0 - before < 0 || j0 + after >= long(m_nr)) return estimate;
    double best = -1;
    long bestD = 0;
    for (long d = -reach; d <= reach; ++d) {
      if (i0 + d - before < 0 || i0 + d + after >= long(m_nl)) continue;
      double score = 0;
      for (long k = -before; k <= after; ++k) {
        const float* x = &m_ref[std::size_t(j0 + k) * m_dims];
        const float* y = &m_live[std::size_t(i0 + d + k) * m_dims];
        for (std::size_t c = 0; c < m_dims; ++c) score += double(x[c]) * y[c];
      }
      if (score > best) {
        best = score;
        bestD = d;
      }
    }
    return (i0 + bestD + 1) * hop;
  }

 private:
  static tracker::FeatureConfig fine(tracker::FeatureConfig c) {
    c.hopSamples = std::max(1, c.hopSamples / 4);
    c.onsetWeight = 0;
    c.embeddingWeight = 0;  // the model's context is in frames of the tracking hop
    c.transcriptionWeight = 0;  // and the online part's delay would shift every frame
    return c;
  }
  tracker::FeatureConfig m_cfg;
  std::vector<float> m_live, m_ref;
  std::size_t m_nl = 0, m_nr = 0, m_dims = 0;
};

// d live / d ref of the map at x over +-h, clamped to a plausible range.
double slope(const MonotoneMap& m, double x, double h) {
  const double lo = std::max(0.0, x - h);
  return std::clamp((m(lo + 2 * h) - m(lo)) / (2 * h), 0.1, 10.0);
}
}  // namespace

tracker::AlignmentConfig concertAlignment() {
  tracker::AlignmentConfig c;
  c.transcriptionWeight = 0.9;
  return c;
}

nlohmann::json DuetAssessment::toJson() const {
  return {{"violin_onsets", onsets.size()},
          {"mean_abs_latency_ms", meanAbsMs},
          {"median_abs_latency_ms", medianAbsMs},
          {"signed_mean_latency_ms", signedMeanMs},
          {"p95_abs_latency_ms", p95AbsMs},
          {"mean_abs_latency_16ths", meanAbs16ths},
          {"within_50ms_pct", 100 * within50},
          {"piano_alignment_cost", pianoCost},
          {"violin_alignment_cost", violinCost}};
}

DuetAssessment assessDuet(const DuetRecording& rec, const midi::File& score, int violinTrack,
                          const tracker::FeatureConfig& fc, const tracker::AlignmentConfig& ac,
                          const tracker::DtwConfig& dtw, const std::function<void(const std::string&)>& say) {
  if (violinTrack < 0 || violinTrack >= static_cast<int>(score.tracks.size()))
    throw Error("eval tracking: the score has no violin part");
  DuetAssessment out;
  if (say) say("[1/3] aligning the live piano to the reference piano");
  const MonotoneMap P = align(rec.livePiano, rec.refPiano, fc, ac, dtw, &out.pianoCost);  // ref -> live
  if (say) say("[2/3] aligning the live violin to the reference violin");
  const MonotoneMap V = align(rec.liveViolin, rec.refViolin, fc, ac, dtw, &out.violinCost);  // ref -> live
  OnsetRefiner refineViolin(rec.liveViolin, rec.refViolin, fc), refinePiano(rec.livePiano, rec.refPiano, fc);
  if (say) say("[3/3] latency at every violin onset (refined on a 5 ms grid)");

  std::vector<double> onsets;
  for (const auto& e : score.tracks[static_cast<std::size_t>(violinTrack)].events)
    if (e.kind == midi::EventKind::kNoteOn && e.b > 0) onsets.push_back(e.seconds);
  std::sort(onsets.begin(), onsets.end());
  onsets.erase(std::unique(onsets.begin(), onsets.end(), [](double a, double b) { return b - a < 1e-3; }), onsets.end());
  const double refEnd = std::min(P.xs().back(), V.xs().back());
  std::vector<double> abs;
  for (double tau : onsets) {
    if (tau <= 0.05 || tau >= refEnd - 0.05) continue;  // the alignments' pinned ends say nothing
    LatencyPoint p;
    p.refS = tau;
    p.liveS = refinePiano(tau, P(tau));
    p.latencyS = refineViolin(tau, V(tau)) - p.liveS;
    p.bpm = score.tempo.bpmAtSeconds(tau) / slope(P, tau, 1.0);
    p.sixteenths = p.latencyS / (60.0 / p.bpm / 4.0);
    out.onsets.push_back(p);
    abs.push_back(std::abs(p.latencyS) * 1000);
    out.signedMeanMs += p.latencyS * 1000;
    out.meanAbs16ths += std::abs(p.sixteenths);
  }
  if (!abs.empty()) {
    const double n = double(abs.size());
    out.signedMeanMs /= n;
    out.meanAbs16ths /= n;
    for (double a : abs) out.meanAbsMs += a / n;
    std::sort(abs.begin(), abs.end());
    out.medianAbsMs = abs[abs.size() / 2];
    out.p95AbsMs = abs[std::min(abs.size() - 1, static_cast<std::size_t>(0.95 * n))];
    out.within50 = double(std::count_if(abs.begin(), abs.end(), [](double a) { return a <= 50; })) / n;
  }
  // The pianist's tempo every 0.25 s of live time, over the music (not a lead-in or the tail).
  const double refLast = P.xs().back();
  for (double t = P(1.0); t < P(refLast - 1.0); t += 0.25) {
    const double tau = P.inverse(t);
    out.tempo.emplace_back(t, score.tempo.bpmAtSeconds(tau) / slope(P, tau, 1.0));
  }
  for (int bar = 1;; ++bar) {
    const double tau = score.tempo.beatsToSeconds(score.beatsAtBar(bar));
    if (tau > refLast || bar > 10000) break;
    out.bars.emplace_back(bar, P(tau));
  }
  return out;
}

void plotDuet(const DuetAssessment& a, const std::filesystem::path& png, const std::string& title) {
  std::vector<double> t, lat, tt, bpm;
  for (const auto& p : a.onsets) {
    t.push_back(p.liveS);
    lat.push_back(std::clamp(p.sixteenths, -4.0, 4.0));
  }
  for (const auto& [x, y] : a.tempo) {
    tt.push_back(x);
    bpm.push_back(y);
  }
  plot::Figure fig(1400, 800, title);
  // (Each panel is filled before the next is made: panel() may move the earlier ones.)
  auto& l = fig.panel("live time (s); bar lines grey", "latency (16th notes; > 0: late)");
  for (const auto& bar : a.bars) l.vline(bar.second, plot::kLightGray);
  l.hline(0, plot::kGray).yRange(-4, 4).points(t, lat, plot::kBlue, "violin latency at each onset");
  auto& b = fig.panel("live time (s); bar lines grey", "tempo (bpm)");
  for (const auto& bar : a.bars) b.vline(bar.second, plot::kLightGray);
  b.line(tt, bpm, plot::kOrange, "the pianist's tempo");
  fig.save(png);
}

}  // namespace duet::tools
