#pragma once
// The any-time tracker for one live stream (after Arzt & Widmer, "Towards effective 'any-time'
// music tracking", 2010): features -> music detector -> rough position estimator -> N online-DTW
// trackers -> decision maker -> tempo model -> an Estimate per 20 ms frame.
//
//  - waiting: the music detector compares the input with the rehearsal's opening; silence,
//    noise or tuning keep the state `waiting`. A confident rough-estimator match elsewhere also
//    starts tracking (the pianist began somewhere else).
//  - tracking: N trackers (default 3) follow their own hypotheses; every scan of the rough
//    estimator proposes candidates (and, while the chosen tracker is in trouble, a short scan of
//    the last second and an anchored scan of all the audio since the trouble began), and a
//    candidate far from every running tracker replaces the worst non-chosen one. The decision
//    maker picks the tracker with the lowest recent cost, switching only when another is better
//    by a margin for a while (hysteresis; each challenger counts its own hold). A wrong lock, a
//    restart or a skip is recovered when a tracker started at the right candidate wins.
//  - lost: the chosen tracker's recent cost stays above lostCost; the tempo model carries on.
//
// Pure: no threads, devices or sockets. The N trackers' steps go through an injected
// StepExecutor (sequential by default; tracker/io has a thread pool), so the same object runs
// behind a device callback, a real-time file player and an offline loop with identical results
// (no look-ahead anywhere).
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "common/bundle.hpp"
#include "common/config.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/detector.hpp"
#include "tracker/estimator.hpp"
#include "tracker/features.hpp"
#include "tracker/odtw.hpp"
#include "tracker/symbolic_config.hpp"
#include "tracker/tempo_model.hpp"
#include "tracker/violin_mask.hpp"

namespace tracker {

struct DecisionConfig {
  double switchMargin = 0.03;       // another tracker must be this much cheaper ...
  double switchHoldSeconds = 0.5;   // ... for this long before the decision switches
  double minAgeSeconds = 0.5;       // a new tracker runs this long before it can be chosen
  // A young tracker also yields its slot to an anchored-scan candidate that costs less than this
  // share of the candidate it started at. The absolute switchMargin misses a clearly better one
  // where both are cheap: a synthetic skip's right candidate at 0.002 waited 1 s behind a young
  // tracker started at 0.023 (tracker/README.md, twenty-seventh session). On the benchmark's
  // 134 cases it changes no figure. 0: off.
  double yieldStartShare = 0.25;
  double spawnCost = 0.45;          // candidates costlier than this start no tracker
  double startCost = 0.25;          // while waiting, a candidate this good starts tracking
  double spawnPenalty = 0.05;       // a new tracker's recent cost starts at candidate + this
  double mergeSeconds = 0.5;        // two trackers this close: the costlier one stops
  // A tracker started at an anchored-scan candidate (TrackerConfig::anchoredScan) may begin its
  // path this far either side of it: a short match's end and its extrapolation over the scan
  // (at the match's own, uncertain tempo) are off by a few tenths, and a path begun ahead of the
  // music can only wait for it (OnlineDtw::start). For every candidate it cost ASAP 0.5 points.
  double startSpreadSeconds = 0.3;
  // The chosen tracker is only replaced while it does worse than the normal level of this
  // performance: recent cost > troubleRatio * reference + troubleOffset, where the reference is
  // a slow average (referenceSeconds) of the chosen tracker's cost while it was not in trouble.
  double troubleRatio = 1.25;
  double troubleOffset = 0.02;
  double referenceSeconds = 30.0;
  // ... or when another tracker is cheaper by clearMargin for the hold: the reference is learnt
  // from the chosen tracker itself, so a wrong lock from the start is its own "normal" and is
  // never in trouble.
  double clearMargin = 0.08;
  // A switch to a tracker more than jumpSeconds away (the pianist restarted or skipped, or a
  // repeated passage looks alike) needs stronger evidence: jumpMargin for jumpHoldSeconds.
  double jumpSeconds = 3.0;
  double jumpMargin = 0.08;
  double jumpMarginPerSecond = 0.002;  // farther jumps are less likely: the margin grows ...
  double jumpMarginMax = 0.2;          // ... up to this
  double jumpHoldSeconds = 1.0;
  double jumpHoldPerSecond = 0.02;  // ... plus this per second of distance (a look-alike passage
  double jumpHoldMax = 3.0;         // far away must win for longer), up to this in all
  // A lock may earn the growth with distance: until the chosen tracker has been out of trouble
  // for this long since it was chosen, a far switch needs only jumpMargin for jumpHoldSeconds.
  // Off by default (0: the growth applies at once): 10 s left a quiet opening matched to the
  // quiet end of Chopin's Berceuse 10 s sooner, but let the generated gen2 piece's accelerando
  // jump between look-alike chords (537 ms -> 8-9 s mean; tracker/README.md).
  double protectAfterSeconds = 0.0;
  // The pianist starts at the beginning unless the music says otherwise: while waiting, a rough
  // estimate that would start tracking more than this past the rehearsal's opening (the music
  // detector's template) is taken only if it beats the best match within that opening by
  // jumpMargin; otherwise tracking starts at the opening, and a second tracker at the far
  // estimate lets the decision maker switch later by the jump rules. (A quiet opening matched
  // the quiet end of Chopin's Berceuse better than its own opening: 26 s mean.) 0: no prior.
  double startPriorSeconds = 8.0;
  // Deep trouble: while the chosen tracker's recent cost is above deepTroubleRatio times the
  // performance's reference level, it has evidently lost the music (a restart or a skip a
  // moment ago); a far challenger cheaper by twice jumpMargin then needs no more than a near
  // one (no growth with distance, switchHoldSeconds halved). 0: off.
  double deepTroubleRatio = 0.0;
  // Same-frames evidence (a restart or a skip): a challenger whose mean local cost over the same
  // live frames as the chosen tracker's (the younger one's whole life, at least half of
  // minAgeSeconds) is lower by directMargin switches as a near one would, whatever the distance,
  // while the chosen tracker is in trouble. The recent costs are slow averages (recentSeconds):
  // after a restart the lost tracker's still remembers the music before it. The challenger must
  // also look like this performance (its mean at most directMaxRatio times the reference level),
  // have moved on at half the tempo or more, over live audio clearly above the silence level for
  // 90% of its life (a pp passage under the silence level matches the rehearsal's final
  // silence), and have been named by a rough-estimator scan since it started. Not in the first
  // directAfterSeconds of tracking: the rule is for a lock that lost the music, not for a start
  // between look-alikes (the start prior's second tracker). 0: off.
  double directMargin = 0.1;
  double directMaxRatio = 2.0;
  double directAfterSeconds = 4.0;
  // Any far switch needs a challenger that moved on at half the tempo or more over its life: one
  // that sat still on a held chord or a rest while the music went on proves little.
  bool farNeedsMotion = true;
  // While the chosen tracker is in trouble, a far challenger that moves on at this performance's
  // normal cost (not in trouble by the same rule) and is cheaper by jumpMargin needs no margin's
  // growth with distance (the jump hold still applies).
  bool healthyChallenger = true;
};

struct TrackerConfig {
  int trackers = 3;
  OdtwConfig odtw;
  DetectorConfig detector;
  EstimatorConfig estimator;
  // A second rough estimator over a short window, scanning more often: after a restart or a skip
  // the long window still holds the music before it for seconds, the short one is all new music
  // within a second. Its candidates start trackers only while the chosen tracker is in trouble
  // (in normal tracking a second of chroma is too little to tell look-alikes apart), and its
  // best candidate counts as a scan's confirmation (DecisionConfig::directMargin).
  bool shortScan = true;
  EstimatorConfig shortEstimator{
      .windowSeconds = 1.0, .intervalSeconds = 0.25, .poolFrames = 5, .candidates = 2, .separationSeconds = 3.0};
  // While the chosen tracker is in trouble, a third estimator matches all the live audio since
  // the trouble began: from the anchor, once that is anchorMinSeconds long, up to its window.
  // The anchor is the end of the chosen tracker's last 0.2 s at the performance's normal cost,
  // or the first sounding frame after a later pause of 0.1 s or more. After a restart or a skip
  // that is new music only; the short scan's fixed second straddles the jump for as long as a
  // second, and is too short to tell look-alikes apart for longer. Its candidates are taken as
  // the short scan's are, and may also replace a young tracker that has failed (see
  // considerCandidates) and start with DecisionConfig::startSpreadSeconds.
  bool anchoredScan = true;
  EstimatorConfig anchoredEstimator{
      .windowSeconds = 4.0, .intervalSeconds = 0.25, .poolFrames = 5, .candidates = 2, .separationSeconds = 3.0};
  double anchorMinSeconds = 0.6;
  DecisionConfig decision;
  TempoModelConfig tempo;
  double lostCost = 0.55;           // recent cost above which the state is "lost"
  double lostHoldSeconds = 1.0;
  double mapSlopeSeconds = 1.0;     // half-span used to read the rehearsal->reference slope
  // A frame is stamped at its window's end, but what it holds is centred half a window earlier,
  // on the live side as in the rehearsal. Matched content is at one place, so where the live
  // plays at tempo s (rehearsal seconds per live second) the frame found is (1 - s) x that delay
  // off: ahead when the live is slower. This share of the half window is carried forward at the
  // tempo with the front end's own delay. 0: none (before the twenty-fourth session).
  double windowDelayShare = 1.0;
  // The live onset memory decays in rehearsal time (FeatureExtractor::setTempo) once the tempo
  // model has run this long since its last reset or jump and the chosen tracker is not in
  // trouble; 0: never. 2 s by measurement (twenty-fifth session; 5 s before): a take begun at
  // 0.64x ran 50 ms ahead of the music for its first 4-8 s.
  double tempoScaledOnsetsAfter = 2.0;
  ViolinMaskConfig violin;  // the violin part's bins masked out (its sound leaks into the microphone)
  // When the bundle has the rehearsal's features with the violin mixed in (`duet prepare`), every
  // cell costs the cheaper of the two: a microphone that hears the violin matches the one, a
  // microphone that does not, the other.
  bool violinReference = true;
  // ... the reference with the violin costs this much more, so that it takes a cell only where
  // it clearly explains the microphone better.
  double violinReferencePenalty = 0.03;
  // An operator's cue (Tracker::cue) starts the chosen tracker at the cued place with this much
  // spread ahead of it: "bar 57" is where the pianist began, who may be a beat into it by the
  // time the cue arrives.
  double cueSpreadSeconds = 1.0;
  // The symbolic tracker's (MIDI input: duet-tracker --midi-in / --midi-file).
  SymbolicConfig symbolic;
};
// Reads the "tracker" section (features come from the bundle, not from here).
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, TrackerConfig& c);
void readConfig(duet::config::Reader& r, TrackerConfig& c);
nlohmann::json toJson(const EstimatorConfig& c);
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
  double cost = 1;        // the chosen tracker's recent cost
  double levelDb = -120;
  int chosen = -1;        // index of the chosen tracker
};

// The piece as the tracker sees it: rehearsal features, the rehearsal->reference map and the
// reference tempo map (for beats and bpm).
struct Piece {
  duet::bundle::FeatureMatrix rehearsal;
  FeatureConfig features;
  duet::MonotoneMap rehearsalToReference;
  duet::midi::TempoMap tempo;
  std::vector<duet::midi::Note> violin;  // the violin part, reference seconds (empty: none)
  std::vector<duet::midi::Note> piano;   // the piano part, reference seconds
  // The rehearsal's features with the violin part mixed in at its timing (rows 0: none).
  duet::bundle::FeatureMatrix withViolin;
  static Piece load(const duet::bundle::Bundle& b);  // throws on mismatch
};

// Runs n independent tasks; returns when all are done. run() must be realtime-safe in the
// implementation used behind a device.
class StepExecutor {
 public:
  virtual ~StepExecutor() = default;
  virtual void run(int n, void (*task)(void* ctx, int i), void* ctx) noexcept = 0;
};
class SequentialExecutor final : public StepExecutor {
 public:
  void run(int n, void (*task)(void*, int), void* ctx) noexcept override {
    for (int i = 0; i < n; ++i) task(ctx, i);
  }
};

class Tracker {
 public:
  Tracker(const TrackerConfig& cfg, const Piece& piece, StepExecutor* executor = nullptr);
  int hopSamples() const { return m_piece.features.hopSamples; }
  int sampleRate() const { return m_piece.features.sampleRate; }
  // Consumes hopSamples() samples at sampleRate(). Realtime-safe.
  const Estimate& process(const float* hop) noexcept;
  const Estimate& last() const { return m_est; }
  // An operator's cue: the pianist is at reference seconds `refS` now (a restart at a bar, a cut
  // taken). At the next frame the chosen tracker starts there (TrackerConfig::cueSpreadSeconds
  // ahead of it open), the tempo model with it, and the state is tracking. False (and nothing
  // changes) when refS is not within the piece. Realtime-safe.
  bool cue(double refS) noexcept;
  std::uint64_t cues() const { return m_cues; }
  int trackerCount() const { return static_cast<int>(m_odtw.size()); }
  const OnlineDtw& odtw(int i) const { return *m_odtw[static_cast<std::size_t>(i)]; }
  const float* lastFeatures() const { return m_frame.data(); }  // the last live frame's vector
  double lastOnsetWeight() const { return m_model.lastWeight(); }  // the tempo model's weight of the last frame
  const FeatureExtractor& features() const { return m_features; }  // delayFrames(): how late frames come
  const MusicDetector& detector() const { return m_detector; }
  const RoughEstimator& estimator() const { return m_estimator; }
  const RoughEstimator& shortEstimator() const { return m_shortEstimator; }
  const RoughEstimator& anchoredEstimator() const { return m_anchoredEstimator; }
  // The live frame the anchored scan matches from (TrackerConfig::anchoredScan); -1: none.
  long anchorFrame() const { return m_anchored ? static_cast<long>(m_anchor) : -1L; }

 private:
  static void stepTask(void* self, int i);
  static void costTask(void* self, int i);
  void computeCosts() noexcept;  // this frame's local costs over the trackers' windows
  // candidateCost: the estimator's cost of the candidate it starts at (-1: not a candidate).
  void startTracker(int slot, double frame, double priorCost, double candidateCost = -1.0, std::size_t spread = 0) noexcept;
  // Starts trackers at candidates no running tracker covers, in a free slot or in place of the
  // costliest tracker that is not chosen, nor young, nor (keepBetter: the short scan's candidates,
  // less certain) doing better than the chosen one over the same frames. With preempt (the
  // anchored scan's) a young tracker that has failed is not spared, a candidate is covered only
  // within the merge distance, and the new tracker starts with the spread.
  void considerCandidates(const std::vector<Candidate>& candidates, bool keepBetter, bool preempt = false) noexcept;
  // Counts toward m_confirmed: the trackers within radiusFrames of the scan's best candidate.
  void confirm(const std::vector<Candidate>& candidates, double radiusFrames) noexcept;
  bool inTrouble() const noexcept;  // the chosen tracker does worse than this performance's normal
  void decide() noexcept;
  double onsetStrength() noexcept;  // this frame's weight for the tempo model (updates m_onsetWeight)
  double chosenCost() const noexcept;  // the chosen tracker's recent cost, 2 if none runs
  TrackerConfig m_cfg;
  const Piece& m_piece;
  SequentialExecutor m_sequential;
  StepExecutor* m_exec;
  FeatureExtractor m_features;
  double m_windowDelayFrames = 0;  // windowDelayShare x half the analysis window, in frames
  std::vector<float> m_frame;
  std::size_t m_startFrame = 0;  // first sounding rehearsal frame
  ViolinMask m_mask;
  std::vector<float> m_masked;  // the rehearsal's features with the violin masked out (empty: none)
  const float* m_ref;           // what the trackers, the estimator and the model compare with
  MusicDetector m_detector;     // compares with the unmasked rehearsal: the violin waits too
  RoughEstimator m_estimator;
  RoughEstimator m_shortEstimator;  // scans only with TrackerConfig::shortScan
  RoughEstimator m_anchoredEstimator;  // scans only while in trouble (TrackerConfig::anchoredScan)
  // The anchored scan: the chosen tracker's local cost per live frame over its window (a ring),
  // the anchor, and when the last trouble ended.
  void updateAnchor() noexcept;
  std::vector<float> m_localRing;
  std::uint64_t m_anchor = 0, m_troubleEnded = 0;
  std::uint64_t m_gapEnd = 0;  // the first sounding live frame after the last pause
  std::size_t m_silentRun = 0, m_gapFrames = 1;
  bool m_anchored = false, m_wasInTrouble = false;
  std::vector<std::unique_ptr<OnlineDtw>> m_odtw;
  std::vector<std::uint64_t> m_startedAt;  // live frame a tracker started
  // Same-frames evidence: each tracker's local costs summed since it started, and at each
  // start the others' sums (row = the tracker started, column = the other).
  std::vector<double> m_sum, m_sumAtStart;
  std::vector<std::size_t> m_startPos;  // rehearsal frame a tracker started at
  std::vector<double> m_startCost;      // ... and its candidate's cost (-1: not a candidate)
  // Live frames clearly above the silence level (10 dB), counted, and the count at each start:
  // evidence from quiet frames is weak (a pp passage under the silence level matches the
  // rehearsal's final silence).
  std::uint64_t m_sounding = 0;
  std::uint64_t m_trackingSince = 0;  // live frame tracking began
  // Scans since a tracker started whose best candidate was where it is (within mergeSeconds).
  std::vector<int> m_confirmed;
  std::vector<std::uint64_t> m_soundingAtStart;
  // The mean local costs of trackers a and b over the same live frames (the younger one's life);
  // returns how many frames that is.
  std::size_t sameFrames(int a, int b, double& meanA, double& meanB) const noexcept;
  // Tracker i moved at least half the tempo over its life (and, if `sounding`, the live audio
  // was clearly above silence for 90% of it).
  bool moving(int i, bool sounding) const noexcept;
  // The trackers' local costs come from Q15 copies of m_ref and of the live frame (duet::quantCosts:
  // half the memory traffic, exact integer sums).
  int m_stride = 0;
  std::vector<std::int16_t> m_refQ, m_frameQ;
  std::vector<std::int16_t> m_violinQ;     // Piece::withViolin quantised (empty: not used)
  std::vector<std::uint8_t> m_violinAt;    // per row: the two references differ there (+ a final 0)
  std::vector<float> m_costs;              // this frame's local cost per rehearsal frame (where needed)
  std::vector<std::pair<std::size_t, std::size_t>> m_windows;     // the trackers' windows, merged
  std::vector<std::pair<std::size_t, std::size_t>> m_costChunks;  // [lo, hi) pieces for the executor
  TempoModel m_model;
  OnsetWeight m_onsetWeight;
  BackwardGuard m_backward;
  std::vector<float> m_refOnset;  // the reference's own onset weight near each row (referenceOnsetFloor)
  std::vector<std::uint8_t> m_refSilent;  // per row: the reference is silent there (TempoModelConfig::coastInRests)
  std::vector<float> m_refBackground;  // the reference's own onset background per row (onsetReferenceBackground)
  int m_chosen = -1;
  double m_reference = -1, m_referenceAlpha = 0;
  std::vector<std::size_t> m_challengeFrames;  // per tracker: frames it has beaten the chosen one (decide())
  std::size_t m_lostFrames = 0;
  std::size_t m_creditFrames = 0;  // frames the chosen tracker was out of trouble since it was chosen
  std::size_t m_holdFrames, m_jumpHoldFrames, m_jumpFrames, m_minAgeFrames, m_lostHoldFrames, m_mergeFrames, m_sepFrames;
  std::size_t m_spreadFrames = 0;
  // The short scan's best candidate confirms a tracker within half its separation: over a second
  // of a held chord its end is uncertain by about that much.
  double m_shortConfirmFrames = 0;
  std::vector<std::uint64_t> m_soundingRing;  // m_sounding over the short scan's window, one per frame
  Estimate m_est;
  double m_cueFrame = -1;  // a cue to apply at the next frame (rehearsal frame), -1: none
  std::uint64_t m_cues = 0;
  void applyCue() noexcept;
};

}  // namespace tracker
