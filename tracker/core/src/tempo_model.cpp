#include "tracker/tempo_model.hpp"

#include <algorithm>
#include <cmath>

namespace tracker {

void fields(duet::config::Visitor& r, TempoModelConfig& c) {
  r.number("gain", c.gain, {0, 1}, "share of the model–tracker disagreement corrected per frame with a clear onset");
  r.number("baseWeight", c.baseWeight, {0, 1}, "the same for a frame without onsets");
  r.number("newsShare", c.newsShare, {0, 1},
           "a frame pulls with its onset weight less this share of the last frame's (the onset's news, not its memory "
           "or a hall's tail); the regression keeps the weight. 0: off");
  r.number("tempoWindowSeconds", c.tempoWindowSeconds, {0.5, 30}, "live time of the onset-weighted tempo regression");
  r.number("regressionWeight", c.regressionWeight, {0.1, 100},
           "the regression sets the tempo only on this much evidence: the sum of its points' squared onset weights");
  r.number("regressionSpreadSeconds", c.regressionSpreadSeconds, {0.05, 30},
           "... and a weighted spread of their times as wide as a uniform spread this long");
  r.number("priorWindowSeconds", c.priorWindowSeconds, {0, 120},
           "a slope from little evidence is shrunk toward the slope of this long a window (where the regression's own "
           "window has too little evidence, that slope is the tempo). 0, or no longer than tempoWindowSeconds: off, the "
           "last slope is kept");
  r.number("priorWeight", c.priorWeight, {0, 1000},
           "how much the longer window's slope counts, in units of the evidence threshold (regressionWeight x the "
           "spread's variance)");
  r.number("jumpSeconds", c.jumpSeconds, {0.05, 60}, "a larger disagreement lasting this long (and backed by the evidence) makes the model jump");
  r.number("jumpHoldSeconds", c.jumpHoldSeconds, {0, 10}, "a larger disagreement lasting this long (and backed by the evidence) makes the model jump");
  r.number("minTempo", c.minTempo, {0.05, 1}, "bounds of the tempo (rehearsal seconds per live second)");
  r.number("maxTempo", c.maxTempo, {1, 10}, "bounds of the tempo (rehearsal seconds per live second)");
  r.number("evidenceScale", c.evidenceScale, {0, 1}, "the pull also needs the audio to match the tracker better than the model by this much "
          "(recent local costs)");
  r.number("evidenceSeconds", c.evidenceSeconds, {0.02, 10}, "averaging time of that evidence");
  r.number("onsetThreshold", c.onsetThreshold, {0, 20}, "a live frame's onset weight counts each bin's onset memory only above this (compressed "
          "power units): a hall's tail rises by 0.1-0.7 as it decays, a struck note by several units");
  r.number("onsetEnergy", c.onsetEnergy, {0.01, 1e4}, "the weight is E / (E + mix(this, `onsetEnergyExplained`, rho) + `onsetBackground` × B × "
          "(1 − rho)), E being the sum of the squared rises above the threshold, B its recent "
          "background, rho the share of B the reference explains (below)");
  r.number("onsetBackground", c.onsetBackground, {0, 100}, "B is E's recent background (this time constant, spikes clipped): a hall's tail, held "
          "against E, does not pull the model. 0: the plain share E / (E + `onsetEnergy`)");
  r.number("onsetBackgroundSeconds", c.onsetBackgroundSeconds, {0.05, 60}, "B is E's recent background (this time constant, spikes clipped): a hall's tail, held "
          "against E, does not pull the model. 0: the plain share E / (E + `onsetEnergy`)");
  r.number("onsetReferenceBackground", c.onsetReferenceBackground, {0, 10}, "the reference's own background at the chosen tracker's place, times this, explains a "
          "share rho = min(1, that / B) of B: a pedalled passage's sustain is in the reference, a "
          "hall's tail is not. 0: B is never explained (the fourteenth session's \"reverberant\" "
          "setting: rendered halls about as good, real pianists' pedalled pairs 2 points worse; "
          "`tracker/README.md`, sixteenth session)");
  r.number("onsetEnergyExplained", c.onsetEnergyExplained, {1e-3, 100}, "the weight's floor where the reference explains all of B (the plain share's)");
  r.number("staleCost", c.staleCost, {0, 2}, "a frame whose local cost at the chosen tracker exceeds the tracker's recent cost by this "
          "much does not pull the model (an onset the tracker has not matched yet); 0: off");
  r.number("backwardSeconds", c.backwardSeconds, {0, 5}, "a frame at which the chosen tracker is more than a frame behind its own furthest position "
          "of this long does not pull the model (a path that turns back at a new chord); 0: off");
  r.number("referenceOnsetFloor", c.referenceOnsetFloor, {0, 1}, "a live onset's weight where the reference has no onset near the chosen tracker's place, "
          "as a share of its weight where it has one (a quiet note under a loud chord's sustain the "
          "tracker has not reached yet); 1: off");
  r.number("referenceOnsetSeconds", c.referenceOnsetSeconds, {0, 1}, "how far from the tracker's place a reference onset counts (a frame or two off the onset "
          "is at it)");
  r.number("referenceOnsetShare", c.referenceOnsetShare, {1e-3, 1}, "a reference frame is an onset (1) when its onset energy is this share of the largest "
          "within `referenceOnsetWindowSeconds`, less in proportion below it");
  r.number("accelerationSeconds", c.accelerationSeconds, {0, 10}, "the regression's slope is the tempo about half a window ago; it is carried forward to now "
          "by the least-squares trend of this long of slopes (an accelerando's tempo does not lag). "
          "0: off, the default: measured noisier than the lag it removes (`tracker/README.md`)");
  r.number("maxAccelerationShare", c.maxAccelerationShare, {0, 0.5}, "that carry is at most this share of the tempo");
  r.number("referenceOnsetWindowSeconds", c.referenceOnsetWindowSeconds, {0, 10}, "the window, either side, of that largest energy (at least `onsetEnergy`, so a rest's "
          "noise is no onset)");
  r.boolean("coastInRests", c.coastInRests,
            "while the live is silent (below the features' silence level + 10 dB) and the reference is silent at the "
            "model's place, the model runs on at its tempo and is not pulled: silence matches silence anywhere in a rest. "
            "A live silence where the reference sounds (a pause) still pulls");
}

void readConfig(duet::config::Reader& r, TempoModelConfig& c) {
  fields(r, c);
  r.finish();
}

double onsetEnergy(const float* onset, int bins, double onsetFloor, double threshold) noexcept {
  // The part is (memory_1 .. memory_bins, floor) scaled to some length, so each bin's memory is
  // its value times onsetFloor / the floor's value.
  const double floorValue = onset[bins];
  if (!(floorValue > 1e-12)) return 0.0;
  const double unit = onsetFloor / floorValue;
  double energy = 0;
  for (int b = 0; b < bins; ++b) {
    const double e = std::max(0.0, double(onset[b]) * unit - threshold);
    energy += e * e;
  }
  return energy;
}

OnsetWeight::OnsetWeight(const TempoModelConfig& cfg, double hopSeconds)
    : m_cfg(cfg), m_alpha(1.0 - std::exp(-hopSeconds / cfg.onsetBackgroundSeconds)) {}

double OnsetWeight::update(const float* onsetPart, int bins, double onsetFloor, double expected) noexcept {
  const double e = onsetEnergy(onsetPart, bins, onsetFloor, m_cfg.onsetThreshold);
  const double explained = m_cfg.onsetReferenceBackground * expected;
  const double rho = explained > 0 ? std::min(1.0, explained / std::max(m_background, 1e-9)) : 0.0;
  const double floor = m_cfg.onsetEnergy + rho * (m_cfg.onsetEnergyExplained - m_cfg.onsetEnergy);
  const double w = e / (e + floor + m_cfg.onsetBackground * m_background * (1.0 - rho));
  // The background follows the energy, a spike counting at most twice the background (plus
  // onsetEnergy): a chord's onset barely moves it, a tail's or a dense passage's level does.
  m_background += m_alpha * (std::min(e, 2.0 * m_background + m_cfg.onsetEnergy) - m_background);
  return std::clamp(w, 0.0, 1.0);
}

std::vector<float> OnsetWeight::backgrounds(const TempoModelConfig& cfg, double hopSeconds, const float* rows,
                                            std::size_t count, std::size_t stride, std::size_t offset, int bins,
                                            double onsetFloor) {
  OnsetWeight w(cfg, hopSeconds);
  std::vector<float> out(count);
  for (std::size_t j = 0; j < count; ++j) {
    w.update(rows + j * stride + offset, bins, onsetFloor);
    out[j] = static_cast<float>(w.m_background);
  }
  return out;
}

namespace {
// Each element's largest value within `radius` elements either side.
template <typename T>
std::vector<T> windowMax(const std::vector<T>& v, std::size_t radius) {
  std::vector<T> out(v.size());
  for (std::size_t j = 0; j < v.size(); ++j) {
    const std::size_t lo = j >= radius ? j - radius : 0, hi = std::min(v.size(), j + radius + 1);
    out[j] = *std::max_element(v.begin() + static_cast<std::ptrdiff_t>(lo), v.begin() + static_cast<std::ptrdiff_t>(hi));
  }
  return out;
}
}  // namespace

std::vector<float> OnsetWeight::referenceOnsets(const TempoModelConfig& cfg, double hopSeconds, const float* rows,
                                                std::size_t count, std::size_t stride, std::size_t offset, int bins,
                                                double onsetFloor) {
  std::vector<double> e(count);
  for (std::size_t j = 0; j < count; ++j) e[j] = onsetEnergy(rows + j * stride + offset, bins, onsetFloor, cfg.onsetThreshold);
  // Each frame's energy against the largest within the window (at least onsetEnergy, so that a
  // rest's noise is no onset): a chord's onset is 1, a sustain's fluctuating bins after it little.
  const auto most = windowMax(e, static_cast<std::size_t>(std::lround(cfg.referenceOnsetWindowSeconds / hopSeconds)));
  std::vector<float> own(count);
  for (std::size_t j = 0; j < count; ++j)
    own[j] = static_cast<float>(std::min(1.0, e[j] / (cfg.referenceOnsetShare * std::max(cfg.onsetEnergy, most[j]))));
  // The largest within referenceOnsetSeconds: a tracker a frame or two off the onset is at it.
  return windowMax(own, static_cast<std::size_t>(std::lround(cfg.referenceOnsetSeconds / hopSeconds)));
}

BackwardGuard::BackwardGuard(const TempoModelConfig& cfg, double hopSeconds) {
  if (cfg.backwardSeconds > 0)
    m_ring.assign(std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(cfg.backwardSeconds / hopSeconds))), 0.0);
}

bool BackwardGuard::update(int chosen, double position) noexcept {
  if (m_ring.empty()) return false;
  if (chosen != m_chosen) {
    std::fill(m_ring.begin(), m_ring.end(), position);
    m_chosen = chosen;
  }
  m_ring[m_head] = position;
  m_head = (m_head + 1) % m_ring.size();
  return position < *std::max_element(m_ring.begin(), m_ring.end()) - 1.0;
}

TempoModel::TempoModel(const TempoModelConfig& cfg, double hopSeconds) : m_cfg(cfg) {
  m_jumpFrames = static_cast<std::size_t>(std::lround(cfg.jumpSeconds / hopSeconds));
  m_holdFrames = static_cast<std::size_t>(std::lround(cfg.jumpHoldSeconds / hopSeconds));
  const auto n = std::max<std::size_t>(4, static_cast<std::size_t>(std::lround(cfg.tempoWindowSeconds / hopSeconds)));
  m_shortFrames = n;
  const auto prior = static_cast<std::size_t>(std::lround(cfg.priorWindowSeconds / hopSeconds));
  const auto ring = cfg.priorWindowSeconds > 0 ? std::max(n, prior) : n;
  m_t.assign(ring, 0);
  m_m.assign(ring, 0);
  m_w.assign(ring, 0);
  m_evidenceAlpha = 1.0 - std::exp(-hopSeconds / cfg.evidenceSeconds);
  m_spreadFrames = cfg.regressionSpreadSeconds / hopSeconds;
  const auto a = static_cast<std::size_t>(std::lround(cfg.accelerationSeconds / hopSeconds));
  if (a >= 4) {
    m_slopeT.assign(a, 0);
    m_slopeV.assign(a, 0);
  }
}

void TempoModel::reset(double position, double tempo) noexcept {
  m_pos = position;
  m_tempo = m_current = std::clamp(tempo, m_cfg.minTempo, m_cfg.maxTempo);
  m_count = m_head = 0;
  m_slopeCount = m_slopeHead = 0;
  m_far = 0;
  m_lastW = 0;
  m_trackerCost = m_modelCost = 0;
  m_resetClock = m_clock;
}

namespace {
// A weighted least-squares line's sums: weight, the weighted mean time, S_tt and S_tm.
struct LineSums {
  double sw = 0, mt = 0, stt = 0, stm = 0;
  double slope() const { return stm / stt; }
};
}  // namespace

void TempoModel::regress() noexcept {
  // Without the prior the ring holds the regression's points, the last m_shortFrames of them
  // (a coasted rest adds none, so they may reach back further in time). With it the ring holds
  // the prior's, and each window takes the points of its own span of live time.
  const bool withPrior = m_t.size() > m_shortFrames;
  auto sums = [&](double from) {
    LineSums l;
    double st = 0, sm = 0;
    for (std::size_t i = 0; i < m_count; ++i) {
      if (m_t[i] <= from) continue;
      l.sw += m_w[i];
      st += m_w[i] * m_t[i];
      sm += m_w[i] * m_m[i];
    }
    if (!(l.sw > 0)) return l;
    l.mt = st / l.sw;
    const double mm = sm / l.sw;
    for (std::size_t i = 0; i < m_count; ++i) {
      if (m_t[i] <= from) continue;
      l.stt += m_w[i] * (m_t[i] - l.mt) * (m_t[i] - l.mt);
      l.stm += m_w[i] * (m_t[i] - l.mt) * (m_m[i] - mm);
    }
    return l;
  };
  const double minSpread = m_spreadFrames * m_spreadFrames / 12.0;
  auto enough = [&](const LineSums& l) { return l.sw >= m_cfg.regressionWeight && l.stt / l.sw >= minSpread; };
  const LineSums own = sums(withPrior ? m_clock - double(m_shortFrames) : -1.0);
  const bool ownEnough = enough(own);
  double slope = 0;
  if (withPrior) {
    const LineSums prior = sums(m_clock - double(m_t.size()));
    if (!enough(prior)) {
      if (!ownEnough) return;  // too little evidence anywhere: keep the tempo
      slope = own.slope();
    } else if (!ownEnough) {
      slope = prior.slope();
    } else {
      const double k = m_cfg.priorWeight * m_cfg.regressionWeight * minSpread;
      slope = (own.stm + k * prior.slope()) / (own.stt + k);
    }
  } else {
    if (!ownEnough) return;  // too little evidence: keep the tempo
    slope = own.slope();
  }
  const double mt = own.sw > 0 ? own.mt : m_clock;
  m_tempo = m_current = std::clamp(slope, m_cfg.minTempo, m_cfg.maxTempo);
  // The slope is the tempo at the points' weighted mean time mt; carry it to now by the trend
  // of the recent slopes (each at its own mean time), of full windows only (while the window
  // fills, after a start or a jump, the slopes' trend is the lock-on's).
  if (m_slopeT.empty() || m_count < m_shortFrames) return;
  m_slopeT[m_slopeHead] = mt;
  m_slopeV[m_slopeHead] = slope;
  m_slopeHead = (m_slopeHead + 1) % m_slopeT.size();
  m_slopeCount = std::min(m_slopeCount + 1, m_slopeT.size());
  if (m_slopeCount < m_slopeT.size()) return;  // a full window of slopes first
  double at = 0, av = 0;
  for (std::size_t i = 0; i < m_slopeCount; ++i) {
    at += m_slopeT[i];
    av += m_slopeV[i];
  }
  at /= double(m_slopeCount);
  av /= double(m_slopeCount);
  double satt = 0, satv = 0;
  for (std::size_t i = 0; i < m_slopeCount; ++i) {
    satt += (m_slopeT[i] - at) * (m_slopeT[i] - at);
    satv += (m_slopeT[i] - at) * (m_slopeV[i] - av);
  }
  if (!(satt > 0)) return;
  const double limit = m_cfg.maxAccelerationShare * m_tempo;
  const double carry = std::clamp(satv / satt * (m_clock - mt), -limit, limit);
  m_current = std::clamp(slope + carry, m_cfg.minTempo, m_cfg.maxTempo);
}

void TempoModel::update(double measured, double onset, double trackerCost, double modelCost, bool coast) noexcept {
  m_clock += 1.0;
  if (coast) {
    // A rest in both: on at the tempo. The evidence's averages and the jump count stand still
    // (nothing was compared), and the regression gets no point.
    m_pos += m_tempo;
    m_lastW = 0;
    return;
  }
  m_trackerCost += m_evidenceAlpha * (trackerCost - m_trackerCost);
  m_modelCost += m_evidenceAlpha * (modelCost - m_modelCost);
  const double evidence = m_cfg.evidenceScale > 0
                              ? std::clamp((m_modelCost - m_trackerCost) / m_cfg.evidenceScale, 0.0, 1.0)
                              : 1.0;
  const double w = std::clamp(onset, 0.0, 1.0);
  m_pos += m_tempo;
  const double err = measured - m_pos;
  if (std::abs(err) > double(m_jumpFrames)) {
    // Far apart: jump only if the audio agrees with the tracker better than with the model.
    if (evidence < 0.5) m_far = 0;
    else if (++m_far > m_holdFrames) {
      m_pos = measured;
      m_far = 0;
      m_count = m_head = 0;  // the old regression points belong to another place
      m_slopeCount = m_slopeHead = 0;
      m_resetClock = m_clock;
    }
  } else {
    m_far = 0;
    const double pull = m_cfg.newsShare > 0 ? std::max(0.0, w - m_cfg.newsShare * m_lastW) : w;
    m_pos += m_cfg.gain * std::max(pull, m_cfg.baseWeight) * evidence * err;
  }
  m_lastW = w;
  m_t[m_head] = m_clock;
  m_m[m_head] = measured;
  m_w[m_head] = w * w;
  m_head = (m_head + 1) % m_t.size();
  m_count = std::min(m_count + 1, m_t.size());
  regress();
  if (m_pos < 0) m_pos = 0;
}

}  // namespace tracker
