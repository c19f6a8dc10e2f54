#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <cstdio>
#include <random>

#include "alloc_counter.hpp"
#include "common/error.hpp"
#include "tracker/dtw.hpp"
#include "tracker/features.hpp"
#include "tracker/odtw.hpp"

using namespace tracker;

namespace {
std::vector<float> tone(double hz, double seconds, int rate = 22050, double amp = 0.3) {
  std::vector<float> x(static_cast<std::size_t>(seconds * rate));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(amp * std::sin(2 * M_PI * hz * i / rate));
  return x;
}

// A smooth random walk of unit vectors: neighbours are similar, distant frames are not.
std::vector<float> randomWalk(std::size_t n, int dims, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1);
  std::vector<float> out(n * dims);
  std::vector<float> v(dims);
  for (auto& x : v) x = g(rng);
  for (std::size_t i = 0; i < n; ++i) {
    for (auto& x : v) x = 0.8f * x + 0.6f * g(rng);
    double norm = 0;
    for (float x : v) norm += x * x;
    for (int d = 0; d < dims; ++d) out[i * dims + d] = static_cast<float>(v[d] / std::sqrt(norm));
  }
  return out;
}
// A take of `ref` at `slope` rehearsal frames per live frame up to rehearsal frame `end`, each
// frame the nearest reference frame plus gaussian noise (renormalised); truth gets the positions.
std::vector<float> noisyTake(const std::vector<float>& ref, int dims, double slope, double end, float noise,
                             unsigned seed, std::vector<double>* truth) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1);
  std::vector<float> live, v(dims);
  for (double pos = 0; pos < end; pos += slope) {
    truth->push_back(pos);
    const float* r = &ref[static_cast<std::size_t>(std::lround(pos)) * dims];
    double norm = 0;
    for (int d = 0; d < dims; ++d) norm += (v[d] = r[d] + noise * g(rng)) * v[d];
    for (int d = 0; d < dims; ++d) live.push_back(static_cast<float>(v[d] / std::sqrt(norm)));
  }
  return live;
}
}  // namespace

TEST(Features, SilenceIsTheSilenceVector) {
  FeatureConfig cfg;
  FeatureExtractor fx(cfg);
  std::vector<float> hop(cfg.hopSamples, 0.0f), f(fx.dimensions());
  double db = 0;
  for (int i = 0; i < 10; ++i) db = fx.process(hop.data(), f.data());
  EXPECT_LT(db, -100);
  for (int b = 0; b < fx.bins(); ++b) EXPECT_EQ(f[b], 0.0f);
  double norm = 0;
  for (float x : f) norm += x * x;
  EXPECT_NEAR(norm, 1.0, 1e-5);
  EXPECT_NEAR(frameCost(f.data(), f.data(), fx.dimensions()), 0.0, 1e-5);
}

TEST(Features, ToneLandsInItsSemitoneBinAndOnsetsFade) {
  FeatureConfig cfg;
  FeatureExtractor fx(cfg);
  // spectrum, onsets, chroma (each + 1), then the embedding
  EXPECT_EQ(fx.embeddingOffset(), 2 * (fx.bins() + 1) + 13);
  EXPECT_GT(fx.dimensions(), fx.embeddingOffset());
  const auto x = tone(880.0, 1.0);
  std::vector<float> f(fx.dimensions());
  std::vector<std::vector<float>> frames;
  for (std::size_t pos = 0; pos + cfg.hopSamples <= x.size(); pos += cfg.hopSamples) {
    fx.process(&x[pos], f.data());
    frames.push_back(f);
  }
  // Steady state: the strongest spectrum bin is 880 Hz = 12 semitones above 440 (bins above
  // 370 Hz are semitones).
  const auto& steady = frames.back();
  const int peak = static_cast<int>(std::max_element(steady.begin(), steady.begin() + fx.bins()) - steady.begin());
  const int linearBins = static_cast<int>(std::floor(370.0 / (22050.0 / 2048)));
  EXPECT_EQ(peak, linearBins + static_cast<int>(std::lround(12 * std::log2(880.0 / 370.0))));
  // The onset part is strong at the start and gone in the steady state.
  auto onsetEnergy = [&](const std::vector<float>& v) {
    double e = 0;
    for (int b = fx.bins() + 1; b < 2 * fx.bins() + 1; ++b) e += v[b] * v[b];
    return e;
  };
  EXPECT_GT(onsetEnergy(frames[1]), 0.2);
  EXPECT_LT(onsetEnergy(steady), 0.01);
  // A different pitch costs more than the same pitch.
  FeatureExtractor fx2(cfg);
  const auto y = tone(660.0, 1.0);
  std::vector<float> g(fx.dimensions());
  for (std::size_t pos = 0; pos + cfg.hopSamples <= y.size(); pos += cfg.hopSamples) fx2.process(&y[pos], g.data());
  EXPECT_GT(frameCost(steady.data(), g.data(), fx.dimensions()), 0.3);
}

// The onset memory decays in rehearsal time: told the take runs at half the rehearsal's tempo,
// the live side keeps an onset twice as long (in live frames) as at the rehearsal's own tempo.
TEST(Features, OnsetMemoryDecaysInRehearsalTime) {
  FeatureConfig cfg;
  const auto x = tone(880.0, 0.6);
  auto onsetAfter = [&](double ratio, int frame) {
    FeatureExtractor fx(cfg);
    fx.setTempo(ratio);
    std::vector<float> f(fx.dimensions());
    int k = 0;
    for (std::size_t pos = 0; pos + cfg.hopSamples <= x.size() && k <= frame; pos += cfg.hopSamples, ++k)
      fx.process(&x[pos], f.data());
    double e = 0;
    for (int b = fx.bins() + 1; b < 2 * fx.bins() + 1; ++b) e += f[b] * f[b];
    return e;
  };
  // 0.3 s after the onset: at the rehearsal's tempo the memory has mostly faded, at half tempo
  // it is where the rehearsal's own is after 0.15 s.
  const double slow = onsetAfter(0.5, 16), same = onsetAfter(1.0, 16), early = onsetAfter(1.0, 8);
  std::printf("onset energy at 0.3 s: tempo 0.5 %.3f, tempo 1 %.3f (at 0.15 s: %.3f)\n", slow, same, early);
  EXPECT_GT(slow, 1.5 * same);
  EXPECT_NEAR(slow, early, 0.05);
}

TEST(Features, ProcessDoesNotAllocate) {
  FeatureConfig cfg;
  FeatureExtractor fx(cfg);
  const auto x = tone(440, 0.5);
  std::vector<float> f(fx.dimensions());
  fx.process(x.data(), f.data());
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t pos = 0; pos + cfg.hopSamples <= x.size(); pos += cfg.hopSamples) fx.process(&x[pos], f.data());
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

// The transcription part (basic-pitch's onsets, streamed): every part of a frame comes out
// delayFrames() later, the parts before it exactly as an extractor without it gives them (up to
// their weights), the onset of a plucked A4 lands on its key at its time, and nothing allocates.
TEST(Features, TheTranscriptionPartDelaysEveryPartAlike) {
  FeatureConfig plain;
  plain.embeddingWeight = 0.35;
  plain.onsetWeight = 0.2;
  plain.chromaWeight = 0.1;
  FeatureConfig withT = plain;
  withT.transcriptionWeight = 0.3;
  FeatureExtractor a(plain), b(withT);
  ASSERT_EQ(a.delayFrames(), 0);
  ASSERT_EQ(b.delayFrames(), 10);  // 18 network frames of 256 samples + 2, less half a window
  ASSERT_EQ(b.transcriptionOffset(), a.dimensions());
  ASSERT_EQ(b.dimensions(), a.dimensions() + 89);
  // Silence, then an A4 with six partials from 1.0 s, decaying, then silence.
  std::vector<float> x(static_cast<std::size_t>(3.0 * 22050), 0.f);
  for (std::size_t i = 22050; i < x.size(); ++i) {
    const double t = double(i - 22050) / 22050;
    double v = 0;
    for (int h = 1; h <= 6; ++h) v += std::sin(2 * M_PI * 440 * h * t) / h;
    x[i] = static_cast<float>(0.3 * std::exp(-t / 0.6) * v);
  }
  const int hop = plain.hopSamples, D = b.delayFrames();
  std::vector<float> fa(static_cast<std::size_t>(a.dimensions())), fb(static_cast<std::size_t>(b.dimensions()));
  const std::size_t frames = x.size() / static_cast<std::size_t>(hop), da = static_cast<std::size_t>(a.dimensions());
  std::vector<float> pa(frames * da);  // the plain extractor's frames
  int onsetFrame = -1;
  float best = 0.f;
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t i = 0; (i + 1) * hop <= x.size(); ++i) {
    a.process(&x[i * hop], fa.data());
    b.process(&x[i * hop], fb.data());
    std::copy(fa.begin(), fa.end(), pa.begin() + static_cast<std::ptrdiff_t>(i * da));
    double norm = 0, tnorm = 0;
    for (int d = 0; d < b.dimensions(); ++d) norm += double(fb[d]) * fb[d];
    for (int d = b.transcriptionOffset(); d < b.dimensions(); ++d) tnorm += double(fb[d]) * fb[d];
    ASSERT_NEAR(norm, 1.0, 1e-4);
    ASSERT_NEAR(tnorm, 0.3, 1e-4);
    if (static_cast<int>(i) < D) continue;
    // Each part before the transcription is frame i - D's, in direction.
    const float* q = &pa[(i - static_cast<std::size_t>(D)) * da];
    const int parts[][2] = {{0, a.bins() + 1}, {a.bins() + 1, 2 * (a.bins() + 1)}, {2 * (a.bins() + 1), a.embeddingOffset()},
                            {a.embeddingOffset(), a.dimensions()}};
    for (const auto& p : parts) {
      double ab = 0, aa = 0, bb = 0;
      for (int d = p[0]; d < p[1]; ++d) ab += double(q[d]) * fb[d], aa += double(q[d]) * q[d], bb += double(fb[d]) * fb[d];
      ASSERT_NEAR(ab / std::sqrt(aa * bb), 1.0, 1e-5) << "frame " << i << ", dims " << p[0];
    }
    const float* t = &fb[static_cast<std::size_t>(b.transcriptionOffset())];
    if (t[69 - 21] > best) best = t[69 - 21], onsetFrame = static_cast<int>(i) - D;
  }
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
  // The A4's onset: frame t covers samples up to (t + 1) hops, its window centred 1024 earlier.
  ASSERT_GE(onsetFrame, 0);
  const double at = ((onsetFrame + 1) * hop - plain.windowSamples / 2.0) / 22050;
  EXPECT_NEAR(at, 1.0, 0.04);
  EXPECT_GT(best / std::sqrt(0.3), 0.5);  // most of the part, at the onset
  // Only at 22050 Hz, the model's rate.
  FeatureConfig wrong = withT;
  wrong.sampleRate = 44100;
  wrong.maxHz = 10500;
  EXPECT_THROW(FeatureExtractor{wrong}, duet::Error);
}

TEST(Dtw, SelfAlignmentIsTheDiagonal) {
  const int dims = 12;
  const auto a = randomWalk(1500, dims, 1);
  const auto p = multiscaleDtw(a.data(), 1500, a.data(), 1500, dims);
  ASSERT_EQ(p.points.size(), 1500u);
  for (const auto& [i, j] : p.points) ASSERT_EQ(i, j);
  EXPECT_NEAR(p.meanCost, 0.0, 1e-6);
}

TEST(Dtw, RecoversAKnownWarpInLinearMemory) {
  const int dims = 12;
  const std::size_t n = 6000;
  const auto a = randomWalk(n, dims, 2);
  // b is a slowed by 1.1 with a wobble: b[j] = a[w(j)], w(j) = j / 1.1 + 40 sin(j / 300).
  auto w = [](double j) { return j / 1.1 + 40.0 * std::sin(j / 300.0); };
  std::size_t m = 0;
  while (w(double(m)) < n - 1) ++m;
  std::vector<float> b(m * dims);
  for (std::size_t j = 0; j < m; ++j) {
    const auto i = static_cast<std::size_t>(std::lround(std::clamp(w(double(j)), 0.0, double(n - 1))));
    std::copy(&a[i * dims], &a[i * dims] + dims, &b[j * dims]);
  }
  const auto p = multiscaleDtw(a.data(), n, b.data(), m, dims);
  // Monotone and continuous.
  for (std::size_t k = 1; k < p.points.size(); ++k) {
    ASSERT_GE(p.points[k].first, p.points[k - 1].first);
    ASSERT_GE(p.points[k].second, p.points[k - 1].second);
    ASSERT_LE(p.points[k].first - p.points[k - 1].first + p.points[k].second - p.points[k - 1].second, 2);
  }
  std::size_t good = 0;
  for (const auto& [i, j] : p.points) good += std::abs(i - w(j)) <= 2.0;
  EXPECT_GT(double(good) / p.points.size(), 0.97);
  // Linear memory: the band holds far fewer cells than n * m.
  EXPECT_LT(double(p.cellsVisited), 200.0 * (n + m));
}

TEST(Dtw, MultiscaleMatchesFullDtwOnShortSequences) {
  const int dims = 8;
  const auto a = randomWalk(700, dims, 3);
  const auto b = randomWalk(650, dims, 3);  // same walk start, different length
  DtwConfig fine;
  fine.fullBelow = 10000;  // forces the full matrix
  const auto full = multiscaleDtw(a.data(), 700, b.data(), 650, dims, fine);
  DtwConfig coarse;
  coarse.fullBelow = 50;
  const auto ms = multiscaleDtw(a.data(), 700, b.data(), 650, dims, coarse);
  EXPECT_LE(ms.meanCost, full.meanCost * 1.02 + 1e-9);
  EXPECT_GE(ms.meanCost, full.meanCost - 1e-9);
}

TEST(OnlineDtw, FollowsATempoChangeCausally) {
  const int dims = 12;
  const std::size_t n = 3000;
  const auto ref = randomWalk(n, dims, 4);
  // Live plays the reference at 0.8x for 1000 frames, then 1.25x.
  std::vector<double> truth;
  double pos = 0;
  while (pos < n - 2) {
    truth.push_back(pos);
    pos += pos < 800 ? 0.8 : 1.25;
  }
  OdtwConfig cfg;
  OnlineDtw odtw(cfg, ref.data(), n, dims, 0.02);
  std::size_t within = 0;
  for (std::size_t t = 0; t < truth.size(); ++t) {
    const float* live = &ref[static_cast<std::size_t>(std::lround(truth[t])) * dims];
    if (t == 0) odtw.start(live, 0);
    else odtw.step(live);
    within += std::abs(double(odtw.position()) - truth[t]) <= 2.0;
  }
  EXPECT_GT(double(within) / truth.size(), 0.95);
}

// A fast take of another instrument: every local cost is high (noise on every frame), lowest at
// the truth. The symmetric pattern's D / L weights a vertical step half as much as a diagonal
// one, so while local costs exceed the path's mean a stalled path looks cheaper; the live
// pattern compares whole per-live-frame sums and keeps up.
TEST(OnlineDtw, LiveStepsKeepUpWhereTheSymmetricPatternStalls) {
  const int dims = 12;
  const std::size_t n = 3000;
  const auto ref = randomWalk(n, dims, 6);
  std::vector<double> truth;
  const auto live = noisyTake(ref, dims, 1.3, double(n - 2), 0.45f, 7, &truth);
  auto follow = [&](bool liveSteps) {
    OdtwConfig cfg;
    cfg.liveSteps = liveSteps;
    OnlineDtw odtw(cfg, ref.data(), n, dims, 0.02);
    std::size_t within = 0;
    for (std::size_t t = 0; t < truth.size(); ++t) {
      if (t == 0) odtw.start(&live[0], 0);
      else odtw.step(&live[t * dims]);
      within += std::abs(double(odtw.position()) - truth[t]) <= 3.0;
    }
    return double(within) / truth.size();
  };
  const double withLive = follow(true), withSymmetric = follow(false);
  EXPECT_GT(withLive, 0.9);
  std::printf("within 3 frames: live steps %.3f, symmetric %.3f\n", withLive, withSymmetric);
  EXPECT_GT(withLive, withSymmetric + 0.05) << "live " << withLive << ", symmetric " << withSymmetric;
}

// A slow take (0.7x) with noisy frames: given the tempo, steps of 0 and 1 are free and the path
// keeps the take's slope; told 1x, the step penalties pull it ahead.
TEST(OnlineDtw, StepPenaltiesFollowTheTempo) {
  const int dims = 12;
  const std::size_t n = 3000;
  const auto ref = randomWalk(n, dims, 8);
  std::vector<double> truth;
  const auto live = noisyTake(ref, dims, 0.7, 2000.0, 0.4f, 9, &truth);
  auto follow = [&](double advance) {
    OnlineDtw odtw(OdtwConfig{}, ref.data(), n, dims, 0.02);
    double err = 0;
    for (std::size_t t = 0; t < truth.size(); ++t) {
      if (t == 0) odtw.start(&live[0], 0);
      else odtw.step(&live[t * dims], advance);
      err += std::abs(double(odtw.position()) - truth[t]);
    }
    return err / truth.size();
  };
  const double told = follow(0.7), untold = follow(1.0);
  std::printf("mean error in frames: tempo given %.2f, 1x assumed %.2f\n", told, untold);
  EXPECT_LT(told, 2.0);
  EXPECT_GT(untold, 10 * told);
}

// A start named by a rough estimate is uncertain by a few frames. A path begun ahead of the
// music can only wait for it (each stall penalised, and the music it waits on matches badly);
// with a spread it may begin anywhere near the estimate and is on the music at once.
TEST(OnlineDtw, AStartWithASpreadFindsTheMusicEitherSideOfTheEstimate) {
  const int dims = 12;
  const std::size_t n = 3000;
  const auto ref = randomWalk(n, dims, 10);
  std::vector<double> truth;
  const auto live = noisyTake(ref, dims, 1.0, 1500.0, 0.3f, 11, &truth);
  const std::size_t from = 1000;  // the live starts at rehearsal frame 1000 + truth[0]
  auto meanError = [&](long offset, std::size_t spread) {
    OnlineDtw odtw(OdtwConfig{}, ref.data(), n, dims, 0.02);
    double err = 0;
    std::size_t count = 0;
    for (std::size_t t = 0; t + from < truth.size(); ++t) {
      const float* row = &live[(t + from) * dims];
      if (t == 0) {
        odtw.start(row, static_cast<std::size_t>(long(truth[from]) + offset), 0.5, spread);
        EXPECT_EQ(long(odtw.position()), long(truth[from]) + offset);  // it stays at the start for one frame
      } else {
        odtw.step(row);
      }
      if (t >= 10 && t < 100) {
        err += std::abs(double(odtw.position()) - truth[t + from]);
        ++count;
      }
    }
    return err / double(count);
  };
  for (const long offset : {-12L, 12L}) {
    const double plain = meanError(offset, 0), spread = meanError(offset, 15);
    std::printf("start %+ld frames from the music: mean error over frames 10-99 %.2f without a spread, %.2f with 15\n",
                offset, plain, spread);
    EXPECT_LT(spread, 1.5) << offset;
    if (offset > 0) {
      EXPECT_GT(plain, 3 * spread);  // ahead: it waited
    }
  }
}

TEST(OnlineDtw, StepDoesNotAllocate) {
  const int dims = 12;
  const auto ref = randomWalk(2000, dims, 5);
  OnlineDtw odtw(OdtwConfig{}, ref.data(), 2000, dims, 0.02);
  odtw.start(ref.data(), 0);
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t t = 1; t < 1500; ++t) odtw.step(&ref[t * dims]);
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

#include "tracker/io/thread_pool.hpp"

TEST(ThreadPool, RunsEveryTaskOnceAndWaits) {
  tracker::io::ThreadPoolExecutor pool(3);
  std::vector<std::atomic<int>> hits(7);
  struct Ctx {
    std::vector<std::atomic<int>>* hits;
  } ctx{&hits};
  for (int round = 0; round < 2000; ++round)
    pool.run(7, [](void* c, int i) { (*static_cast<Ctx*>(c)->hits)[static_cast<std::size_t>(i)]++; }, &ctx);
  for (auto& h : hits) EXPECT_EQ(h.load(), 2000);
}

TEST(OnlineDtw, SharedLocalCostsGiveTheSameAlignment) {
  // The Tracker costs each rehearsal frame once a frame over the union of its trackers' windows
  // (nextWindow()) and hands the row to step(): positions and costs must equal a tracker that
  // costs its own cells, through a start, a tempo change and a restart.
  const int dims = 16;
  const std::size_t n = 2000;
  const auto ref = randomWalk(n, dims, 9);
  std::vector<double> truth;
  const auto live = noisyTake(ref, dims, 1.3, 1500, 0.3f, 10, &truth);
  OdtwConfig cfg;
  OnlineDtw own(cfg, ref.data(), n, dims, 0.02), shared(cfg, ref.data(), n, dims, 0.02);
  std::vector<float> costs(n, -1.f);
  const std::size_t frames = live.size() / dims;
  std::size_t sharedCells = 0;
  for (std::size_t t = 0; t < frames; ++t) {
    const float* x = &live[t * dims];
    if (t == 0 || t == frames / 2) {
      own.start(x, t == 0 ? 0 : 300);
      shared.start(x, t == 0 ? 0 : 300);
      continue;
    }
    const double advance = t < frames / 4 ? 1.0 : 1.3;
    const auto [lo, hi] = shared.nextWindow();
    ASSERT_LE(lo, hi);
    ASSERT_LT(hi, n);
    std::fill(costs.begin(), costs.end(), -1.f);  // a cell read outside the window would show
    frameCosts(x, ref.data(), dims, lo, hi + 1, costs.data());
    sharedCells += hi - lo + 1;
    own.step(x, advance);
    shared.step(x, advance, costs.data());
    ASSERT_EQ(own.position(), shared.position()) << "frame " << t;
    ASSERT_EQ(own.recentCost(), shared.recentCost()) << "frame " << t;
  }
  // Right after each start the reached span is a few cells and grows: the window is not the
  // whole band from the first row on.
  EXPECT_LT(double(sharedCells) / double(frames), 0.98 * double(std::lround(5.2 / 0.02) + 1));
}

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "tracker/io/runner.hpp"

TEST(TraceWriter, WritesWhatPrintfWritesEvenForAbsurdValues) {
  const auto path = std::filesystem::temp_directory_path() / ("duet-trace-" + std::to_string(::getpid()) + ".csv");
  std::vector<Estimate> es(4);
  es[0].liveS = 0.02;
  es[0].rehearsalS = 1.23456789;
  es[0].tempoBpm = 119.995;
  es[1].state = State::kTracking;
  es[1].liveS = 12345.6785;
  es[1].refS = -0.0;
  es[1].cost = 0.00005;
  es[2].state = State::kLost;
  es[2].refBeats = 1e300;  // too long for the fast path's line
  es[3].tempoRatio = std::nan("");
  es[3].confidence = -std::numeric_limits<double>::infinity();
  {
    tracker::io::TraceWriter w(path);
    for (const auto& e : es) w.write(e);
  }
  std::ifstream in(path);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header, "live_s,rehearsal_s,reference_s,tempo,state,reference_beats,tempo_bpm,confidence,cost");
  for (const auto& e : es) {
    ASSERT_TRUE(std::getline(in, line));
    char want[1024];
    std::snprintf(want, sizeof want, "%.3f,%.4f,%.4f,%.4f,%s,%.4f,%.2f,%.3f,%.4f", e.liveS, e.rehearsalS, e.refS,
                  e.tempoRatio, toString(e.state), e.refBeats, e.tempoBpm, e.confidence, e.cost);
    EXPECT_EQ(line, want);
  }
  EXPECT_FALSE(std::getline(in, line));
  std::filesystem::remove(path);
}
