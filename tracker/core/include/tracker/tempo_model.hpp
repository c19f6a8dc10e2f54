#pragma once
// Position and tempo model on top of the chosen online-DTW tracker (after Arzt & Widmer 2010,
// "Simple tempo models for real-time music tracking"). The DTW position is exact at onsets and
// uninformative in between (a held chord or a rest matches many rehearsal frames equally well),
// so the reported position runs at the estimated tempo and is pulled toward the DTW position in
// proportion to how much onset energy the live frame carries. The tempo is a weighted regression
// of DTW positions on live time over `tempoWindowSeconds`, the weights being the same onset
// strengths. A persistent large disagreement (the tracker jumped: the pianist restarted or
// skipped) makes the model jump too.
//
// Example: tempo 1.0, a held chord for 2 s: the DTW position stays at the chord's onset, the
// model advances 100 frames; at the next onset the DTW and the model agree again.
#include <cstddef>
#include <vector>

#include "common/config.hpp"

namespace tracker {

struct TempoModelConfig {
  double gain = 0.35;               // share of the disagreement corrected on a frame with a clear onset
  double baseWeight = 0.03;         // weight of a frame without any onset
  // The pull counts an onset's news, not its memory: a frame pulls with max(0, w - newsShare x
  // the last frame's w), so the frames after an onset (the onset memory, a hall's tail) do not
  // pull again toward a tracker that has stalled on it. The regression keeps w. 0: off.
  double newsShare = 0.0;
  double tempoWindowSeconds = 4.0;  // live time of the tempo regression
  // The regression sets the tempo only on this much evidence: a sum of squared onset weights
  // (a struck chord gives about 3) and a weighted spread of the points' times (the standard
  // deviation of a uniform spread this long).
  double regressionWeight = 3.0;
  double regressionSpreadSeconds = 0.5;
  // A slope from little evidence is shrunk toward the slope of a longer window: the tempo is
  //   (S_tm + k x long slope) / (S_tt + k),  k = priorWeight x regressionWeight x spread^2 / 12,
  // S_tm and S_tt the short window's weighted sums (the slope's numerator and denominator). At
  // the evidence threshold the long window counts priorWeight times as much as the short one; a
  // window of ten struck chords spread over 4 s outweighs it about tenfold. Where the short
  // window has too little evidence, the long one's slope is the tempo (if it has enough).
  // Sparse music (the adagio's chords 3 s apart, a hall's tail that leaves onsets no weight)
  // otherwise held the last slope of two clusters of points for seconds: 1.44 for 8 s where
  // the pianist played at 1.03. Chosen by measurement on the benchmark's 119 cases (8 s and 64
  // against 12 and 20 s, 0-256; tracker/README.md, twenty-seventh session). 0 s, or a window
  // no longer than tempoWindowSeconds: off (the last slope is kept).
  double priorWindowSeconds = 8.0;
  double priorWeight = 64.0;
  double jumpSeconds = 0.8;         // disagreements larger than this (in rehearsal time) ...
  double jumpHoldSeconds = 0.3;     // ... lasting this long make the model jump
  double minTempo = 0.3, maxTempo = 3.0;  // rehearsal seconds per live second
  // The pull toward the tracker is also scaled by evidence: how much worse the audio matches at
  // the model's own position than at the tracker's (recent local costs, evidenceSeconds
  // average); a disagreement of evidenceScale or more pulls fully, none does not pull at all.
  double evidenceScale = 0.05;
  double evidenceSeconds = 0.5;
  // A live frame's onset strength (the pull's and the regression's weight). E is the frame's
  // onset energy: the sum over bins of (onset memory - onsetThreshold)^2 where positive (the
  // features' onset part before normalisation: each bin's rise of compressed power, decaying).
  // B is E's recent background (onsetBackgroundSeconds, spikes clipped). A hall's tail keeps E
  // at 0.3-3 for a second after a chord, as its bins fluctuate while they decay; a struck chord
  // gives 20-400, a pp note from silence about 1. Against B alone a pedalled passage's notes,
  // which rise little over their sustain, would count as little as a tail; but the sustain is
  // in the reference too, and a hall's tail is not. So the reference's own background at the
  // chosen tracker's place (its frames through the same filter, times onsetReferenceBackground)
  // explains a share rho = min(1, that / B) of B, and the weight is
  //   E / (E + mix(onsetEnergy, onsetEnergyExplained, rho) + onsetBackground * B * (1 - rho)):
  // where the reference explains the background, the plain share E / (E + 1); where it does
  // not, the tail's level is held against E. onsetReferenceBackground 0: B is never explained
  // (the "reverberant" weight of the fourteenth session). Threshold 0, energy 1 and background 0
  // give the plain share of the onset part, the weight before the fourteenth session.
  double onsetThreshold = 0.1;
  double onsetEnergy = 0.3;
  double onsetBackground = 4.0;
  double onsetBackgroundSeconds = 1.0;
  double onsetReferenceBackground = 2.0;
  double onsetEnergyExplained = 1.0;
  // A frame whose local cost at the chosen tracker exceeds the tracker's recent cost by this
  // much has weight 0: an onset the tracker has not matched yet (a chord after a rest, while the
  // tracker is still on the tail's frames) would pull the model back to where it was. 0: off.
  double staleCost = 0.3;
  // A chosen tracker that has fallen back behind where it was within this many seconds has
  // weight 0: a pianist does not play backwards, and a path that turns back (a new chord whose
  // first frames match the last chord's better) is a second thought about the past, not news of
  // the present. 0: off.
  double backwardSeconds = 0.3;
  // A live onset tells where the tracker is only if the tracker sits at an onset of the
  // reference: a quiet note under a loud chord's sustain that the path has not reached yet would
  // pull the model back into the sustain (Kreutzer b200, 6 s: 140 ms). The weight is scaled by
  // mix(referenceOnsetFloor, 1, r), r the reference's own onset at most referenceOnsetSeconds
  // from the chosen tracker's place: a frame's onset energy divided by referenceOnsetShare times
  // the largest within referenceOnsetWindowSeconds either side, at most 1 (a chord's onset is 1,
  // the sustain's fluctuating bins after it are not; a pedalled passage's every note is, each
  // being the largest near it or close). referenceOnsetFloor 1: off.
  double referenceOnsetFloor = 0.0;
  double referenceOnsetSeconds = 0.06;
  double referenceOnsetShare = 0.1;
  double referenceOnsetWindowSeconds = 0.5;
  // The regression's slope is the tempo at the points' weighted mean time, about half a window
  // ago: in an accelerando it lags (0.85 -> 1.0x over 10 s: 3%, every violin note 15 ms late
  // behind a follower that makes up errors over 0.5 s). The reported tempo (currentTempo(), the
  // packets') is that slope carried forward to now by the slope's own trend: the least-squares
  // rate of change of the last accelerationSeconds of full-window slopes, times the
  // regression's lag, at most maxAccelerationShare of the tempo. The model itself advances at
  // the slope. Off by default, by measurement (tracker/README.md, twentieth session): on the
  // benchmark's 117 cases the violin behind a follower was within 50 ms 86.7% of the time with
  // it and 87.9% without (39 cases worse, 6 better; the accelerandos worse too), and carrying
  // the model's position as well cost 1-3 points within 100 ms: the trend of the slopes is
  // noisier than the lag it removes. 0: off.
  double accelerationSeconds = 0.0;
  double maxAccelerationShare = 0.08;
  // A rest in both: while the live is silent (below the features' silence level + 10 dB) and the
  // reference is silent at the model's place, the model runs on at its tempo and is not pulled.
  // Silence matches silence anywhere in the rest, so the path's place there says nothing (the
  // adagio's 4 s piano rests without the leak: the path stalls at the rest's start, and the
  // model, pulled toward it, fell 0.25 s behind). A live silence where the reference sounds (a
  // pause the rehearsal did not make) still pulls: the path waits there, and so must the model.
  bool coastInRests = true;
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, TempoModelConfig& c);
void readConfig(duet::config::Reader& r, TempoModelConfig& c);

// A live frame's onset energy from its feature vector's onset part (`bins` values and the
// "nothing here" value, FeatureExtractor's layout; onsetFloor is the features' config): the sum
// of the squared rises above `threshold`. Realtime-safe.
double onsetEnergy(const float* onsetPart, int bins, double onsetFloor, double threshold) noexcept;

// The tempo model's weight of each live frame, in [0, 1] (TempoModelConfig's onset keys).
// Not thread-safe; update() is realtime-safe.
class OnsetWeight {
 public:
  OnsetWeight(const TempoModelConfig& cfg, double hopSeconds);
  // `expected`: the background the reference has at the place (see onsetReferenceBackground).
  double update(const float* onsetPart, int bins, double onsetFloor, double expected = 0.0) noexcept;
  // The reference's own onset near each of a sequence of frames (rows of `stride` floats whose
  // onset part starts at `offset`): r of referenceOnsetFloor, in [0, 1].
  static std::vector<float> referenceOnsets(const TempoModelConfig& cfg, double hopSeconds, const float* rows,
                                            std::size_t count, std::size_t stride, std::size_t offset, int bins,
                                            double onsetFloor);
  // The backgrounds of a sequence of frames (as above), as update() would see them: the
  // reference's own, for `expected`.
  static std::vector<float> backgrounds(const TempoModelConfig& cfg, double hopSeconds, const float* rows,
                                        std::size_t count, std::size_t stride, std::size_t offset, int bins,
                                        double onsetFloor);

 private:
  TempoModelConfig m_cfg;
  double m_alpha;
  double m_background = 0;
};

// Whether the chosen tracker has fallen back behind its own furthest position of the last
// TempoModelConfig::backwardSeconds (by more than a frame). A new choice starts afresh.
// Not thread-safe; update() is realtime-safe. Off (always false) when backwardSeconds is 0.
class BackwardGuard {
 public:
  BackwardGuard(const TempoModelConfig& cfg, double hopSeconds);
  bool update(int chosen, double position) noexcept;
  // The chosen tracker was started anew at another place: its next position starts afresh.
  void restart() noexcept { m_chosen = -1; }

 private:
  std::vector<double> m_ring;
  std::size_t m_head = 0;
  int m_chosen = -1;
};

// Not thread-safe; update() is realtime-safe. Units: rehearsal frames and live frames.
class TempoModel {
 public:
  TempoModel(const TempoModelConfig& cfg, double hopSeconds);
  void reset(double position, double tempo) noexcept;
  // One live frame: the tracker's position, the frame's onset strength in [0, 1], and the
  // local costs of this frame at the tracker's position and at the model's predicted position.
  // `coast`: a rest in both (coastInRests): no pull, no regression point, the model runs on.
  void update(double measured, double onset, double trackerCost, double modelCost, bool coast = false) noexcept;
  // Where the model expects the next frame (for reading modelCost before update()).
  double predicted() const { return m_pos + m_tempo; }
  double position() const { return m_pos; }
  double tempo() const { return m_tempo; }  // the regression's slope: what the model advances at
  double lastWeight() const { return m_lastW; }  // the last update()'s onset weight, clamped to [0, 1]
  // The slope carried forward to now by its trend (accelerationSeconds): what the packets say.
  double currentTempo() const { return m_current; }
  // Live frames since the last reset or jump (how much evidence the tempo rests on).
  double framesSinceReset() const { return m_clock - m_resetClock; }

 private:
  void regress() noexcept;
  TempoModelConfig m_cfg;
  double m_pos = 0, m_tempo = 1, m_current = 1;
  // The last accelerationSeconds of the regression's slopes (live frame, slope): a ring.
  std::vector<double> m_slopeT, m_slopeV;
  std::size_t m_slopeHead = 0, m_slopeCount = 0;
  std::size_t m_jumpFrames, m_holdFrames, m_far = 0;
  std::vector<double> m_t, m_m, m_w;  // ring
  std::size_t m_head = 0, m_count = 0;
  double m_clock = 0, m_resetClock = 0;
  double m_evidenceAlpha = 0.04, m_trackerCost = 0, m_modelCost = 0;
  double m_spreadFrames = 25;
  std::size_t m_shortFrames = 200;  // the regression's own window; the ring holds the prior's
  double m_lastW = 0;
};

}  // namespace tracker
