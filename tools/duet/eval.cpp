#include "duet/eval.hpp"

#include <algorithm>
#include <cmath>

#include "common/csv.hpp"
#include "common/error.hpp"
#include "plot/plot.hpp"

namespace duet::tools {
nlohmann::json TrackingScore::toJson() const {
  return {{"frames", frames},        {"scored", scored},          {"mean_ms", meanMs},
          {"median_ms", medianMs},   {"p95_ms", p95Ms},           {"within_50ms_pct", 100 * within50},
          {"within_100ms_pct", 100 * within100}, {"lock_on_s", lockOnS}};
}

TrackingScore scoreTracking(const std::vector<TrackedFrame>& frames, const MonotoneMap& truth) {
  TrackingScore s;
  s.frames = frames.size();
  std::vector<double> errs;
  std::vector<std::pair<double, double>> timeline;  // (live, error)
  const double endRef = truth.ys().empty() ? 0 : truth.ys().back();
  const double startLive = truth.inverse(1e-3);  // the music starts after any lead-in
  for (const auto& f : frames) {
    const double trueRef = truth(f.liveS);
    if (f.liveS < startLive || trueRef >= endRef - 0.5) continue;
    const double e = f.waiting ? 1e9 : std::abs(truth.inverse(f.refS) - f.liveS) * 1000.0;
    timeline.emplace_back(f.liveS, e);
    if (!f.waiting) errs.push_back(e);
  }
  s.scored = errs.size();
  if (errs.empty()) return s;
  double lock = -1;
  for (auto it = timeline.rbegin(); it != timeline.rend(); ++it) {
    if (it->second > 100) break;
    lock = it->first;
  }
  s.lockOnS = lock;
  std::sort(errs.begin(), errs.end());
  for (double e : errs) s.meanMs += e;
  s.meanMs /= errs.size();
  s.medianMs = errs[errs.size() / 2];
  s.p95Ms = errs[std::min(errs.size() - 1, static_cast<std::size_t>(0.95 * errs.size()))];
  s.within50 = double(std::count_if(errs.begin(), errs.end(), [](double e) { return e <= 50; })) / errs.size();
  s.within100 = double(std::count_if(errs.begin(), errs.end(), [](double e) { return e <= 100; })) / errs.size();
  return s;
}

std::vector<TrackedFrame> readTrace(const std::filesystem::path& path) {
  const auto t = csv::Table::read(path, "trace");
  const char* hint = "make it with duet-tracker --trace";
  const auto cl = t.column("live_s", hint), cr = t.column("reference_s", hint), cs = t.column("state", hint);
  std::vector<TrackedFrame> out;
  for (std::size_t r = 0; r < t.rows(); ++r) out.push_back({t.number(r, cl), t.number(r, cr), t.cell(r, cs) == "waiting"});
  return out;
}

MonotoneMap readTruth(const std::filesystem::path& path) {
  const auto t = csv::Table::read(path, "truth");
  const auto cl = t.column("live_s"), cr = t.column("reference_s");
  std::vector<std::pair<double, double>> pts;
  for (std::size_t r = 0; r < t.rows(); ++r) pts.emplace_back(t.number(r, cl), t.number(r, cr));
  if (pts.size() < 2) throw Error(path.string() + ": truth has fewer than two rows");
  return MonotoneMap(std::move(pts));
}

void plotTracking(const std::vector<TrackedFrame>& frames, const MonotoneMap& truth,
                  const std::filesystem::path& png, const std::string& title) {
  std::vector<double> t, est, tru, et, err;
  const double endRef = truth.ys().back();
  for (const auto& f : frames) {
    t.push_back(f.liveS);
    est.push_back(f.waiting ? std::nan("") : f.refS);
    tru.push_back(truth(f.liveS));
    if (!f.waiting && truth(f.liveS) < endRef - 0.5) {
      et.push_back(f.liveS);
      err.push_back((f.liveS - truth.inverse(f.refS)) * 1000.0);  // > 0: the estimate lags
    }
  }
  plot::Figure fig(1200, 800, title);
  fig.panel("live time (s)", "reference (s)")
      .line(t, tru, {170, 210, 170}, "truth", 7.0)  // wide and pale: visible under the estimate
      .line(t, est, plot::kBlue, "tracker", 1.4);
  auto& e = fig.panel("live time (s)", "lag of the estimate (ms; > 0: behind the pianist)");
  e.hline(100, plot::kLightGray).hline(-100, plot::kLightGray).hline(0, plot::kGray);
  e.yRange(-500, 500).points(et, err, plot::kOrange, "position error of each frame (±100 ms in grey)", 2.5);
  fig.save(png);
}

nlohmann::json OnsetScore::toJson() const {
  return {{"notes", notes},
          {"scored", scored},
          {"missing", missing},
          {"median_abs_ms", medianAbsMs},
          {"mean_abs_ms", meanAbsMs},
          {"signed_median_ms", signedMedianMs},
          {"p95_abs_ms", p95AbsMs},
          {"within_30ms_pct", 100 * within30},
          {"within_50ms_pct", 100 * within50}};
}

std::vector<SoundedNoteRow> readNotes(const std::filesystem::path& path) {
  const auto t = csv::Table::read(path, "note log");
  const char* hint = "make it with duet-animator --notes";
  const auto cl = t.column("live_s", hint), cr = t.column("ref_s", hint), ck = t.column("key", hint);
  std::vector<SoundedNoteRow> out;
  for (std::size_t r = 0; r < t.rows(); ++r) {
    const long key = t.integer(r, ck);
    if (key < 0 || key > 127) throw Error(t.where(r) + ": key " + std::to_string(key) + " is not a MIDI key (0-127)");
    out.push_back({t.number(r, cl), t.number(r, cr), static_cast<int>(key)});
  }
  return out;
}

namespace {
double lagMs(const SoundedNoteRow& n, const MonotoneMap& truth) { return (n.liveS - truth.inverse(n.refS)) * 1000.0; }
bool scoredRef(double ref, const MonotoneMap& truth) { return ref > 1e-3 && ref < truth.ys().back() - 1e-3; }
}  // namespace

OnsetScore scoreOnsets(const std::vector<SoundedNoteRow>& notes, const MonotoneMap& truth,
                       const std::vector<double>& expectedRefs) {
  OnsetScore s;
  s.notes = notes.size();
  std::vector<double> lags;
  for (const auto& n : notes)
    if (scoredRef(n.refS, truth)) lags.push_back(lagMs(n, truth));
  s.scored = lags.size();
  std::vector<double> sounded;
  for (const auto& n : notes) sounded.push_back(n.refS);
  std::sort(sounded.begin(), sounded.end());
  for (double r : expectedRefs) {
    if (!scoredRef(r, truth)) continue;
    const auto it = std::lower_bound(sounded.begin(), sounded.end(), r - 1e-4);
    if (it == sounded.end() || *it > r + 1e-4) ++s.missing;
  }
  if (lags.empty()) return s;
  std::vector<double> abs;
  for (double l : lags) abs.push_back(std::abs(l));
  std::sort(abs.begin(), abs.end());
  std::vector<double> sorted = lags;
  std::sort(sorted.begin(), sorted.end());
  for (double a : abs) s.meanAbsMs += a;
  s.meanAbsMs /= abs.size();
  s.medianAbsMs = abs[abs.size() / 2];
  s.signedMedianMs = sorted[sorted.size() / 2];
  s.p95AbsMs = abs[std::min(abs.size() - 1, static_cast<std::size_t>(0.95 * abs.size()))];
  s.within30 = double(std::count_if(abs.begin(), abs.end(), [](double a) { return a <= 30; })) / abs.size();
  s.within50 = double(std::count_if(abs.begin(), abs.end(), [](double a) { return a <= 50; })) / abs.size();
  return s;
}

void plotOnsets(const std::vector<SoundedNoteRow>& notes, const MonotoneMap& truth, const std::filesystem::path& png,
                const std::string& title) {
  std::vector<double> t, lag;
  for (const auto& n : notes)
    if (scoredRef(n.refS, truth)) {
      t.push_back(n.liveS);
      lag.push_back(std::clamp(lagMs(n, truth), -200.0, 200.0));
    }
  plot::Figure fig(1200, 500, title);
  auto& p = fig.panel("live time (s)", "violin onset lag (ms; > 0: late)");
  p.hline(50, plot::kLightGray).hline(-50, plot::kLightGray).hline(0, plot::kGray);
  p.yRange(-200, 200).points(t, lag, plot::kBlue, "onset lag of each violin note (±50 ms in grey)");
  fig.save(png);
}

}  // namespace duet::tools
