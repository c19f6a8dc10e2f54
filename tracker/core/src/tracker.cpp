#include "tracker/tracker.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"

namespace tracker {

void fields(duet::config::Visitor& r, TrackerConfig& c) {
  r.integer("trackers", c.trackers, 1, 8, "online-DTW trackers following their own hypotheses");
  r.section("odtw", [&](duet::config::Visitor& v) { fields(v, c.odtw); });
  r.boolean("shortScan", c.shortScan, "a second rough estimator over a short window (`tracker.shortEstimator`): after a restart "
          "or a skip the long window still holds the music before it for seconds. Its candidates "
          "start trackers only while the chosen tracker is in trouble and at least 60% of its window "
          "is clearly above the silence level, and they never replace a tracker that has done better "
          "than the chosen one over the same frames. Its best candidate confirms a tracker within "
          "half its separation (`tracker/README.md`, fifteenth session)");
  r.section("shortEstimator", [&](duet::config::Visitor& v) { fields(v, c.shortEstimator); });
  r.boolean("anchoredScan", c.anchoredScan, "a third rough estimator, used while the chosen tracker is in trouble: it matches all the "
          "live audio since the trouble began (the end of the chosen tracker's last 0.2 s at its "
          "normal cost, or the end of the last pause of 0.1 s or more after it) instead of a fixed "
          "window. After a restart or a skip that is new music only. Its candidates may replace a "
          "young tracker that has failed (stood still with local costs above the chosen tracker's, "
          "or started at a candidate worse by `switchMargin`), are covered by a running tracker only "
          "within `decision.mergeSeconds` either side, and start with `decision.startSpreadSeconds`");
  r.section("anchoredEstimator", [&](duet::config::Visitor& v) { fields(v, c.anchoredEstimator); });
  r.number("anchorMinSeconds", c.anchorMinSeconds, {0.3, 60}, "the anchored scan starts once the audio since the anchor is this long (0.8 and 1.0 were "
          "slower on the demo's and b200's jumps)");
  r.section("detector", [&](duet::config::Visitor& v) { fields(v, c.detector); });
  r.section("estimator", [&](duet::config::Visitor& v) { fields(v, c.estimator); });
  r.section("tempo", [&](duet::config::Visitor& v) { fields(v, c.tempo); });
  r.section("violin", [&](duet::config::Visitor& v) { fields(v, c.violin); });
  r.section("symbolic", [&](duet::config::Visitor& v) { fields(v, c.symbolic); });
  r.section("decision", [&](duet::config::Visitor& dm) {
    dm.number("switchMargin", c.decision.switchMargin, {0, 1}, "a nearby tracker must be this much cheaper (recent cost) ...");
    dm.number("switchHoldSeconds", c.decision.switchHoldSeconds, {0, 10}, "... for this long before the decision switches");
    dm.number("minAgeSeconds", c.decision.minAgeSeconds, {0, 30}, "a new tracker runs this long before it can be chosen");
    dm.number("yieldStartShare", c.decision.yieldStartShare, {0, 1},
              "a young tracker also yields its slot to an anchored-scan candidate cheaper than this share of the candidate "
              "it started at (the absolute margin misses it where both are cheap). 0: off");
    dm.number("spawnCost", c.decision.spawnCost, {0, 1}, "estimator candidates costlier than this start no tracker");
    dm.number("startCost", c.decision.startCost, {0, 1}, "while waiting, a candidate this good starts tracking (the pianist began elsewhere)");
    dm.number("spawnPenalty", c.decision.spawnPenalty, {0, 1}, "a new tracker's recent cost starts at its candidate's cost plus this");
    dm.number("mergeSeconds", c.decision.mergeSeconds, {0, 30}, "two trackers this close: the costlier one stops");
    dm.number("startSpreadSeconds", c.decision.startSpreadSeconds, {0, 5}, "a tracker started at an anchored-scan candidate may begin its path this far either side "
            "of it (a short match's end and its extrapolation are off by a few tenths; a path begun "
            "ahead of the music can only wait). Applied to every candidate it cost the real pianists "
            "0.5 points");
    dm.number("troubleRatio", c.decision.troubleRatio, {0, 10}, "the chosen tracker is only replaced while its recent cost exceeds ratio × reference + "
            "offset");
    dm.number("troubleOffset", c.decision.troubleOffset, {-1, 1}, "the chosen tracker is only replaced while its recent cost exceeds ratio × reference + "
            "offset");
    dm.number("referenceSeconds", c.decision.referenceSeconds, {1, 600}, "time constant of that reference: the chosen tracker's cost while not in trouble");
    dm.number("clearMargin", c.decision.clearMargin, {0, 2}, "a tracker cheaper than the chosen one by this much (for the hold) takes over even when "
            "the chosen one is not in trouble: a wrong lock from the start is its own reference and is "
            "never \"in trouble\" (0: off)");
    dm.number("jumpSeconds", c.decision.jumpSeconds, {0, 600}, "a tracker farther than this is a jump (restart, skip, or a look-alike repeat) ...");
    dm.number("jumpMargin", c.decision.jumpMargin, {0, 1}, "... and needs this margin ...");
    dm.number("jumpMarginPerSecond", c.decision.jumpMarginPerSecond, {0, 1}, "... growing by this per second of distance, up to this (a jump to the end of the piece "
            "needs far more evidence than a restart of the phrase) ...");
    dm.number("jumpMarginMax", c.decision.jumpMarginMax, {0, 1}, "... growing by this per second of distance, up to this (a jump to the end of the piece "
            "needs far more evidence than a restart of the phrase) ...");
    dm.number("jumpHoldSeconds", c.decision.jumpHoldSeconds, {0, 30}, "... for this long ...");
    dm.number("jumpHoldPerSecond", c.decision.jumpHoldPerSecond, {0, 1}, "... plus this per second of distance, up to this in all (a look-alike passage far away "
            "must win for longer)");
    dm.number("jumpHoldMax", c.decision.jumpHoldMax, {0, 60}, "... plus this per second of distance, up to this in all (a look-alike passage far away "
            "must win for longer)");
    dm.number("protectAfterSeconds", c.decision.protectAfterSeconds, {0, 600}, "a lock earns the growth of the far-jump rules with distance only after this long out of "
            "trouble since it was chosen; before, a far switch needs only `jumpMargin` for "
            "`jumpHoldSeconds`. 0 (the default): the growth applies at once. 10 s was measured and not "
            "kept (`tracker/README.md`)");
    dm.number("startPriorSeconds", c.decision.startPriorSeconds, {0, 600}, "the pianist starts at the beginning unless the music says otherwise: while waiting, a "
            "rough estimate more than this past the rehearsal's opening starts tracking only if it "
            "beats the best match within the opening by `jumpMargin`; otherwise tracking starts at the "
            "opening and a second tracker at the far estimate (the decision maker may switch later by "
            "the jump rules). 0: no prior");
    dm.number("deepTroubleRatio", c.decision.deepTroubleRatio, {0, 100}, "while the chosen tracker's recent cost is above this many times the performance's "
            "reference level and a far challenger is cheaper by twice `jumpMargin`, the far switch "
            "needs only a near one's hold (halved): no growth with distance. 0 (the default): off; 1.6 "
            "and 2.0 were measured (`tracker/README.md`)");
    dm.number("directMargin", c.decision.directMargin, {0, 1}, "same-frames evidence for a restart or a skip: while the chosen tracker is in trouble, a "
            "challenger whose mean local cost over the same live frames (the younger tracker's life, "
            "at least half of `minAgeSeconds`) is lower by this switches as a near one would, whatever "
            "the distance, if it also passes `directMaxRatio`, moved on at half the tempo or more over "
            "live audio clearly above the silence level (10 dB) for 90% of its life, and was named by "
            "a rough-estimator scan since it started. 0: off");
    dm.number("directMaxRatio", c.decision.directMaxRatio, {0, 100}, "the same-frames challenger's mean local cost may be at most this many times the "
            "performance's reference level (two lost trackers prove nothing about each other)");
    dm.number("directAfterSeconds", c.decision.directAfterSeconds, {0, 600}, "the same-frames rule waits this long after tracking began: it is for a lock that lost the "
            "music, not for a start between look-alikes (the start prior's second tracker)");
    dm.boolean("farNeedsMotion", c.decision.farNeedsMotion, "every far switch needs a challenger that moved on at half the tempo or more over its life "
            "(one sitting still on a held chord or a rest proves little)");
    dm.boolean("healthyChallenger", c.decision.healthyChallenger, "while the chosen tracker is in trouble, a far challenger that moves on at this "
            "performance's normal level (not in trouble by the same rule) and is cheaper by "
            "`jumpMargin` needs no growth of the margin with distance (the jump hold still applies). "
            "Every challenger counts its own hold; the first to reach it takes over unless another one "
            "on its hold is cheaper");
  });
  r.number("lostCost", c.lostCost, {0, 1, true}, "recent cost above which the state becomes `lost` (after `lostHoldSeconds`); confidence = "
          "1 − cost / lostCost");
  r.number("lostHoldSeconds", c.lostHoldSeconds, {0, 60}, "the recent cost stays above `lostCost` this long before the state is `lost`");
  r.number("mapSlopeSeconds", c.mapSlopeSeconds, {0.02, 30}, "half-span used to read the rehearsal→reference slope for the tempo");
  r.number("windowDelayShare", c.windowDelayShare, {0, 4},
           "share of the analysis window's half length (a frame's content is centred that long before its time stamp, "
           "live as in the rehearsal) carried forward at the tempo: without it the position runs (1 - tempo) x that "
           "delay ahead where the live is slower than the rehearsal, behind where faster. 0: none");
  r.number("tempoScaledOnsetsAfter", c.tempoScaledOnsetsAfter, {0, 600}, "once the tempo model has run this long since its last reset or jump (and the chosen "
          "tracker is not in trouble), the live onset memory decays in rehearsal time (its time "
          "constant divided by the tempo), so a slow take's onset tails match the rehearsal's; 0: "
          "never");
  r.boolean("violinReference", c.violinReference, "when the bundle holds the rehearsal's features with the violin part mixed in (`duet "
          "prepare --violin-reference DB`, 6 dB under the piano by default), every DTW cell costs "
          "the cheaper of the two references: a microphone that hears the loudspeakers matches the "
          "one, one that does not the other. On the bench's concert cases with the violin leaking in "
          "at -6 dB: 69-80% -> 80-94% within 100 ms (a closed loop, the violin where the tracker "
          "says: 74 -> 85%); without the leak unchanged (`tracker/README.md`). Not combined with "
          "`violin.mask`");
  r.number("violinReferencePenalty", c.violinReferencePenalty, {0, 1}, "the reference with the violin costs this much more, so it takes a cell only where it "
          "clearly explains the microphone better: without it the restart and skip cases (no leak) "
          "lost 1.2 points within 100 ms on average (the adagio's restart 87 -> 74%); with it the "
          "leak cases keep their gain within 0.6 points");
  r.number("cueSpreadSeconds", c.cueSpreadSeconds, {0, 10}, "an operator's cue (`duet-tracker --control`) starts the chosen tracker at the cued place "
          "with this much open ahead of it (the pianist may be a beat into the bar by then)");
}

void readConfig(duet::config::Reader& r, TrackerConfig& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const EstimatorConfig& c) { return duet::config::write(c); }

nlohmann::json toJson(const TrackerConfig& c) { return duet::config::write(c); }

const char* toString(State s) {
  switch (s) {
    case State::kWaiting: return "waiting";
    case State::kTracking: return "tracking";
    case State::kLost: return "lost";
  }
  return "?";
}

Piece Piece::load(const duet::bundle::Bundle& b) {
  Piece p;
  const auto& m = b.manifest();
  duet::config::Errors errors;
  duet::config::Reader r(&m.featureConfig, "features", errors.sink());
  readBundleConfig(m.featureConfig, r, p.features);
  errors.throwIfErrors(b.file("manifest.json").string());
  p.rehearsal = duet::bundle::readFeatures(b.file(m.features));
  FeatureExtractor probe(p.features);
  if (static_cast<int>(p.rehearsal.cols) != probe.dimensions())
    throw duet::Error(b.file(m.features).string() + ": has " + std::to_string(p.rehearsal.cols) +
                      " dimensions but the manifest's feature config gives " + std::to_string(probe.dimensions()));
  if (p.rehearsal.rows < 50) throw duet::Error(b.file(m.features).string() + ": rehearsal is too short to track (< 1 s)");
  if (!m.violinFeatures.empty()) {
    p.withViolin = duet::bundle::readFeatures(b.file(m.violinFeatures));
    if (p.withViolin.cols != p.rehearsal.cols || p.withViolin.rows != p.rehearsal.rows)
      throw duet::Error(b.file(m.violinFeatures).string() + ": " + std::to_string(p.withViolin.rows) + " x " +
                        std::to_string(p.withViolin.cols) + " features, but the rehearsal's are " +
                        std::to_string(p.rehearsal.rows) + " x " + std::to_string(p.rehearsal.cols));
  }
  p.rehearsalToReference = b.rehearsalToReference();
  const auto midi = duet::midi::read(b.file(m.midi));
  p.tempo = midi.tempo;
  const int v = m.roles.violinTrack;
  if (v >= 0 && v < static_cast<int>(midi.tracks.size())) p.violin = midi.tracks[static_cast<std::size_t>(v)].notes;
  for (int t : m.roles.pianoTracks)
    if (t >= 0 && t < static_cast<int>(midi.tracks.size()) && t != v) {
      const auto& n = midi.tracks[static_cast<std::size_t>(t)].notes;
      p.piano.insert(p.piano.end(), n.begin(), n.end());
    }
  return p;
}

namespace {
// A frame whose spectrum part's "nothing here" value is this or more is silent.
float silentValue(const Piece& piece) {
  return 0.99f * std::sqrt(static_cast<float>(std::max(0.0, piece.features.spectrumWeight())));
}
std::size_t firstSoundingFrame(const Piece& piece, int bins) {
  const float silent = silentValue(piece);
  for (std::size_t j = 0; j < piece.rehearsal.rows; ++j)
    if (piece.rehearsal.row(j)[bins] < silent) return j;
  return 0;
}
// The short scan is used only if at least this share of its window's frames is clearly above
// the silence level (TrackerConfig::shortScan).
constexpr double kShortSoundingShare = 0.6;
// A pause: this long below the sounding level (TrackerConfig::anchoredScan).
constexpr double kGapSeconds = 0.1;
std::size_t frames(double seconds, double hop) { return static_cast<std::size_t>(std::lround(seconds / hop)); }
// A per-row value of the reference at a tracker's position (clamped to the rows).
double atRow(const std::vector<float>& perRow, long position) {
  return perRow[std::min(perRow.size() - 1, static_cast<std::size_t>(std::max(0L, position)))];
}
std::vector<float> maskedCopy(const ViolinMask& mask, const Piece& piece) {
  if (mask.empty()) return {};
  std::vector<float> m = piece.rehearsal.data;
  mask.applyAll(m.data(), piece.rehearsal.rows);
  return m;
}
}  // namespace

Tracker::Tracker(const TrackerConfig& cfg, const Piece& piece, StepExecutor* executor)
    : m_cfg(cfg),
      m_piece(piece),
      m_exec(executor ? executor : &m_sequential),
      m_features(piece.features),
      m_windowDelayFrames(cfg.windowDelayShare * 0.5 * piece.features.windowSamples / double(piece.features.hopSamples)),
      m_startFrame(firstSoundingFrame(piece, m_features.bins())),
      m_mask(cfg.violin, piece.features, piece.violin, piece.rehearsalToReference, piece.rehearsal.rows, piece.piano),
      m_masked(maskedCopy(m_mask, piece)),
      m_ref(m_masked.empty() ? piece.rehearsal.data.data() : m_masked.data()),
      m_detector(cfg.detector, piece.rehearsal.data.data(), piece.rehearsal.rows,
                 static_cast<int>(piece.rehearsal.cols), m_startFrame, piece.features.hopSeconds()),
      m_estimator(cfg.estimator, m_features, m_ref, piece.rehearsal.rows,
                  static_cast<int>(piece.rehearsal.cols), piece.features.hopSeconds()),
      m_shortEstimator(cfg.shortEstimator, m_features, m_ref, piece.rehearsal.rows,
                       static_cast<int>(piece.rehearsal.cols), piece.features.hopSeconds()),
      m_anchoredEstimator(cfg.anchoredEstimator, m_features, m_ref, piece.rehearsal.rows,
                          static_cast<int>(piece.rehearsal.cols), piece.features.hopSeconds()),
      m_model(cfg.tempo, piece.features.hopSeconds()),
      m_onsetWeight(cfg.tempo, piece.features.hopSeconds()),
      m_backward(cfg.tempo, piece.features.hopSeconds()) {
  m_frame.resize(static_cast<std::size_t>(m_features.dimensions()));
  for (int i = 0; i < cfg.trackers; ++i)
    m_odtw.push_back(std::make_unique<OnlineDtw>(cfg.odtw, m_ref, piece.rehearsal.rows,
                                                 static_cast<int>(piece.rehearsal.cols), piece.features.hopSeconds()));
  m_startedAt.assign(m_odtw.size(), 0);
  m_sum.assign(m_odtw.size(), 0.0);
  m_startPos.assign(m_odtw.size(), 0);
  m_startCost.assign(m_odtw.size(), -1.0);
  m_soundingAtStart.assign(m_odtw.size(), 0);
  m_confirmed.assign(m_odtw.size(), 0);
  m_challengeFrames.assign(m_odtw.size(), 0);
  m_sumAtStart.assign(m_odtw.size() * m_odtw.size(), 0.0);
  const int dims = static_cast<int>(piece.rehearsal.cols);
  m_stride = duet::quantStride(dims);
  m_frameQ.assign(static_cast<std::size_t>(m_stride), 0);
  m_refQ.assign(piece.rehearsal.rows * static_cast<std::size_t>(m_stride), 0);
  for (std::size_t j = 0; j < piece.rehearsal.rows; ++j)
    duet::quantize(m_ref + j * static_cast<std::size_t>(dims), dims, &m_refQ[j * static_cast<std::size_t>(m_stride)]);
  // The rehearsal with the violin in it: quantised alike; each cell then costs the cheaper of
  // the two (not with the mask, which already takes the violin's onsets out).
  if (cfg.violinReference && piece.withViolin.rows == piece.rehearsal.rows && m_masked.empty()) {
    m_violinQ.assign(m_refQ.size(), 0);
    m_violinAt.assign(piece.rehearsal.rows + 1, 0);
    for (std::size_t j = 0; j < piece.rehearsal.rows; ++j) {
      duet::quantize(piece.withViolin.row(j), dims, &m_violinQ[j * static_cast<std::size_t>(m_stride)]);
      // Where the violin is silent the two rows are the same: nothing to compare there.
      m_violinAt[j] = !std::equal(m_violinQ.begin() + static_cast<std::ptrdiff_t>(j * m_stride),
                                  m_violinQ.begin() + static_cast<std::ptrdiff_t>((j + 1) * m_stride),
                                  m_refQ.begin() + static_cast<std::ptrdiff_t>(j * m_stride));
    }
  }
  m_costs.assign(piece.rehearsal.rows, 1.f);
  // The reference's own onset rows, through OnsetWeight's per-row functions.
  auto perRow = [&](auto fn) {
    return fn(cfg.tempo, piece.features.hopSeconds(), piece.rehearsal.data.data(), piece.rehearsal.rows, piece.rehearsal.cols,
              static_cast<std::size_t>(m_features.bins() + 1), m_features.bins(), piece.features.onsetFloor);
  };
  if (cfg.tempo.onsetReferenceBackground > 0 && cfg.tempo.onsetBackground > 0) m_refBackground = perRow(&OnsetWeight::backgrounds);
  if (cfg.tempo.referenceOnsetFloor < 1) m_refOnset = perRow(&OnsetWeight::referenceOnsets);
  if (cfg.tempo.coastInRests) {
    const float silent = silentValue(piece);
    m_refSilent.resize(piece.rehearsal.rows);
    for (std::size_t j = 0; j < piece.rehearsal.rows; ++j) m_refSilent[j] = piece.rehearsal.row(j)[m_features.bins()] >= silent;
  }
  m_windows.resize(m_odtw.size());
  m_costChunks.resize(2 * m_odtw.size());
  const double hop = piece.features.hopSeconds();
  m_holdFrames = frames(cfg.decision.switchHoldSeconds, hop);
  m_jumpHoldFrames = frames(cfg.decision.jumpHoldSeconds, hop);
  m_jumpFrames = frames(cfg.decision.jumpSeconds, hop);
  m_minAgeFrames = frames(cfg.decision.minAgeSeconds, hop);
  m_lostHoldFrames = frames(cfg.lostHoldSeconds, hop);
  m_mergeFrames = frames(cfg.decision.mergeSeconds, hop);
  m_spreadFrames = frames(cfg.decision.startSpreadSeconds, hop);
  m_sepFrames = frames(cfg.estimator.separationSeconds * 0.5, hop);
  m_soundingRing.assign(std::max<std::size_t>(1, frames(cfg.shortEstimator.windowSeconds, hop)), 0);
  m_anchoredEstimator.setQueryRows(0);
  m_gapFrames = std::max<std::size_t>(1, frames(kGapSeconds, hop));
  m_localRing.assign(std::max<std::size_t>(1, frames(cfg.anchoredEstimator.windowSeconds, hop)), 1.f);
  m_shortConfirmFrames = std::max(double(m_mergeFrames), cfg.shortEstimator.separationSeconds * 0.5 / hop);
  m_est.refS = piece.rehearsalToReference(0.0);
  m_referenceAlpha = 1.0 - std::exp(-hop / cfg.decision.referenceSeconds);
}

double Tracker::onsetStrength() noexcept {
  if (m_piece.features.onsetWeight <= 0) return 0.0;
  double expected = 0.0;
  if (!m_refBackground.empty() && m_chosen >= 0) {
    const auto& chosen = *m_odtw[static_cast<std::size_t>(m_chosen)];
    if (chosen.started()) expected = atRow(m_refBackground, chosen.position());
  }
  return m_onsetWeight.update(m_frame.data() + m_features.bins() + 1, m_features.bins(), m_piece.features.onsetFloor,
                              expected);
}

double Tracker::chosenCost() const noexcept {
  return m_chosen >= 0 && m_odtw[static_cast<std::size_t>(m_chosen)]->started()
             ? m_odtw[static_cast<std::size_t>(m_chosen)]->recentCost()
             : 2.0;
}

void Tracker::stepTask(void* self, int i) {
  auto* t = static_cast<Tracker*>(self);
  auto& o = *t->m_odtw[static_cast<std::size_t>(i)];
  if (o.started()) o.step(t->m_frame.data(), t->m_model.tempo(), t->m_costs.data());
}

void Tracker::costTask(void* self, int i) {
  auto* t = static_cast<Tracker*>(self);
  const auto [lo, hi] = t->m_costChunks[static_cast<std::size_t>(i)];
  if (t->m_violinQ.empty()) {
    duet::quantCosts(t->m_frameQ.data(), t->m_refQ.data(), t->m_stride, lo, hi, t->m_costs.data());
    return;
  }
  // Runs of rows: where the violin sounds both references in one pass, elsewhere the plain one
  // (the two rows are the same there).
  const auto penalty = static_cast<float>(t->m_cfg.violinReferencePenalty);
  for (std::size_t a = lo; a < hi;) {
    const bool violin = t->m_violinAt[a] != 0;
    std::size_t b = a + 1;
    while (b < hi && (t->m_violinAt[b] != 0) == violin) ++b;
    if (violin)
      duet::quantCostsMin(t->m_frameQ.data(), t->m_refQ.data(), t->m_violinQ.data(), t->m_stride, a, b, penalty,
                          t->m_costs.data());
    else
      duet::quantCosts(t->m_frameQ.data(), t->m_refQ.data(), t->m_stride, a, b, t->m_costs.data());
    a = b;
  }
}

void Tracker::computeCosts() noexcept {
  // The union of the running trackers' windows: each rehearsal frame is costed once a frame,
  // however many windows hold it. Then cut into one chunk per tracker for the executor.
  std::size_t n = 0;
  for (const auto& o : m_odtw)
    if (o->started()) m_windows[n++] = o->nextWindow();
  std::sort(m_windows.begin(), m_windows.begin() + static_cast<std::ptrdiff_t>(n));
  std::size_t merged = 0, total = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const auto [lo, hi] = m_windows[k];  // inclusive
    if (merged > 0 && lo <= m_windows[merged - 1].second + 1) {
      m_windows[merged - 1].second = std::max(m_windows[merged - 1].second, hi);
    } else {
      m_windows[merged++] = {lo, hi};
    }
  }
  for (std::size_t k = 0; k < merged; ++k) total += m_windows[k].second - m_windows[k].first + 1;
  if (total == 0) return;
  duet::quantize(m_frame.data(), static_cast<int>(m_piece.rehearsal.cols), m_frameQ.data());
  const std::size_t chunks = std::min(m_odtw.size(), total);
  const std::size_t per = (total + chunks - 1) / chunks;
  std::size_t count = 0, k = 0, at = merged > 0 ? m_windows[0].first : 0;
  while (k < merged && count < m_costChunks.size()) {
    // Up to `per` cells from `at` on, staying within window k.
    const std::size_t end = std::min(m_windows[k].second + 1, at + per);
    m_costChunks[count++] = {at, end};
    at = end;
    if (at > m_windows[k].second && ++k < merged) at = m_windows[k].first;
  }
  m_exec->run(static_cast<int>(count), &Tracker::costTask, this);
}

void Tracker::startTracker(int slot, double frame, double priorCost, double candidateCost, std::size_t spread) noexcept {
  const auto j = static_cast<std::size_t>(std::clamp(frame, 0.0, double(m_piece.rehearsal.rows - 1)));
  m_odtw[static_cast<std::size_t>(slot)]->start(m_frame.data(), j, priorCost, spread);
  if (slot == m_chosen) m_backward.restart();
  const auto s = static_cast<std::size_t>(slot), n = m_odtw.size();
  m_startedAt[s] = m_est.frame;
  m_startPos[s] = m_odtw[s]->position();
  m_startCost[s] = candidateCost;
  m_soundingAtStart[s] = m_sounding;
  m_confirmed[s] = 0;
  m_challengeFrames[s] = 0;
  m_sum[s] = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    m_sumAtStart[s * n + i] = m_sum[i];
    m_sumAtStart[i * n + s] = 0.0;  // for a tracker started in this same frame (sameFrames' tie)
  }
}

bool Tracker::moving(int i, bool sounding) const noexcept {
  // Over its life a tracker that follows the music has moved on at about the tempo; one that
  // sits still (at the rehearsal's final silence, on a held chord) proves little.
  const auto u = static_cast<std::size_t>(i);
  const double life = double(m_est.frame - m_startedAt[u]);
  const double moved = double(m_odtw[u]->position()) - double(m_startPos[u]);
  const double heard = double(m_sounding - m_soundingAtStart[u]);
  return moved >= 0.5 * life * m_model.tempo() && (!sounding || heard >= 0.9 * life);
}

std::size_t Tracker::sameFrames(int a, int b, double& meanA, double& meanB) const noexcept {
  const auto ua = static_cast<std::size_t>(a), ub = static_cast<std::size_t>(b), n = m_odtw.size();
  // The younger tracker's life; the older one's sum since then.
  const bool aYounger = m_startedAt[ua] >= m_startedAt[ub];
  const std::size_t young = aYounger ? ua : ub, old = aYounger ? ub : ua;
  const std::size_t frames = m_est.frame - m_startedAt[young];
  if (frames == 0) return 0;
  const double youngMean = m_sum[young] / double(frames);
  const double oldMean = (m_sum[old] - m_sumAtStart[young * n + old]) / double(frames);
  meanA = aYounger ? youngMean : oldMean;
  meanB = aYounger ? oldMean : youngMean;
  return frames;
}

bool Tracker::inTrouble() const noexcept {
  return m_reference >= 0 && chosenCost() > m_cfg.decision.troubleRatio * m_reference + m_cfg.decision.troubleOffset;
}

void Tracker::updateAnchor() noexcept {
  const double hop = m_piece.features.hopSeconds();
  const std::size_t ring = m_localRing.size();
  const double level = m_cfg.decision.troubleRatio * m_reference + m_cfg.decision.troubleOffset;
  const bool trouble = inTrouble();
  m_localRing[m_est.frame % ring] =
      static_cast<float>(chosenCost() < 2 ? m_odtw[static_cast<std::size_t>(m_chosen)]->localCost() : 1.0);
  // Trouble that comes back within a second is the same event (the cost hovers at the level):
  // it keeps its anchor.
  constexpr double kKeepSeconds = 1.0;
  if (!trouble) {
    if (m_wasInTrouble) m_troubleEnded = m_est.frame;
    if (m_anchored && double(m_est.frame - m_troubleEnded) * hop > kKeepSeconds) m_anchored = false;
    m_wasInTrouble = false;
    m_anchoredEstimator.setQueryRows(0);
    return;
  }
  if (!m_anchored) {
    // Back from now to the end of the last stretch (kLook frames) whose mean local cost was at
    // the performance's normal level; at most the ring's length.
    constexpr std::size_t kLook = 10;
    const std::size_t span = std::min<std::size_t>(ring, m_est.frame);
    double sum = 0;
    std::size_t back = 0;
    for (; back < span; ++back) {
      sum += m_localRing[(m_est.frame - back) % ring];
      if (back >= kLook) sum -= m_localRing[(m_est.frame - back + kLook) % ring];
      if (back + 1 >= kLook && sum / double(kLook) <= level) break;
    }
    m_anchor = m_est.frame - std::min(back, span) + (back < span ? kLook - 1 : 0);
    m_anchored = true;
  }
  // A restart or a skip often begins with a pause: the match starts after the last one (the old
  // music's fading tail and the silence match the rehearsal's rests, wherever they are).
  m_anchor = std::max(m_anchor, m_gapEnd);
  m_wasInTrouble = true;
  const double since = double(m_est.frame - m_anchor) * hop;
  const auto rows = static_cast<std::size_t>(since / m_anchoredEstimator.lowSeconds());
  m_anchoredEstimator.setQueryRows(since >= m_cfg.anchorMinSeconds ? rows : 0);
}

void Tracker::confirm(const std::vector<Candidate>& candidates, double radiusFrames) noexcept {
  if (candidates.empty()) return;
  const double front = candidates.front().rehearsalFrame;
  for (std::size_t i = 0; i < m_odtw.size(); ++i)
    if (m_odtw[i]->started() && std::abs(front - double(m_odtw[i]->position())) <= radiusFrames) ++m_confirmed[i];
}

void Tracker::considerCandidates(const std::vector<Candidate>& candidates, bool keepBetter, bool preempt) noexcept {
  const double chosen = chosenCost();
  for (const auto& c : candidates) {
    // Only candidates that could beat the chosen tracker are worth a tracker.
    if (c.cost > m_cfg.decision.spawnCost || c.cost > chosen + m_cfg.decision.switchMargin) continue;
    // A tracker covers candidates it can still reach: ahead of it (up to half the candidates'
    // separation), or just behind (within the merge distance). One further behind it can only
    // reach by stalling that long, so a wrong lock a second ahead of the music would hide the
    // right place for as long as it lasts.
    // An anchored-scan candidate (preempt) is covered only within the merge distance: it names
    // the music since the trouble began, and a tracker a second behind it has been matching
    // that music elsewhere (the demo's restart: 1.2 s behind on a repeated figure, it never
    // caught up).
    const double reach = preempt ? double(m_mergeFrames) : double(m_sepFrames);
    bool covered = false;
    for (const auto& o : m_odtw) {
      if (!o->started()) continue;
      const double ahead = c.rehearsalFrame - double(o->position());
      if (ahead < reach && ahead > -double(m_mergeFrames)) covered = true;
    }
    if (covered) continue;
    // A free slot, or the costliest tracker that is neither chosen, nor still proving itself,
    // nor doing better than this candidate is likely to.
    int slot = -1;
    double worst = -1;
    const double bar = c.cost + m_cfg.decision.spawnPenalty + m_cfg.decision.switchMargin;
    for (int i = 0; i < static_cast<int>(m_odtw.size()); ++i) {
      if (i == m_chosen) continue;
      const auto& o = *m_odtw[static_cast<std::size_t>(i)];
      // With preempt (the anchored scan's candidates: new music only, while the chosen tracker
      // is in trouble), a young tracker is spared unless it has failed: after half the minimum
      // age it has stood still with local costs over its life above the chosen tracker's recent
      // cost, or it started at a candidate clearly worse than this one (by the margin, or by
      // yieldStartShare where both are cheap). (After the demo's skip
      // two trackers at look-alikes, one stuck at the rehearsal's end, held both slots for a
      // second while the right candidate waited; after Kreutzer b200's restart two short-scan
      // candidates at 0.08 and 0.11 held the slots that the anchored scan's 0.04 needed. A
      // tracker catching up from behind also has high local costs, but it moves.)
      const auto u = static_cast<std::size_t>(i);
      const std::size_t age = m_est.frame - m_startedAt[u];
      const bool failing =
          preempt && o.started() &&
          ((age >= m_minAgeFrames / 2 && age > 0 && m_sum[u] / double(age) > chosen && !moving(i, false)) ||
           (m_startCost[u] >= 0 && (c.cost < m_startCost[u] - m_cfg.decision.switchMargin ||
                                    c.cost < m_cfg.decision.yieldStartShare * m_startCost[u])));
      const bool young = o.started() && age < 2 * m_minAgeFrames && !failing;
      // (Keeping every tracker cheaper than a chosen one in trouble was tried: after a skip both
      // stale trackers qualify and the right candidate waits for a slot for seconds.)
      // With keepBetter (the short scan's candidates, less certain), nor one whose local costs
      // over the same frames have been lower than the chosen tracker's. (Keeping every tracker
      // on a challenger's hold was tried too: after the demo's skip it kept a wrong one near the
      // lost lock, and the right candidate found no slot, 2.6 -> 4.3 s.)
      double iMean = 0, chosenMean = 0;
      const bool better = keepBetter && o.started() && m_chosen >= 0 &&
                          sameFrames(i, m_chosen, iMean, chosenMean) >= m_minAgeFrames / 2 &&
                          iMean < chosenMean - m_cfg.decision.switchMargin;
      const double cost = !o.started() ? 3.0 : (young || better || o.recentCost() < bar) ? -1.0 : o.recentCost();
      if (cost > worst) {
        worst = cost;
        slot = i;
      }
    }
    if (slot < 0 || worst < 0) continue;
    startTracker(slot, c.rehearsalFrame, c.cost + m_cfg.decision.spawnPenalty, c.cost, preempt ? m_spreadFrames : 0);
  }
}

void Tracker::decide() noexcept {
  // Merge trackers that found the same place: keep the cheaper.
  for (std::size_t a = 0; a < m_odtw.size(); ++a)
    for (std::size_t b = a + 1; b < m_odtw.size(); ++b) {
      auto& A = *m_odtw[a];
      auto& B = *m_odtw[b];
      if (!A.started() || !B.started()) continue;
      if (std::abs(double(A.position()) - double(B.position())) > double(m_mergeFrames)) continue;
      const std::size_t drop = (int(a) == m_chosen) ? b : (int(b) == m_chosen) ? a : (A.recentCost() <= B.recentCost() ? b : a);
      m_odtw[drop]->stop();
    }
  // Candidates for the decision: trackers old enough; a tracker half that age competes only if
  // it is clearly better (twice the margin it would need), so a restart is followed sooner.
  const double chosenNow = chosenCost();
  auto eligible = [&](int i, bool& young) {
    const auto& o = *m_odtw[static_cast<std::size_t>(i)];
    if (!o.started()) return false;
    const std::size_t age = m_est.frame - m_startedAt[static_cast<std::size_t>(i)];
    young = age < m_minAgeFrames;
    return !(young && (age < m_minAgeFrames / 2 || o.recentCost() > chosenNow - 2 * m_cfg.decision.jumpMargin));
  };
  const bool chosenAlive = m_chosen >= 0 && m_odtw[static_cast<std::size_t>(m_chosen)]->started();
  if (!chosenAlive) {
    // Fall back to the cheapest eligible tracker, or any running one, even a young one.
    int best = -1;
    double bestCost = 2.0;
    for (int i = 0; i < static_cast<int>(m_odtw.size()); ++i) {
      bool young = false;
      if (eligible(i, young) && m_odtw[static_cast<std::size_t>(i)]->recentCost() < bestCost) {
        bestCost = m_odtw[static_cast<std::size_t>(i)]->recentCost();
        best = i;
      }
    }
    if (best < 0)
      for (int i = 0; i < static_cast<int>(m_odtw.size()); ++i)
        if (m_odtw[static_cast<std::size_t>(i)]->started()) best = i;
    if (best >= 0) {
      m_chosen = best;
      m_creditFrames = 0;
      m_model.reset(double(m_odtw[static_cast<std::size_t>(best)]->position()), m_model.tempo());
    }
    std::fill(m_challengeFrames.begin(), m_challengeFrames.end(), 0);
    return;
  }
  const auto& cur = *m_odtw[static_cast<std::size_t>(m_chosen)];
  const double current = cur.recentCost();
  if (m_reference < 0) m_reference = current;
  const bool inTrouble = this->inTrouble();
  if (!inTrouble) {
    m_reference += m_referenceAlpha * (cur.localCost() - m_reference);
    ++m_creditFrames;
  }
  const double hop = m_piece.features.hopSeconds();
  const bool earned = double(m_creditFrames) * hop >= m_cfg.decision.protectAfterSeconds;
  // Every other tracker is a challenger on its own: each counts the frames it has beaten the
  // chosen one by its margin (a far one by the jump rules), and the first to hold that for its
  // hold takes over. (One counter for the cheapest tracker alone was reset whenever two
  // challengers swapped places: after a skip a freshly started wrong tracker, cheap on its prior
  // for a moment, kept resetting the right one's hold for seconds.)
  int take = -1;
  double takeCost = 2.0, cheapest = 2.0;
  for (int i = 0; i < static_cast<int>(m_odtw.size()); ++i) {
    auto& count = m_challengeFrames[static_cast<std::size_t>(i)];
    bool young = false;
    if (i == m_chosen || !eligible(i, young)) {
      count = 0;
      continue;
    }
    const auto& o = *m_odtw[static_cast<std::size_t>(i)];
    const double cost = o.recentCost();
    const double distance = std::abs(double(o.position()) - double(cur.position()));
    const bool far = distance > double(m_jumpFrames);
    double iMean = 0, chosenMean = 0;
    const bool direct = m_cfg.decision.directMargin > 0 && inTrouble &&
                        double(m_est.frame - m_trackingSince) * hop >= m_cfg.decision.directAfterSeconds &&
                        sameFrames(i, m_chosen, iMean, chosenMean) >= m_minAgeFrames / 2 &&
                        iMean < chosenMean - m_cfg.decision.directMargin &&
                        iMean <= m_cfg.decision.directMaxRatio * m_reference && moving(i, true) &&
                        m_confirmed[static_cast<std::size_t>(i)] >= 1;
    const bool deep = direct || (m_cfg.decision.deepTroubleRatio > 0 && current > m_cfg.decision.deepTroubleRatio * m_reference &&
                                 cost < current - 2 * m_cfg.decision.jumpMargin);
    const double growth = earned && !deep ? distance * hop : 0.0;  // seconds of distance the rules grow with
    const double jumpMargin =
        std::min(m_cfg.decision.jumpMarginMax, m_cfg.decision.jumpMargin + m_cfg.decision.jumpMarginPerSecond * growth);
    const double margin = far ? jumpMargin : m_cfg.decision.switchMargin;
    const bool strong = cost < current - 2 * margin;
    const double jumpHold =
        std::min(m_cfg.decision.jumpHoldMax, m_cfg.decision.jumpHoldSeconds + m_cfg.decision.jumpHoldPerSecond * growth);
    std::size_t hold = far && !deep ? std::max(m_jumpHoldFrames, frames(jumpHold, hop)) : m_holdFrames;
    if (strong || young) hold /= 2;
    const bool clearlyBetter =
        m_cfg.decision.clearMargin > 0 && cost < current - std::max(margin, m_cfg.decision.clearMargin);
    const bool movesOn = far && moving(i, false);  // only far switches ask
    const bool plausible = !far || !m_cfg.decision.farNeedsMotion || movesOn;
    // While the chosen tracker is in trouble, a far challenger at this performance's normal level
    // is evidence enough without the margin's growth with distance.
    const bool healthy = m_cfg.decision.healthyChallenger && movesOn && inTrouble &&
                         cost <= m_cfg.decision.troubleRatio * m_reference + m_cfg.decision.troubleOffset &&
                         cost < current - m_cfg.decision.jumpMargin;
    if ((inTrouble || clearlyBetter) && (cost < current - margin || direct || healthy) && plausible) {
      ++count;
      if (cost < cheapest) cheapest = cost;
      if (count >= hold && cost < takeCost) {
        take = i;
        takeCost = cost;
      }
    } else {
      count = 0;
    }
  }
  // A challenger takes over only if no other one on its hold is cheaper: a near one's hold is
  // shorter, and a slightly costlier tracker next to a lost lock must not win the race against
  // the right one far away (the demo's skip).
  if (take >= 0 && takeCost <= cheapest) {
    m_chosen = take;
    std::fill(m_challengeFrames.begin(), m_challengeFrames.end(), 0);
    m_creditFrames = 0;
    m_model.reset(double(m_odtw[static_cast<std::size_t>(take)]->position()), m_model.tempo());
  }
}

bool Tracker::cue(double refS) noexcept {
  const auto& map = m_piece.rehearsalToReference;
  const double hopS = m_piece.features.hopSeconds();
  const double rows = double(m_piece.rehearsal.rows);
  if (!std::isfinite(refS) || refS < 0 || map.empty() || refS > map(rows * hopS) + 1e-6) return false;
  m_cueFrame = std::clamp(map.inverse(refS) / hopS, 0.0, rows - 1);
  return true;
}

void Tracker::applyCue() noexcept {
  const double frame = m_cueFrame;
  m_cueFrame = -1;
  ++m_cues;
  const int slot = std::max(0, m_chosen);
  const double tempo = m_est.state == State::kTracking ? m_model.tempo() : 1.0;
  const auto spread = static_cast<std::size_t>(std::lround(m_cfg.cueSpreadSeconds / m_piece.features.hopSeconds()));
  startTracker(slot, frame, 0.0, -1.0, spread);
  m_chosen = slot;
  m_creditFrames = 0;
  m_model.reset(frame, tempo);
  m_lostFrames = 0;
  std::fill(m_challengeFrames.begin(), m_challengeFrames.end(), 0);
  if (m_est.state != State::kTracking) m_trackingSince = m_est.frame;
  m_est.state = State::kTracking;
}

const Estimate& Tracker::process(const float* hop) noexcept {
  const double hopS = m_piece.features.hopSeconds();
  if (m_cfg.tempoScaledOnsetsAfter > 0) {
    const bool settled = m_est.state == State::kTracking &&
                         m_model.framesSinceReset() * hopS >= m_cfg.tempoScaledOnsetsAfter &&
                         chosenCost() <= m_cfg.decision.troubleRatio * m_reference + m_cfg.decision.troubleOffset;
    m_features.setTempo(settled ? m_model.tempo() : 1.0);
  }
  m_est.levelDb = m_features.process(hop, m_frame.data());
  const bool sounding = m_est.levelDb >= m_piece.features.silenceDb + 10.0;
  if (sounding) {
    ++m_sounding;
    if (m_silentRun >= m_gapFrames) m_gapEnd = m_est.frame + 1;  // this frame's index, counted below
    m_silentRun = 0;
  } else {
    ++m_silentRun;
  }
  // The sounding count a short window ago (a ring of counts, one per frame).
  const std::uint64_t soundingBefore = m_soundingRing[m_est.frame % m_soundingRing.size()];
  m_soundingRing[m_est.frame % m_soundingRing.size()] = m_sounding;
  const bool shortSounding = m_est.frame >= m_soundingRing.size() &&
                             double(m_sounding - soundingBefore) >= kShortSoundingShare * double(m_soundingRing.size());
  // The violin sounds where the last packet put it (the animator follows the packets); while
  // waiting it is silent.
  if (!m_mask.empty() && m_est.state != State::kWaiting) {
    const double frame = std::floor(m_est.rehearsalS / hopS) - 1;
    m_mask.apply(static_cast<std::size_t>(std::clamp(frame, 0.0, double(m_piece.rehearsal.rows - 1))), m_frame.data());
  }
  ++m_est.frame;
  m_est.liveS = m_est.frame * hopS;
  const bool scanDone = m_estimator.process(m_frame.data());
  const bool shortDone = m_cfg.shortScan && m_shortEstimator.process(m_frame.data());
  const bool anchoredDone = m_cfg.anchoredScan && m_anchoredEstimator.process(m_frame.data());

  if (m_cueFrame >= 0) {
    applyCue();  // the operator knows: this frame starts there, the next ones follow
  } else if (m_est.state == State::kWaiting) {
    if (m_detector.process(m_frame.data(), m_est.levelDb)) {
      startTracker(0, double(m_detector.startFrame()), m_detector.cost());
      m_chosen = 0;
      m_creditFrames = 0;
      m_model.reset(double(m_detector.startFrame()), 1.0);
      m_est.state = State::kTracking;
      m_trackingSince = m_est.frame;
    } else if (scanDone && !m_estimator.candidates().empty() &&
               m_estimator.candidates().front().cost < m_cfg.decision.startCost) {
      Candidate c = m_estimator.candidates().front();
      Candidate far{0, 2.0, 1.0};
      if (m_cfg.decision.startPriorSeconds > 0) {
        const double openingEnd =
            double(m_detector.templateEnd()) + m_cfg.decision.startPriorSeconds / m_piece.features.hopSeconds();
        if (c.rehearsalFrame > openingEnd) {
          const Candidate opening = m_estimator.bestUpTo(openingEnd);
          if (opening.cost < 2.0 && opening.cost <= c.cost + m_cfg.decision.jumpMargin) {
            far = c;
            c = opening;
          }
        }
      }
      startTracker(0, c.rehearsalFrame, c.cost);
      if (far.cost <= m_cfg.decision.spawnCost && m_odtw.size() > 1)
        startTracker(1, far.rehearsalFrame, far.cost + m_cfg.decision.spawnPenalty);
      m_chosen = 0;
      m_creditFrames = 0;
      m_model.reset(c.rehearsalFrame, c.tempo);
      m_est.state = State::kTracking;
      m_trackingSince = m_est.frame;
    } else {
      return m_est;
    }
  } else {
    computeCosts();
    m_exec->run(static_cast<int>(m_odtw.size()), &Tracker::stepTask, this);
    for (std::size_t i = 0; i < m_odtw.size(); ++i)
      if (m_odtw[i]->started()) m_sum[i] += m_odtw[i]->localCost();
    if (scanDone) {
      considerCandidates(m_estimator.candidates(), false);
      confirm(m_estimator.candidates(), double(m_mergeFrames));
    }
    // ... not over a quiet second: a pp passage matches the rehearsal's silences and its quiet
    // ending at no cost (Chopin's Berceuse).
    if (shortDone && shortSounding && inTrouble()) {
      considerCandidates(m_shortEstimator.candidates(), true);
      confirm(m_shortEstimator.candidates(), m_shortConfirmFrames);
    }
    if (anchoredDone && shortSounding && inTrouble()) {
      considerCandidates(m_anchoredEstimator.candidates(), true, true);
      confirm(m_anchoredEstimator.candidates(), m_shortConfirmFrames);
    }
    decide();
    if (m_cfg.anchoredScan) updateAnchor();
  }
  const auto& chosen = *m_odtw[static_cast<std::size_t>(std::max(0, m_chosen))];
  const auto rows = m_piece.rehearsal.rows;
  const auto predicted = static_cast<std::size_t>(std::clamp(std::lround(m_model.predicted()), 0L, long(rows) - 1));
  const int dims = static_cast<int>(m_piece.rehearsal.cols);
  double modelCost = frameCost(m_frame.data(), m_ref + predicted * static_cast<std::size_t>(dims), dims);
  if (!m_violinQ.empty())
    modelCost = std::min(modelCost, frameCost(m_frame.data(), m_piece.withViolin.row(predicted), dims) + m_cfg.violinReferencePenalty);
  // An onset the chosen tracker has not matched yet (its local cost far above its recent cost:
  // it is still on the frames before it) says nothing about where it is.
  double onset = onsetStrength();
  if (m_cfg.tempo.staleCost > 0 && chosen.localCost() > chosen.recentCost() + m_cfg.tempo.staleCost) onset = 0.0;
  // ... nor does a path that turns back.
  if (m_backward.update(m_chosen, double(chosen.position()))) onset = 0.0;
  // ... nor one where the reference has none near the tracker's place.
  if (!m_refOnset.empty())
    onset *= m_cfg.tempo.referenceOnsetFloor + (1.0 - m_cfg.tempo.referenceOnsetFloor) * atRow(m_refOnset, chosen.position());
  // A rest in both says nothing about where in it the pianist is (coastInRests). The live's
  // level, not its features: after the noise floor's subtraction a hall's rest still holds its
  // tail, and the features' own silence test missed the adagio's rests in the hall.
  const bool coast = !m_refSilent.empty() && m_est.state == State::kTracking &&
                     !sounding && m_refSilent[predicted] != 0;
  m_model.update(double(chosen.position()), onset, chosen.localCost(), modelCost, coast);
  m_est.chosen = m_chosen;
  // A front end that looks ahead delays every frame by delayFrames(), and every frame's content
  // is centred half a window before its stamp: the position found is where the pianist was that
  // long ago, so it is carried forward at the tempo (the rehearsal's frames were delayed alike,
  // which cancels the delay at the rehearsal's own tempo).
  const double ahead = (m_model.tempo() - 1.0) * (m_features.delayFrames() + m_windowDelayFrames);
  const double found = (m_model.position() + 1 + ahead) * hopS;
  m_est.rehearsalS = std::min(ahead != 0.0 ? std::max(0.0, found) : found, m_piece.rehearsal.rows * hopS);
  m_est.cost = chosen.recentCost();
  const auto& map = m_piece.rehearsalToReference;
  m_est.refS = std::max(0.0, map(m_est.rehearsalS));
  m_est.refBeats = std::max(0.0, m_piece.tempo.secondsToBeats(m_est.refS));
  const double h = m_cfg.mapSlopeSeconds;
  const double r0 = std::max(0.0, m_est.rehearsalS - h);
  const double mapSlope = (map(r0 + 2 * h) - map(r0)) / (2 * h);
  m_est.tempoRatio = std::clamp(m_model.currentTempo() * mapSlope, 0.0, 16.0);
  m_est.tempoBpm = std::clamp(m_est.tempoRatio * m_piece.tempo.bpmAtSeconds(m_est.refS), 0.0, 2000.0);
  m_lostFrames = m_est.cost > m_cfg.lostCost ? m_lostFrames + 1 : 0;
  m_est.state = m_lostFrames > m_lostHoldFrames ? State::kLost : State::kTracking;
  m_est.confidence = std::clamp(1.0 - m_est.cost / m_cfg.lostCost, 0.0, 1.0);
  return m_est;
}

}  // namespace tracker
