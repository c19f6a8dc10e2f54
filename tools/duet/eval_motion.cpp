#include "duet/eval_motion.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

#include "common/error.hpp"
#include "plot/plot.hpp"

namespace duet::tools {
using animator::motion::kJointCount;
using animator::motion::kRWrist;
using animator::motion::PoseSequence;

std::vector<int> attackFrames(const std::vector<double>& s) {
  std::vector<int> out;
  int direction = 0;  // sign of the last non-zero difference
  for (std::size_t i = 1; i < s.size(); ++i) {
    const double d = s[i] - s[i - 1];
    const int sign = d > 0 ? 1 : d < 0 ? -1 : 0;
    if (sign == 0) continue;
    // The turn is at the frame where the old direction ended.
    if (direction != 0 && sign != direction) out.push_back(static_cast<int>(i - 1));
    direction = sign;
  }
  return out;
}

AttackScore scoreAttacks(const std::vector<int>& truth, const std::vector<int>& predicted, int delta) {
  AttackScore a;
  a.truth = truth.size();
  a.predicted = predicted.size();
  if (truth.empty() && predicted.empty()) {
    a.precision = a.recall = a.f1 = 1;
    return a;
  }
  // Both sorted: walk them together; each true attack takes the earliest unused prediction
  // within its window.
  std::size_t p = 0;
  for (int t : truth) {
    while (p < predicted.size() && predicted[p] < t - delta) ++p;
    if (p < predicted.size() && predicted[p] <= t + delta) {
      ++a.hits;
      ++p;
    }
  }
  a.precision = predicted.empty() ? 0 : double(a.hits) / double(predicted.size());
  a.recall = truth.empty() ? 0 : double(a.hits) / double(truth.size());
  a.f1 = a.precision + a.recall > 0 ? 2 * a.precision * a.recall / (a.precision + a.recall) : 0;
  return a;
}

namespace {
std::vector<double> wristAxis(const std::vector<animator::motion::PoseFrame>& frames, int axis) {
  std::vector<double> v;
  v.reserve(frames.size());
  for (const auto& f : frames) v.push_back(f[kRWrist][axis]);
  return v;
}
// The prediction at the truth's frame times.
std::vector<animator::motion::PoseFrame> resampled(const PoseSequence& pred, const PoseSequence& truth) {
  std::vector<animator::motion::PoseFrame> out;
  out.reserve(truth.size());
  for (double t : truth.times) out.push_back(pred.at(t));
  return out;
}
nlohmann::json axesJson(const std::array<AttackScore, 3>& a) {
  return {{"x", a[0].f1}, {"y", a[1].f1}, {"z", a[2].f1}, {"avg", (a[0].f1 + a[1].f1 + a[2].f1) / 3}};
}
}  // namespace

MotionScore scoreMotion(const PoseSequence& predicted, const PoseSequence& truth, int delta,
                        const std::vector<double>& beatsS) {
  if (truth.size() < 3) throw Error("eval motion: the truth has " + std::to_string(truth.size()) + " frames (need 3 or more)");
  if (predicted.size() < 1) throw Error("eval motion: the prediction has no frames");
  if (delta < 0) throw Error("eval motion: delta must be >= 0 frames");
  MotionScore m;
  m.frames = truth.size();
  m.delta = delta;
  const auto pred = resampled(predicted, truth);
  double sum = 0;
  for (std::size_t i = 0; i < truth.size(); ++i)
    for (int j = 0; j < kJointCount; ++j) sum += (pred[i][j] - truth.frames[i][j]).cwiseAbs().sum();
  m.l1 = sum / double(truth.size() * kJointCount * 3);
  // Beats as frames of the truth (nearest frame time).
  std::vector<int> beatFrames;
  for (double b : beatsS) {
    if (b < truth.times.front() || b > truth.times.back()) continue;
    const auto it = std::lower_bound(truth.times.begin(), truth.times.end(), b);
    auto idx = static_cast<int>(it - truth.times.begin());
    if (idx > 0 && (it == truth.times.end() || b - truth.times[idx - 1] < *it - b)) --idx;
    if (beatFrames.empty() || beatFrames.back() != idx) beatFrames.push_back(idx);
  }
  m.haveBaseline = !beatsS.empty();
  for (int axis = 0; axis < 3; ++axis) {
    const auto trueAttacks = attackFrames(wristAxis(truth.frames, axis));
    m.axes[axis] = scoreAttacks(trueAttacks, attackFrames(wristAxis(pred, axis)), delta);
    if (m.haveBaseline) m.baseline[axis] = scoreAttacks(trueAttacks, beatFrames, delta);
  }
  return m;
}

nlohmann::json MotionScore::toJson() const {
  nlohmann::json j = {{"l1", l1}, {"delta_frames", delta}, {"f1", axesJson(axes)}};
  j["baseline_f1"] = haveBaseline ? axesJson(baseline) : nlohmann::json(nullptr);
  j["frames"] = frames;
  j["attacks"] = {{"truth", {axes[0].truth, axes[1].truth, axes[2].truth}},
                  {"predicted", {axes[0].predicted, axes[1].predicted, axes[2].predicted}}};
  return j;
}

void plotMotion(const PoseSequence& predicted, const PoseSequence& truth, int delta, const std::filesystem::path& png,
                const std::string& title) {
  const auto pred = resampled(predicted, truth);
  plot::Figure fig(1400, 900, title + " (delta " + std::to_string(delta) + " frames)");
  const char* names[3] = {"right wrist x (m)", "right wrist y (m)", "right wrist z (m)"};
  for (int axis = 0; axis < 3; ++axis) {
    const auto tv = wristAxis(truth.frames, axis), pv = wristAxis(pred, axis);
    auto& p = fig.panel("reference time (s)", names[axis]);
    p.line(truth.times, tv, plot::kBlue, "truth").line(truth.times, pv, plot::kOrange, "prediction");
    std::vector<double> tx, ty, px, py;
    for (int f : attackFrames(tv)) {
      tx.push_back(truth.times[static_cast<std::size_t>(f)]);
      ty.push_back(tv[static_cast<std::size_t>(f)]);
    }
    for (int f : attackFrames(pv)) {
      px.push_back(truth.times[static_cast<std::size_t>(f)]);
      py.push_back(pv[static_cast<std::size_t>(f)]);
    }
    p.points(tx, ty, plot::kBlue, "true attacks").points(px, py, plot::kRed, "predicted attacks");
  }
  fig.save(png);
}

std::vector<double> readBeats(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open the beats file");
  std::vector<double> beats;
  std::string line;
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    if (line.empty() || line[0] == '#') continue;
    const std::string field = line.substr(0, line.find(','));
    try {
      std::size_t used = 0;
      const double v = std::stod(field, &used);
      if (!std::isfinite(v)) throw std::invalid_argument(field);
      if (!beats.empty() && v < beats.back())
        throw Error(path.string() + ":" + std::to_string(lineNo) + ": beats must not go back in time");
      beats.push_back(v);
    } catch (const std::invalid_argument&) {
      if (lineNo == 1) continue;  // a header
      throw Error(path.string() + ":" + std::to_string(lineNo) + ": not a time in seconds: '" + line + "'");
    } catch (const std::out_of_range&) {
      throw Error(path.string() + ":" + std::to_string(lineNo) + ": not a time in seconds: '" + line + "'");
    }
  }
  if (beats.empty()) throw Error(path.string() + ": no beats");
  return beats;
}

}  // namespace duet::tools
