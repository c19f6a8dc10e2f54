#include "duet/eval.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "common/error.hpp"
#include "plot/plot.hpp"

namespace duet::tools {
namespace {
std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}
int column(const std::vector<std::string>& header, const std::string& name, const std::filesystem::path& p) {
  const auto it = std::find(header.begin(), header.end(), name);
  if (it == header.end()) throw Error(p.string() + ": no column '" + name + "'");
  return static_cast<int>(it - header.begin());
}
}  // namespace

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
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open trace");
  std::string line;
  std::getline(in, line);
  const auto header = splitCsv(line);
  const int cl = column(header, "live_s", path), cr = column(header, "reference_s", path),
            cs = column(header, "state", path);
  std::vector<TrackedFrame> out;
  while (std::getline(in, line)) {
    const auto f = splitCsv(line);
    if (f.size() < header.size()) continue;
    out.push_back({std::stod(f[cl]), std::stod(f[cr]), f[cs] == "waiting"});
  }
  return out;
}

MonotoneMap readTruth(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open truth");
  std::string line;
  std::getline(in, line);
  const auto header = splitCsv(line);
  const int cl = column(header, "live_s", path), cr = column(header, "reference_s", path);
  std::vector<std::pair<double, double>> pts;
  while (std::getline(in, line)) {
    const auto f = splitCsv(line);
    if (f.size() < header.size()) continue;
    pts.emplace_back(std::stod(f[cl]), std::stod(f[cr]));
  }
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
      .line(t, tru, plot::kGray, "truth")
      .line(t, est, plot::kBlue, "tracker");
  auto& e = fig.panel("live time (s)", "lag (ms)");
  e.hline(100, plot::kLightGray).hline(-100, plot::kLightGray).hline(0, plot::kGray);
  e.yRange(-500, 500).points(et, err, plot::kOrange, "estimate lag, ms (clipped at 500)");
  fig.save(png);
}

}  // namespace duet::tools
