// The any-time tracker's parts, each on synthetic features (no audio, no threads).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "alloc_counter.hpp"
#include "tracker/detector.hpp"
#include "tracker/estimator.hpp"
#include "tracker/tempo_model.hpp"
#include "tracker/tracker.hpp"

using namespace tracker;

namespace {
// A random "piece" at 22.05 kHz: a tone every `ioiSeconds` (250 ms), so chroma folding has
// content. The same seed gives the same tones at any spacing; each decays in real time.
std::vector<float> tones(unsigned seed, double seconds, double ioiSeconds = 0.25) {
  constexpr int rate = 22050;
  std::mt19937 rng(seed);
  std::vector<float> x(static_cast<std::size_t>(seconds * rate));
  const auto ioi = static_cast<std::size_t>(ioiSeconds * rate);  // 5512 samples at 250 ms
  double f = 220;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (i % ioi == 0) f = 110.0 * std::pow(2.0, (rng() % 36) / 12.0);
    const double env = std::exp(-double(i % ioi) / rate * 6);
    x[i] = static_cast<float>(0.3 * env * (std::sin(2 * M_PI * f * i / rate) + 0.5 * std::sin(4 * M_PI * f * i / rate)));
  }
  return x;
}

// Its real feature vectors.
struct Synthetic {
  FeatureConfig cfg;
  FeatureExtractor fx{cfg};
  std::vector<float> feats;
  std::size_t frames = 0;
  explicit Synthetic(unsigned seed, double seconds) { feats = fx.computeAll(tones(seed, seconds), &frames); }
  const float* row(std::size_t i) const { return &feats[i * fx.dimensions()]; }
};

}  // namespace

TEST(MusicDetector, IgnoresSilenceNoiseAndTuningButFindsTheOpening) {
  Synthetic piece(1, 20.0);
  const int dims = piece.fx.dimensions();
  MusicDetector det(DetectorConfig{}, piece.feats.data(), piece.frames, dims, 0, 0.02);
  // Silence, then hall noise, then a tuning A: 2 s each, through a fresh extractor.
  FeatureExtractor fx(piece.cfg);
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0, 0.02f);
  std::vector<float> hop(441), f(static_cast<std::size_t>(dims));
  double worst = 1.0;
  for (int k = 0; k < 300; ++k) {
    for (int i = 0; i < 441; ++i) {
      const double t = (k * 441 + i) / 22050.0;
      hop[i] = k < 100 ? 0.f : k < 200 ? g(rng) : static_cast<float>(0.2 * std::sin(2 * M_PI * 440 * t));
    }
    const double db = fx.process(hop.data(), f.data());
    EXPECT_FALSE(det.process(f.data(), db)) << "frame " << k << " cost " << det.cost();
    worst = std::min(worst, det.cost());
  }
  std::cout << "detector: best cost on silence, noise and tuning " << worst << "\n";
  bool found = false;
  std::size_t at = 0;
  for (std::size_t i = 0; i < 60 && !found; ++i) {
    found = det.process(piece.row(i), -20);
    at = i;
  }
  std::cout << "detector: cost on the opening " << det.cost() << "\n";
  EXPECT_TRUE(found);
  EXPECT_GE(double(at), 0.5 * double(det.templateEnd()));  // not before half the template was heard
  EXPECT_LE(double(at), double(det.templateEnd()) + 5.0);
}

TEST(MusicDetector, ASqueezedMatchStartsWhereTheRehearsalsTempoPutsIt) {
  // The detector fires on the first complete match under its threshold, and a path through the
  // (2, 1) step squeezes the template's last frames into a few live ones: even at the
  // rehearsal's own tempo it fires before the live has reached the template's end (here after
  // 16 of 25 frames), so the template's end is ahead of the live. The start is therefore the
  // template's first frame plus the live frames the match spans, as at the rehearsal's tempo
  // (Kreutzer b200: 0.25 s ahead otherwise; tracker/README.md, sixteenth session). An opening
  // truly played twice as fast then starts behind by half the template, which the trackers catch
  // up (up to 3 frames a frame).
  Synthetic piece(1, 20.0);
  const int dims = piece.fx.dimensions();
  for (const int stride : {1, 2}) {
    for (const bool squeezed : {true, false}) {
      DetectorConfig cfg;
      cfg.squeezedStart = squeezed;
      MusicDetector det(cfg, piece.feats.data(), piece.frames, dims, 0, 0.02);
      EXPECT_EQ(det.matchFrames(), 0u);
      bool found = false;
      std::size_t live = 0;
      for (; live < 80 && !found; ++live) found = det.process(piece.row(live * static_cast<std::size_t>(stride)), -20);
      ASSERT_TRUE(found) << "stride " << stride;
      const double truth = double((live - 1) * static_cast<std::size_t>(stride));  // the rehearsal frame playing now
      const double start = double(det.startFrame()), end = double(det.templateEnd());
      std::cout << "detector, " << stride << "x" << (squeezed ? "" : ", squeezedStart off") << ": fired after " << live
                << " live frames, the match spans " << det.matchFrames() << " of " << det.templateLength() << ", start "
                << start << ", template end " << end << ", the live at " << truth << "\n";
      EXPECT_LT(det.matchFrames(), det.templateLength());  // squeezed, at either tempo
      if (!squeezed) {
        EXPECT_EQ(start, end);
      } else if (stride == 1) {
        EXPECT_NEAR(start, truth, 2.0);   // the template's end is 9 frames ahead
        EXPECT_GT(end - truth, 5.0);
      } else {
        EXPECT_LT(start, truth);          // behind, by at most half the template
        EXPECT_LE(truth - start, 0.5 * double(det.templateLength()) + 2.0);
      }
      det.reset();
      EXPECT_EQ(det.matchFrames(), 0u);
    }
  }
}

TEST(RoughEstimator, FindsWhereAPassageFromTheMiddleIs) {
  Synthetic piece(3, 120.0);
  EstimatorConfig cfg;
  RoughEstimator est(cfg, piece.fx, piece.feats.data(), piece.frames, piece.fx.dimensions(), 0.02);
  // Live: the piece from 60 s on, played at the rehearsal's tempo.
  const std::size_t start = 3000;
  bool done = false;
  std::size_t t = 0;
  for (; t < 1000 && !done; ++t) done = est.process(piece.row(start + t));
  ASSERT_TRUE(done);
  ASSERT_FALSE(est.candidates().empty());
  const auto& best = est.candidates().front();
  EXPECT_NEAR(best.rehearsalFrame, double(start + t), 15.0);  // within 0.3 s
  EXPECT_NEAR(best.tempo, 1.0, 0.25);
  // Per-frame work is bounded and allocation-free after warm-up.
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t k = 0; k < 200; ++k) est.process(piece.row(start + t + k));
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

TEST(RoughEstimator, ItsScanIsTheTextbookSubsequenceDtw) {
  // The scan runs its columns as wavefronts of four (and the rest one by one) and caches local
  // costs between scans. Its best end must be the one a plain column-by-column subsequence DTW
  // over the same low-resolution frames finds, with the very same cost (the same operations in
  // the same order), for rehearsal lengths that leave a partial block in every frame's slice.
  for (const double seconds : {60.0, 61.3}) {
    Synthetic piece(4, seconds);
    EstimatorConfig cfg;
    RoughEstimator est(cfg, piece.fx, piece.feats.data(), piece.frames, piece.fx.dimensions(), 0.02);
    ChromaProjector proj(piece.fx);
    constexpr int K = ChromaProjector::kDims;
    const std::size_t pool = static_cast<std::size_t>(cfg.poolFrames);
    const std::size_t n = piece.frames / pool;
    std::vector<float> ref(n * K, 0.f);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < pool; ++k) proj.accumulate(piece.row(i * pool + k), &ref[i * K]);
      ChromaProjector::normalise(&ref[i * K]);
    }
    // Live: from 20 s on; two scans, so the second one reads the cache.
    const std::size_t start = 1000;
    std::size_t t = 0, scans = 0;
    for (; t < 2000 && scans < 2; ++t) scans += est.process(piece.row(start + t)) ? 1 : 0;
    ASSERT_EQ(scans, 2u);
    // The second scan's window: the 40 low frames completed when it started. A scan runs in the
    // 25 calls of an interval (the one that takes the snapshot and 24 more), so that was 24
    // live frames ago, and its candidates are extrapolated by those 24 frames.
    const std::size_t q = 40, scanFrames = 24;
    const std::size_t lastLow = (t - scanFrames) / pool;  // low frames completed at the snapshot
    std::vector<float> query(q * K, 0.f);
    for (std::size_t i = 0; i < q; ++i) {
      const std::size_t low = lastLow - q + i;
      for (std::size_t k = 0; k < pool; ++k) proj.accumulate(piece.row(start + low * pool + k), &query[i * K]);
      ChromaProjector::normalise(&query[i * K]);
    }
    std::vector<double> D(q), L(q), pD(q), pL(q);
    std::vector<int> S(q), pS(q);
    double best = 2.0;
    std::size_t at = 0;
    int bestStart = 0;
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t i = 0; i < q; ++i) {
        const double d = std::clamp(1.0 - double(dot(&query[i * K], &ref[j * K], K)), 0.0, 1.0);
        if (i == 0) {
          D[0] = d, L[0] = 1, S[0] = int(j);
          continue;
        }
        double bd = j > 0 ? pD[i - 1] + 2 * d : 1e300, bl = j > 0 ? pL[i - 1] + 2 : 0;
        int bs = j > 0 ? pS[i - 1] : 0;
        if (D[i - 1] + d < bd) bd = D[i - 1] + d, bl = L[i - 1] + 1, bs = S[i - 1];
        if (j > 0 && pD[i] + d < bd) bd = pD[i] + d, bl = pL[i] + 1, bs = pS[i];
        D[i] = bd, L[i] = bl, S[i] = bs;
      }
      if (D[q - 1] / L[q - 1] < best) best = D[q - 1] / L[q - 1], at = j, bestStart = S[q - 1];
      std::swap(D, pD), std::swap(L, pL), std::swap(S, pS);
    }
    ASSERT_FALSE(est.candidates().empty());
    const auto& c = est.candidates().front();
    EXPECT_EQ(c.cost, best) << seconds << " s";
    const double tempo = std::clamp((double(at) - bestStart + 1) / double(q), 0.33, 3.0);
    EXPECT_EQ(c.tempo, tempo);
    EXPECT_DOUBLE_EQ(c.rehearsalFrame, double((at + 1) * pool) + double(scanFrames) * tempo);
  }
}

TEST(TempoModel, KeepsTheTempoThroughAHeldChord) {
  TempoModel m(TempoModelConfig{}, 0.02);
  m.reset(0, 1.0);
  // 4 s of clear onsets at tempo 0.8 (rehearsal frames per live frame).
  double truth = 0;
  for (int i = 0; i < 200; ++i) {
    truth += 0.8;
    m.update(truth, 1.0, 0.1, 0.1);
  }
  EXPECT_NEAR(m.tempo(), 0.8, 0.03);
  // A 2 s held chord: the tracker's position sticks, no onsets, and the audio matches the stuck
  // place no better than the model's own: the model goes on at the tempo.
  const double stuck = truth;
  for (int i = 0; i < 100; ++i) {
    truth += 0.8;
    m.update(stuck, 0.0, 0.2, 0.2);
  }
  EXPECT_NEAR(m.position(), truth, 8.0);
}

namespace {
// From a reset at tempo 1.0: `frames` frames of a take at `tempo`, the tracker on the music and
// a matched onset every 0.5 s. Returns the take's position (frames).
double matchedOnsets(TempoModel& m, double tempo, int frames) {
  m.reset(0, 1.0);
  double truth = 0;
  for (int i = 0; i < frames; ++i) {
    truth += tempo;
    m.update(truth, i % 25 == 0 ? 1.0 : 0.0, 0.1, 0.1);
  }
  return truth;
}
// An accelerando 0.85 -> 1.0 over 10 s (the loopback test's), onsets every 0.25 s: the largest
// relative error of the model's slope (or, `carried`, of its current tempo) once the windows
// are full.
double accelerandoTempoError(const TempoModelConfig& cfg, bool carried) {
  TempoModel m(cfg, 0.02);
  m.reset(0, 0.85);
  double pos = 0, worst = 0;
  for (int i = 0; i < 500; ++i) {
    const double tempo = 0.85 + 0.15 * std::min(1.0, i / 500.0);
    pos += tempo;
    m.update(pos, i % 12 == 0 ? 1.0 : 0.0, 0.1, 0.1);
    if (i >= 350) worst = std::max(worst, std::abs((carried ? m.currentTempo() : m.tempo()) - tempo) / tempo);
  }
  return worst;
}
}  // namespace

TEST(TempoModel, WithNewsShareAStallOnAnOnsetsMemoryDoesNotDragThePosition) {
  // Onsets every 0.5 s at tempo 1, matched; then the tracker stalls for 0.3 s on a chord whose
  // onset memory (a hall's tail) keeps the weight at 0.9 -> 0.6. The plain weight pulls the
  // model toward the stall on every one of those frames; the news share pulls on the rise only.
  auto run = [](double newsShare) {
    TempoModelConfig cfg;
    cfg.newsShare = newsShare;
    TempoModel m(cfg, 0.02);
    double truth = matchedOnsets(m, 1.0, 200);
    const double stall = truth + 1.0;
    m.update(truth += 1.0, 1.0, 0.1, 0.1);  // the chord's onset, matched
    for (int k = 0; k < 15; ++k) {
      truth += 1.0;
      m.update(stall, 0.9 - 0.02 * k, 0.1, 0.2);  // the tracker stays, the memory decays
    }
    return truth - m.position();  // frames behind the music
  };
  const double plain = run(0.0), news = run(0.8);
  std::cout << "stall on an onset's memory: " << plain << " frames behind with the plain weight, " << news
            << " with the news share\n";
  EXPECT_GT(plain, 5.0);
  EXPECT_LT(news, 0.5 * plain);
}

TEST(TempoModel, ARestInBothIsCoastedAtTheTempoNotPulledTowardAStalledPath) {
  // Onsets every 0.5 s at tempo 1.03, matched; then 4 s of a rest in both, in which the path
  // stalls at the rest's start (silence matches silence anywhere) and the model's place costs a
  // little more than the path's. Pulled, the model falls behind; coasting, it keeps the tempo.
  auto run = [](bool coast) {
    TempoModel m(TempoModelConfig{}, 0.02);
    double truth = matchedOnsets(m, 1.03, 300);
    const double tempo = m.tempo(), stall = truth;
    for (int k = 0; k < 200; ++k) {
      truth += 1.03;
      m.update(stall, 0.0, 0.05, 0.15, coast);  // the model's frame costs more: evidence 1
    }
    EXPECT_NEAR(m.tempo(), tempo, 1e-12) << "a rest gives the regression no point";
    return truth - m.position();  // frames behind the music
  };
  const double pulled = run(false), coasted = run(true);
  std::cout << "after a 4 s rest in both: " << pulled << " frames behind pulled, " << coasted << " coasted\n";
  EXPECT_GT(pulled, 10.0);
  EXPECT_LT(std::abs(coasted), 3.0);
}

TEST(TempoModel, ASlopeFromTwoWeakClustersIsShrunkTowardTheLongerWindowsTempo) {
  // 12 s at tempo 1 with a matched onset every 0.5 s; then sparse music: a matched onset every
  // 2 s, and two clusters of weak onsets, one where the tracker lags 10 frames behind (a stall)
  // and one 1.2 s later where it runs 10 frames ahead. Within the regression's 4 s the clusters
  // outweigh the sparse onsets and tilt the slope by 18%; the 8 s window still has the steady
  // evidence, though the clusters are half its weight too, so the shrinking takes off a third.
  auto run = [](double priorWindowSeconds) {
    TempoModelConfig cfg;
    cfg.priorWindowSeconds = priorWindowSeconds;
    TempoModel m(cfg, 0.02);
    double truth = matchedOnsets(m, 1.0, 600);
    double worst = 0;
    for (int k = 0; k < 400; ++k) {
      truth += 1.0;
      const bool stall = k >= 150 && k < 160, ahead = k >= 210 && k < 220;
      const double onset = stall || ahead ? 0.7 : k % 100 == 0 ? 1.0 : 0.0;
      m.update(stall ? truth - 10 : ahead ? truth + 10 : truth, onset, 0.1, 0.1);
      worst = std::max(worst, std::abs(m.tempo() - 1.0));
    }
    return worst;
  };
  const double plain = run(0.0), shrunk = run(TempoModelConfig{}.priorWindowSeconds);
  std::cout << "two weak clusters in sparse music: the tempo off by up to " << 100 * plain
            << "% from the regression's window alone, " << 100 * shrunk << "% shrunk toward the longer one's\n";
  EXPECT_GT(TempoModelConfig{}.priorWindowSeconds, TempoModelConfig{}.tempoWindowSeconds) << "on by default";
  EXPECT_GT(plain, 0.1);
  EXPECT_LT(shrunk, 0.75 * plain);
  // Where onsets are plenty the shrinking costs little: an accelerando 0.85 -> 1.0 over 10 s
  // with an onset every 0.25 s, whose slope lags anyway (the test below).
  TempoModelConfig alone;
  alone.priorWindowSeconds = 0;
  const double own = accelerandoTempoError(alone, false), withPrior = accelerandoTempoError(TempoModelConfig{}, false);
  std::cout << "accelerando: the slope lags by " << 100 * own << "% alone, " << 100 * withPrior << "% shrunk\n";
  EXPECT_LT(withPrior - own, 0.01);
}

TEST(TempoModel, CarriesAnAccelerandosTempoToNowInsteadOfHalfAWindowAgo) {
  // An accelerando 0.85 -> 1.0 over 10 s (the loopback test's), onsets every 0.25 s; the
  // regression's slope alone is the tempo of about 2 s ago.
  auto run = [](double accelerationSeconds) {
    TempoModelConfig cfg;
    cfg.accelerationSeconds = accelerationSeconds;
    cfg.priorWindowSeconds = 0;  // the slope alone (the prior adds its own lag: the test above)
    return accelerandoTempoError(cfg, true);
  };
  const double slope = run(0.0), carried = run(2.0);
  std::cout << "accelerando: tempo error " << 100 * slope << "% by the slope, " << 100 * carried << "% carried\n";
  EXPECT_GT(slope, 0.02);
  EXPECT_LT(carried, 0.006);
  // A steady tempo gains nothing and loses nothing.
  TempoModel m(TempoModelConfig{}, 0.02);
  m.reset(0, 1.0);
  double pos = 0;
  for (int i = 0; i < 500; ++i) m.update(pos += 0.9, i % 12 == 0 ? 1.0 : 0.0, 0.1, 0.1);
  EXPECT_NEAR(m.currentTempo(), 0.9, 1e-6);
  EXPECT_NEAR(m.tempo(), 0.9, 1e-6);
}

TEST(TempoModel, JumpsWhenTheEvidenceBacksALargeDisagreement) {
  TempoModel m(TempoModelConfig{}, 0.02);
  m.reset(1000, 1.0);
  // The tracker now says 500 (a restart) and the audio agrees with it far better.
  for (int i = 0; i < 30; ++i) m.update(500 + i, 1.0, 0.1, 0.6);
  EXPECT_NEAR(m.position(), 529, 3.0);
  // Without evidence (the audio fits the model as well), the same disagreement does not jump.
  TempoModel n(TempoModelConfig{}, 0.02);
  n.reset(1000, 1.0);
  for (int i = 0; i < 30; ++i) n.update(500 + i, 1.0, 0.3, 0.3);
  EXPECT_GT(n.position(), 1000);
}

namespace {
// A tracker on a synthetic piece whose ending repeats its opening: rehearsal = A' B A, where A'
// is the opening A played softer over a little noise, so the live opening A matches the
// rehearsal's ending better than its own opening (as a quiet opening matched the quiet end of
// Chopin's Berceuse). The music detector is off, so tracking starts from the rough estimator.
struct RepeatedOpening {
  std::vector<float> a = tones(11, 10.0), b = tones(12, 40.0);
  Piece piece;
  RepeatedOpening() {
    std::mt19937 rng(7);
    std::normal_distribution<float> noise(0.f, 0.003f);
    std::vector<float> reh;
    for (float x : a) reh.push_back(0.6f * x + noise(rng));
    reh.insert(reh.end(), b.begin(), b.end());
    reh.insert(reh.end(), a.begin(), a.end());
    reh.insert(reh.end(), 22050, 0.f);
    FeatureExtractor fx(piece.features);
    piece.rehearsal.cols = static_cast<std::size_t>(fx.dimensions());
    piece.rehearsal.data = fx.computeAll(reh, &piece.rehearsal.rows);
    piece.rehearsalToReference = duet::MonotoneMap({{0.0, 0.0}, {1000.0, 1000.0}});
  }
  // Where the tracker is 3 s after it started (rehearsal seconds), the live being `live`.
  double positionAfterStart(const std::vector<float>& live, double startPriorSeconds) const {
    TrackerConfig cfg;
    cfg.detector.threshold = 0;  // never: the estimator starts tracking
    cfg.decision.startPriorSeconds = startPriorSeconds;
    Tracker trk(cfg, piece);
    double startedAt = -1;
    for (std::size_t pos = 0; pos + 441 <= live.size(); pos += 441) {
      const auto& e = trk.process(&live[pos]);
      if (e.state == State::kWaiting) continue;
      if (startedAt < 0) startedAt = e.liveS;
      if (e.liveS >= startedAt + 3.0) return e.rehearsalS;
    }
    return -1;
  }
};
}  // namespace

TEST(Tracker, StartsAtTheOpeningUnlessTheMusicSaysOtherwise) {
  const RepeatedOpening p;
  // Live: 1 s of silence, then the opening A and on into B.
  std::vector<float> live(22050, 0.f);
  live.insert(live.end(), p.a.begin(), p.a.end());
  live.insert(live.end(), p.b.begin(), p.b.begin() + 10 * 22050);
  const double truthOffset = -1.0;  // rehearsal second = live second - 1 while in A
  // Without the prior the better match at the end wins (so this case tests something) ...
  const double noPrior = p.positionAfterStart(live, 0.0);
  std::cout << "start prior: without it the tracker is at " << noPrior << " s\n";
  EXPECT_GT(noPrior, 50.0);
  // ... with it, tracking starts at the opening and stays there.
  double live3 = -1;
  {
    TrackerConfig cfg;
    cfg.detector.threshold = 0;
    Tracker trk(cfg, p.piece);
    double startedAt = -1;
    for (std::size_t pos = 0; pos + 441 <= live.size(); pos += 441) {
      const auto& e = trk.process(&live[pos]);
      if (e.state == State::kWaiting) continue;
      if (startedAt < 0) startedAt = e.liveS;
      if (e.liveS >= startedAt + 3.0 && live3 < 0) {
        live3 = e.liveS;
        std::cout << "start prior: with it the tracker is at " << e.rehearsalS << " s, truth " << e.liveS + truthOffset << " s\n";
        EXPECT_NEAR(e.rehearsalS, e.liveS + truthOffset, 0.3);
      }
      if (e.liveS > 11.0 && e.liveS < 20.0) {
        EXPECT_NEAR(e.rehearsalS, e.liveS + truthOffset, 0.5) << "live " << e.liveS;
      }
    }
  }
  EXPECT_GT(live3, 0.0);
}

TEST(Tracker, StillStartsWhereThePianistBeginsInTheMiddle) {
  const RepeatedOpening p;
  // Live: 1 s of silence, then B from its 20th second: rehearsal 30 s on, far from the opening.
  std::vector<float> live(22050, 0.f);
  live.insert(live.end(), p.b.begin() + 20 * 22050, p.b.begin() + 36 * 22050);
  const double at = p.positionAfterStart(live, 8.0);
  std::cout << "start prior: a start in the middle is at " << at << " s 3 s after tracking began\n";
  ASSERT_GT(at, 0.0);
  // 3 s after the start; the start needs the estimator's 4 s window: truth = 30 + (live - 1).
  EXPECT_GT(at, 33.0);
  EXPECT_LT(at, 40.0);
}

namespace {
// A piece of synthetic tones as the tracker sees it (rehearsal = reference).
Piece tonesPiece(const std::vector<float>& reh) {
  Piece piece;
  FeatureExtractor fx(piece.features);
  piece.rehearsal.cols = static_cast<std::size_t>(fx.dimensions());
  piece.rehearsal.data = fx.computeAll(reh, &piece.rehearsal.rows);
  piece.rehearsalToReference = duet::MonotoneMap({{0.0, 0.0}, {1000.0, 1000.0}});
  return piece;
}
// Seconds from a jump at live second `jumpAt` until the tracker stays within 100 ms of the
// truth (live second + `offset` after the jump) for 2 s; -1: never.
double recoveryAfterJump(const TrackerConfig& cfg, const Piece& piece, const std::vector<float>& live, double jumpAt,
                         double offset, double cueDelay = -1) {
  Tracker trk(cfg, piece);
  double goodSince = -1;
  bool cued = false;
  for (std::size_t pos = 0; pos + 441 <= live.size(); pos += 441) {
    // An operator's cue `cueDelay` after the jump, naming where the pianist went (the reference
    // = the rehearsal here), at the time it is given.
    const double t = double(pos + 441) / 22050;
    if (cueDelay >= 0 && !cued && t > jumpAt + cueDelay) {
      EXPECT_TRUE(trk.cue(jumpAt + offset));
      cued = true;
    }
    const auto& e = trk.process(&live[pos]);
    if (e.liveS <= jumpAt) continue;
    const double truth = e.liveS + offset;
    if (std::getenv("DUET_TEST_DEBUG") && e.frame % 10 == 0 && e.liveS < jumpAt + 5) {
      std::printf("t=%.2f truth=%.2f est=%.2f chosen=%d cost=%.3f lvl=%.0f tempo=%.3f |", e.liveS, truth, e.rehearsalS, e.chosen,
                  e.cost, e.levelDb, e.tempoRatio);
      for (int i = 0; i < trk.trackerCount(); ++i)
        if (trk.odtw(i).started()) std::printf(" [%d] %.2f c=%.3f", i, (trk.odtw(i).position() + 1) * 0.02, trk.odtw(i).recentCost());
      for (const auto* scan : {&trk.shortEstimator(), &trk.anchoredEstimator()}) {
        std::printf(" |");
        for (const auto& c : scan->candidates()) std::printf(" %.2f/%.3f", (c.rehearsalFrame + 1) * 0.02, c.cost);
      }
      std::printf("\n");
    }
    if (std::abs(e.rehearsalS - truth) > 0.1) {
      goodSince = -1;
      continue;
    }
    if (goodSince < 0) goodSince = e.liveS;
    if (e.liveS - goodSince >= 2.0) return goodSince - jumpAt;
  }
  return -1;
}
// Rehearsal: 60 s of tones. Live: its first 30 s, then from its 10th second on again.
double recoveryAfterRestart(const TrackerConfig& cfg) {
  const std::vector<float> reh = tones(21, 60.0);
  std::vector<float> live(reh.begin(), reh.begin() + 30 * 22050);
  live.insert(live.end(), reh.begin() + 10 * 22050, reh.begin() + 50 * 22050);
  return recoveryAfterJump(cfg, tonesPiece(reh), live, 30.0, -20.0);
}
}  // namespace

TEST(Tracker, SameFramesEvidenceFollowsARestartSooner) {
  // After a restart the lost tracker's recent cost is a slow average that still remembers the
  // music before it; over the frames since the right tracker started, the two differ at once.
  TrackerConfig off;
  off.decision.directMargin = 0.0;
  TrackerConfig on = off;
  on.decision.directMargin = 0.1;
  const double slow = recoveryAfterRestart(off), fast = recoveryAfterRestart(on);
  std::cout << "restart: back after " << slow << " s by the recent costs, " << fast << " s with same-frames evidence\n";
  ASSERT_GT(slow, 0.0);
  ASSERT_GT(fast, 0.0);
  EXPECT_LT(fast, slow);
  EXPECT_LT(fast, 4.0);
}

TEST(Tracker, AnOperatorsCueLocksWhereThePianistRestartedAtOnce) {
  // The pianist restarts 20 s back; the operator says so 0.3 s later, naming the place where
  // the restart began (the tracker opens cueSpreadSeconds ahead of it: the pianist is 0.3 s on).
  const std::vector<float> reh = tones(21, 60.0);
  std::vector<float> live(reh.begin(), reh.begin() + 30 * 22050);
  live.insert(live.end(), reh.begin() + 10 * 22050, reh.begin() + 50 * 22050);
  TrackerConfig cfg;
  const double byItself = recoveryAfterJump(cfg, tonesPiece(reh), live, 30.0, -20.0);
  const double cued = recoveryAfterJump(cfg, tonesPiece(reh), live, 30.0, -20.0, 0.3);
  std::cout << "restart: back after " << byItself << " s by itself, " << cued << " s after a cue at 0.3 s\n";
  ASSERT_GT(cued, 0.0);
  EXPECT_LT(cued, 0.3 + 0.5);  // locked within half a second of the cue
  EXPECT_TRUE(byItself < 0 || cued < byItself);
}

TEST(Tracker, ACueOutsideThePieceChangesNothingAndACueWhileWaitingStartsTracking) {
  const std::vector<float> reh = tones(22, 20.0);
  const Piece piece = tonesPiece(reh);
  Tracker trk(TrackerConfig{}, piece);
  std::vector<float> silence(441, 0.0f);
  for (int i = 0; i < 50; ++i) trk.process(silence.data());
  ASSERT_EQ(trk.last().state, State::kWaiting);
  EXPECT_FALSE(trk.cue(-1.0));
  EXPECT_FALSE(trk.cue(std::nan("")));
  EXPECT_FALSE(trk.cue(1e6));
  trk.process(silence.data());
  EXPECT_EQ(trk.last().state, State::kWaiting);
  EXPECT_EQ(trk.cues(), 0u);
  // A cue at 8 s: tracking from there, the music it then hears being the rehearsal's from 8 s.
  ASSERT_TRUE(trk.cue(8.0));
  for (std::size_t pos = 8 * 22050; pos + 441 <= 12 * 22050; pos += 441) trk.process(&reh[pos]);
  EXPECT_EQ(trk.cues(), 1u);
  EXPECT_EQ(trk.last().state, State::kTracking);
  EXPECT_NEAR(trk.last().rehearsalS, 12.0, 0.1);
}

TEST(RoughEstimator, AShortWindowNamesTheNewPlaceASecondAfterASkip) {
  Synthetic piece(7, 90.0);
  const EstimatorConfig longCfg;
  const EstimatorConfig shortCfg = TrackerConfig{}.shortEstimator;  // the tracker's short scan
  RoughEstimator longScan(longCfg, piece.fx, piece.feats.data(), piece.frames, piece.fx.dimensions(), 0.02);
  RoughEstimator shortScan(shortCfg, piece.fx, piece.feats.data(), piece.frames, piece.fx.dimensions(), 0.02);
  // Live: rehearsal frames 0-1499 (30 s), then a skip to frame 3000 (60 s) and on.
  auto liveRow = [&](std::size_t t) { return piece.row(t < 1500 ? t : t + 1500); };
  double shortFound = -1, longFound = -1;
  for (std::size_t t = 0; t < 2000; ++t) {
    const bool l = longScan.process(liveRow(t)), s = shortScan.process(liveRow(t));
    if (t < 1500) continue;
    const double truth = double(t + 1500);
    auto near = [&](const RoughEstimator& e) {
      return !e.candidates().empty() && std::abs(e.candidates().front().rehearsalFrame - truth) <= 15.0;
    };
    if (s && shortFound < 0 && near(shortScan)) shortFound = double(t - 1500) * 0.02;
    if (l && longFound < 0 && near(longScan)) longFound = double(t - 1500) * 0.02;
  }
  std::cout << "skip: the short scan's best candidate is right " << shortFound << " s after it, the long scan's "
            << longFound << " s\n";
  ASSERT_GT(shortFound, 0.0);
  EXPECT_LE(shortFound, 1.5);
  EXPECT_TRUE(longFound < 0 || shortFound < longFound);
  // Bounded, allocation-free per frame.
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t k = 0; k < 200; ++k) shortScan.process(piece.row(2000 + k));
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

TEST(RoughEstimator, AScanOverFewerRowsIsTheScanOfAShorterWindow) {
  // The anchored scan matches the newest `rows` low frames of its 4 s window: each of its scans
  // must equal, to the bit, the scan of an estimator whose whole window is that long (the same
  // snapshot frames, the same cached local costs), and with 0 rows no scan starts.
  Synthetic piece(8, 60.0);
  EstimatorConfig shortCfg;
  shortCfg.windowSeconds = 1.0;
  shortCfg.intervalSeconds = 0.25;
  EstimatorConfig longCfg = shortCfg;
  longCfg.windowSeconds = 4.0;
  const int dims = piece.fx.dimensions();
  RoughEstimator fixed(shortCfg, piece.fx, piece.feats.data(), piece.frames, dims, 0.02);
  RoughEstimator rows(longCfg, piece.fx, piece.feats.data(), piece.frames, dims, 0.02);
  RoughEstimator none(longCfg, piece.fx, piece.feats.data(), piece.frames, dims, 0.02);
  rows.setQueryRows(10);
  none.setQueryRows(0);
  std::size_t scans = 0;
  for (std::size_t t = 0; t < 1500; ++t) {
    const float* live = piece.row(500 + t);
    const bool a = fixed.process(live), b = rows.process(live);
    EXPECT_FALSE(none.process(live));
    ASSERT_EQ(a, b) << "frame " << t;
    if (!a) continue;
    ++scans;
    ASSERT_EQ(fixed.candidates().size(), rows.candidates().size());
    for (std::size_t k = 0; k < fixed.candidates().size(); ++k) {
      EXPECT_EQ(fixed.candidates()[k].rehearsalFrame, rows.candidates()[k].rehearsalFrame);
      EXPECT_EQ(fixed.candidates()[k].cost, rows.candidates()[k].cost);
      EXPECT_EQ(fixed.candidates()[k].tempo, rows.candidates()[k].tempo);
    }
  }
  EXPECT_GT(scans, 100u);
  // Out-of-range requests are clamped to [4, the window].
  rows.setQueryRows(1000);
  for (std::size_t t = 0; t < 200; ++t) rows.process(piece.row(2000 + t));
}

namespace {
// Rehearsal: 80 s of tones. Live: its first 30 s, 0.5 s of silence, then from its 55th second
// on: the pianist stopped and went on further in the piece.
double recoveryAfterASkipWithAPause(const TrackerConfig& cfg, double to = 55.0) {
  const std::vector<float> reh = tones(31, 80.0);
  std::vector<float> live(reh.begin(), reh.begin() + 30 * 22050);
  live.insert(live.end(), 22050 / 2, 0.f);
  const auto from = static_cast<std::ptrdiff_t>(to * 22050);
  live.insert(live.end(), reh.begin() + from, reh.begin() + from + 20 * 22050);
  return recoveryAfterJump(cfg, tonesPiece(reh), live, 30.5, to - 30.5);
}
}  // namespace

TEST(Tracker, TheAnchoredScanFollowsASkipSooner) {
  // After a pause and a skip the short scan's fixed second holds the pause and the music before
  // it for a while; the anchored scan matches the music since the pause only. Five skips, to
  // five places. Whether a young tracker at the wrong place holds the slot the right candidate
  // needs was a detail a 0.2% change of the tempo flipped (the skip to 55 s: back after 1.7 or
  // 2.6 s) until it yields to a candidate far cheaper than its own start (yieldStartShare:
  // 1.46 s). The test asks for each: none later, each within 2 s, and 1.5 s sooner in all.
  TrackerConfig off;
  off.anchoredScan = false;
  const TrackerConfig on;
  ASSERT_TRUE(on.anchoredScan);
  double slow = 0, fast = 0;
  for (const double to : {54.0, 54.5, 55.0, 55.5, 56.0}) {
    const double s = recoveryAfterASkipWithAPause(off, to), f = recoveryAfterASkipWithAPause(on, to);
    std::cout << "skip to " << to << " s after a pause: back after " << s << " s without the anchored scan, " << f
              << " s with it\n";
    ASSERT_GT(f, 0.0);
    EXPECT_LE(f, 2.0);
    EXPECT_LE(f, (s < 0 ? 1e9 : s) + 0.05) << "the skip to " << to << " s";
    slow += s < 0 ? 20.0 : s;
    fast += f;
  }
  EXPECT_LT(fast, slow - 1.5);
}

#include <filesystem>
#include <fstream>
#include <iterator>
#include <unistd.h>

#include "common/audio_file.hpp"
#include "tracker/io/runner.hpp"

TEST(Runner, OfflineFromTheDecodingThreadEqualsOfflineFromMemory) {
  // duet-tracker --offline decodes on a second thread while it tracks: its trace must be the
  // one of the same samples read whole first, lead-in included.
  namespace fs = std::filesystem;
  const RepeatedOpening p;
  const fs::path dir = fs::temp_directory_path() / ("duet-runner-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  duet::audio::Buffer b;
  b.sampleRate = 48000;
  b.channels = 2;
  const auto a48 = duet::audio::resample(p.a, 22050, 48000);
  for (float x : a48) {
    b.samples.push_back(x);
    b.samples.push_back(0.5f * x);
  }
  duet::audio::write(dir / "live.wav", b, duet::audio::SampleFormat::kFloat);
  const std::size_t leadIn = 22050 / 2;
  std::atomic<bool> stop{false};
  auto trace = [&](bool streamed) {
    const fs::path out = dir / (streamed ? "streamed.csv" : "memory.csv");
    {
      Tracker trk(TrackerConfig{}, p.piece);
      tracker::io::TraceWriter w(out);
      tracker::io::Runner runner(trk, &w, nullptr);
      if (streamed) {
        duet::audio::MonoReader reader(dir / "live.wav", 22050);
        const auto stats = runner.runOffline(reader, leadIn, stop);
        EXPECT_GT(stats.frames, 400u);
      } else {
        auto samples = duet::audio::readMono(dir / "live.wav", 22050);
        samples.insert(samples.begin(), leadIn, 0.f);
        runner.runOffline(samples, stop);
      }
    }
    std::ifstream in(out);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string memory = trace(false), streamed = trace(true);
  EXPECT_GT(memory.size(), 10000u);
  EXPECT_EQ(memory, streamed);
  fs::remove_all(dir);
}

namespace {
// The median of (reported - true rehearsal position) in ms, over frames from 5 s on, the live
// playing the rehearsal's tones `factor` times as fast after a second of silence.
double signedErrorMs(double factor, const TrackerConfig& cfg) {
  const Piece piece = tonesPiece(tones(21, 40.0));
  std::vector<float> live(22050, 0.f);
  const auto played = tones(21, 30.0 / factor, 0.25 / factor);
  live.insert(live.end(), played.begin(), played.end());
  Tracker trk(cfg, piece);
  std::vector<double> err;
  for (std::size_t pos = 0; pos + 441 <= live.size(); pos += 441) {
    const auto& e = trk.process(&live[pos]);
    if (e.state != State::kWaiting && e.liveS >= 5.0) err.push_back(1000.0 * (e.rehearsalS - (e.liveS - 1.0) * factor));
  }
  if (err.size() < 100) return 1e9;
  std::nth_element(err.begin(), err.begin() + long(err.size() / 2), err.end());
  return err[err.size() / 2];
}
}  // namespace

TEST(Tracker, ThePositionHasNoTempoBiasFromTheWindowsCentre) {
  // A frame holds what sounded half a window (46 ms) before its stamp, live as in the rehearsal:
  // matched content at 0.7x the rehearsal's tempo put the position about (1 - 0.7) x 46 ms
  // ahead, at 1.3x about 0.3 x 46 ms behind. windowDelayShare carries the half window forward
  // at the tempo: what depends on the tempo goes. A few ms ahead at both tempi is left (it is
  // not the window's: measured, not explained).
  TrackerConfig before;
  before.windowDelayShare = 0;
  const TrackerConfig now;
  ASSERT_GT(now.windowDelayShare, 0.5);
  const double bSlow = signedErrorMs(0.7, before), nSlow = signedErrorMs(0.7, now);
  const double bFast = signedErrorMs(1.3, before), nFast = signedErrorMs(1.3, now);
  std::cout << "median signed error without the window's delay / with it: at 0.7x " << bSlow << " / " << nSlow
            << " ms, at 1.3x " << bFast << " / " << nFast << " ms\n";
  EXPECT_GT(bSlow - bFast, 15.0);  // the tempo-dependent bias this removes is there
  EXPECT_LT(std::abs(nSlow - nFast), 0.4 * (bSlow - bFast));
  EXPECT_LT(std::abs(nSlow), 0.5 * std::abs(bSlow));
  EXPECT_LT(std::max(std::abs(nSlow), std::abs(nFast)), 10.0);
}
