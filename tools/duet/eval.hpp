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

// When the violin's notes sounded against when the pianist's timing puts them: a note logged by
// the animator at live time t for reference time tau should have sounded at truth^-1(tau).
// Lag = t - truth^-1(tau) (> 0: late). Notes before the music or after the truth ends are not
// scored.
struct SoundedNoteRow {
  double liveS, refS;
  int key;
};
struct OnsetScore {
  std::size_t notes = 0, scored = 0;
  double medianAbsMs = 0, meanAbsMs = 0, signedMedianMs = 0, p95AbsMs = 0, within30 = 0, within50 = 0;
  std::size_t missing = 0;  // violin notes of the scored span that never sounded
  nlohmann::json toJson() const;
};
std::vector<SoundedNoteRow> readNotes(const std::filesystem::path& path);
// expectedRefs: the reference onset times of the part (to count notes that never sounded); may
// be empty.
OnsetScore scoreOnsets(const std::vector<SoundedNoteRow>& notes, const MonotoneMap& truth,
                       const std::vector<double>& expectedRefs);
void plotOnsets(const std::vector<SoundedNoteRow>& notes, const MonotoneMap& truth,
                const std::filesystem::path& png, const std::string& title);

}  // namespace duet::tools
