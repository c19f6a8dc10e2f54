#pragma once
// Tracking accuracy against a known truth (a render's live_s -> reference_s map), in
// milliseconds of live time: for an estimate tau at live time t, the error is
// |truth^-1(tau) - t|, i.e. how early or late the reported place was played. Frames in the
// waiting state, before the music or in the last 0.5 s are not scored.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "common/monotone_map.hpp"

namespace duet::tools {

struct TrackedFrame {
  double liveS, refS;
  bool waiting;
};

struct TrackingScore {
  std::size_t frames = 0, scored = 0;
  double meanMs = 0, medianMs = 0, p95Ms = 0, within50 = 0, within100 = 0;
  double lockOnS = -1;  // live time from which every later error is below 100 ms (-1: never)
  nlohmann::json toJson() const;
};

TrackingScore scoreTracking(const std::vector<TrackedFrame>& frames, const MonotoneMap& truth);
std::vector<TrackedFrame> readTrace(const std::filesystem::path& path);
MonotoneMap readTruth(const std::filesystem::path& path);
// PNG: the estimated and true reference position over live time, and the signed error.
void plotTracking(const std::vector<TrackedFrame>& frames, const MonotoneMap& truth,
                  const std::filesystem::path& png, const std::string& title);

}  // namespace duet::tools
