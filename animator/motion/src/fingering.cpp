#include "animator/motion/fingering.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace animator::motion {

int positionBase(int position) {
  static const int base[] = {2, 3, 5, 7, 8};
  return base[std::clamp(position, 1, 5) - 1];
}

double stopFromBridge(int semitones) { return std::pow(2.0, -std::max(0, semitones) / 12.0); }

namespace {
// The semitones above the first finger's base each finger reaches (the second one and two, ...).
bool reaches(int finger, int offset, bool* extension) {
  *extension = false;
  switch (finger) {
    case 1: return offset == 0 || offset == -1;
    case 2: return offset == 1 || offset == 2;
    case 3: return offset == 3 || offset == 4;
    case 4: *extension = offset == 6; return offset == 5 || offset == 6;
    default: return false;
  }
}

struct Candidate {
  Stop stop;
  double cost = 0;  // the note's own cost
};

std::vector<Candidate> candidates(int key, const FingeringConfig& cfg) {
  std::vector<Candidate> out;
  const int maxPos = std::clamp(cfg.maxPosition, 1, 5);
  for (int s = 0; s < 4; ++s) {
    const int n = key - kOpenStrings[static_cast<std::size_t>(s)];
    if (n < 0) continue;
    if (n == 0) {
      for (int p = 1; p <= maxPos; ++p) out.push_back({{s, p, 0, 0, false}, cfg.openCost});
      continue;
    }
    for (int p = 1; p <= maxPos; ++p)
      for (int f = 1; f <= 4; ++f) {
        bool ext = false;
        if (!reaches(f, n - positionBase(p), &ext)) continue;
        out.push_back({{s, p, f, n, false}, cfg.positionCost * (p - 1) + (ext ? cfg.extensionCost : 0.0)});
      }
  }
  if (out.empty()) {
    // Below the G string: its open string; above the reach: the E string's fourth finger, high.
    if (key < kOpenStrings[0]) out.push_back({{0, 1, 0, 0, true}, 0});
    else out.push_back({{3, maxPos, 4, positionBase(maxPos) + 5, true}, 0});
  }
  return out;
}

double transition(const Stop& a, const Stop& b, int keyA, int keyB, const FingeringConfig& cfg) {
  double c = cfg.crossCost * std::abs(a.string - b.string);
  const int shift = std::abs(a.position - b.position);
  c += cfg.shiftCost * shift * (a.finger == 0 || b.finger == 0 ? cfg.shiftOverOpen : 1.0);
  if (a.finger > 0 && a.finger == b.finger && keyA != keyB) c += cfg.sameFingerCost;
  return c;
}
}  // namespace

std::vector<Stop> planFingering(const std::vector<int>& keys, const FingeringConfig& cfg) {
  std::vector<Stop> out(keys.size());
  if (keys.empty()) return out;
  std::vector<std::vector<Candidate>> cand(keys.size());
  std::vector<std::vector<double>> cost(keys.size());
  std::vector<std::vector<int>> back(keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) {
    cand[i] = candidates(keys[i], cfg);
    cost[i].assign(cand[i].size(), std::numeric_limits<double>::infinity());
    back[i].assign(cand[i].size(), -1);
  }
  for (std::size_t k = 0; k < cand[0].size(); ++k) cost[0][k] = cand[0][k].cost;
  for (std::size_t i = 1; i < keys.size(); ++i)
    for (std::size_t k = 0; k < cand[i].size(); ++k)
      for (std::size_t j = 0; j < cand[i - 1].size(); ++j) {
        const double c = cost[i - 1][j] + transition(cand[i - 1][j].stop, cand[i][k].stop, keys[i - 1], keys[i], cfg) + cand[i][k].cost;
        if (c < cost[i][k]) {
          cost[i][k] = c;
          back[i][k] = static_cast<int>(j);
        }
      }
  const std::size_t last = keys.size() - 1;
  int k = static_cast<int>(std::min_element(cost[last].begin(), cost[last].end()) - cost[last].begin());
  for (std::size_t i = last + 1; i-- > 0;) {
    out[i] = cand[i][static_cast<std::size_t>(k)].stop;
    k = back[i][static_cast<std::size_t>(k)];
  }
  return out;
}

}  // namespace animator::motion
