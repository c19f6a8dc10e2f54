#pragma once
// The tracking pipeline for one live stream: features -> music gate -> online DTW -> tempo and
// confidence -> an Estimate per 20 ms frame. Pure: no threads, devices or sockets; the same
// object runs behind a device callback, a real-time file player and an offline loop, so all
// three modes produce the same estimates for the same samples (no look-ahead anywhere).
//
// This is the first real level of Arzt & Widmer's any-time tracker: one ODTW tracker started
// at the rehearsal's first sounding frame once the live input shows music. Later stages (music
// detector, rough position estimator, several trackers and a decision maker) slot in here.
#include <cstdint>
#include <memory>
#include <vector>

#include "common/bundle.hpp"
#include "common/config.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/features.hpp"
#include "tracker/odtw.hpp"

namespace tracker {

struct TrackerConfig {
  OdtwConfig odtw;
  int gateFrames = 3;               // consecutive non-silent frames that start tracking
  double tempoWindowSeconds = 3.0;  // live time used for the tempo regression
  double lostCost = 0.55;           // mean path cost above which the state is "lost"
  double mapSlopeSeconds = 1.0;     // half-span used to read the rehearsal->reference slope
};
// Reads the "tracker" section (features come from the bundle, not from here).
void readConfig(duet::config::Reader& r, TrackerConfig& c);
nlohmann::json toJson(const TrackerConfig& c);

enum class State : std::uint8_t { kWaiting, kTracking, kLost };
const char* toString(State s);

struct Estimate {
  std::uint64_t frame = 0;
  double liveS = 0;       // end of the frame's newest hop, seconds since the stream began
  double rehearsalS = 0;
  double refS = 0;
  double refBeats = 0;
  double tempoRatio = 1;  // d ref / d live
  double tempoBpm = 0;
  State state = State::kWaiting;
  double confidence = 0;
  double cost = 1;        // mean local cost on the best path
  double levelDb = -120;
};

// The piece as the tracker sees it: rehearsal features, the rehearsal->reference map and the
// reference tempo map (for beats and bpm).
struct Piece {
  duet::bundle::FeatureMatrix rehearsal;
  FeatureConfig features;
  duet::MonotoneMap rehearsalToReference;
  duet::midi::TempoMap tempo;
  static Piece load(const duet::bundle::Bundle& b);  // throws on mismatch
};

class Tracker {
 public:
  Tracker(const TrackerConfig& cfg, const Piece& piece);  // piece must outlive the tracker
  int hopSamples() const { return m_piece.features.hopSamples; }
  int sampleRate() const { return m_piece.features.sampleRate; }
  // Consumes hopSamples() samples at sampleRate(). Realtime-safe.
  const Estimate& process(const float* hop) noexcept;
  const Estimate& last() const { return m_est; }

 private:
  void updateTempo() noexcept;
  TrackerConfig m_cfg;
  const Piece& m_piece;
  FeatureExtractor m_features;
  OnlineDtw m_odtw;
  std::vector<float> m_frame;
  std::size_t m_startFrame = 0;  // first sounding rehearsal frame
  int m_loudRun = 0;
  Estimate m_est;
  // Ring of (live, rehearsal) for the tempo regression.
  std::vector<double> m_histT, m_histR;
  std::size_t m_histHead = 0, m_histCount = 0;
  double m_rehearsalTempo = 1.0;  // d rehearsal / d live
};

}  // namespace tracker
