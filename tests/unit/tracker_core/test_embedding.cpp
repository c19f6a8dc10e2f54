#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <random>
#include <unistd.h>

#include "alloc_counter.hpp"
#include "common/error.hpp"
#include "tracker/embedding.hpp"
#include "tracker/features.hpp"

using namespace tracker;
namespace fs = std::filesystem;

namespace {
fs::path tempFile(const std::string& name) { return fs::temp_directory_path() / ("duet-test-" + std::to_string(::getpid()) + "-" + name); }

// A model for the default features: identity-like rows on a few spectrum bins.
EmbeddingModel smallModel(int bins) {
  EmbeddingModel m;
  m.bins = bins;
  m.specLags = {0, 2};
  m.onsets = true;
  m.outDims = 4;
  m.mean.assign(static_cast<std::size_t>(m.inDims()), 0.01f);
  m.w.assign(static_cast<std::size_t>(m.inDims() * m.outDims), 0.f);
  for (int k = 0; k < m.outDims; ++k) m.w[static_cast<std::size_t>(k * m.inDims() + 40 + 3 * k)] = 1.f;
  m.eigenvalues = {4, 3, 2, 1};
  return m;
}

std::vector<float> tone(double hz, double seconds, double amp = 0.3) {
  std::vector<float> x(static_cast<std::size_t>(seconds * 22050));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(amp * std::sin(2 * M_PI * hz * double(i) / 22050));
  return x;
}
}  // namespace

TEST(Embedding, AModelFileRoundTripsAndBadFilesAreNamed) {
  FeatureConfig plain;
  plain.embeddingWeight = 0;
  const FeatureExtractor fx{plain};
  const auto m = smallModel(fx.bins());
  const auto p = tempFile("model.bin");
  m.write(p);
  const auto back = EmbeddingModel::read(p);
  EXPECT_EQ(back.bins, m.bins);
  EXPECT_EQ(back.specLags, m.specLags);
  EXPECT_EQ(back.outDims, m.outDims);
  EXPECT_EQ(back.w, m.w);
  EXPECT_EQ(back.mean, m.mean);

  auto expectError = [&](const std::string& bytes, const std::string& needle) {
    const auto bad = tempFile("bad.bin");
    std::ofstream(bad, std::ios::binary) << bytes;
    try {
      EmbeddingModel::read(bad);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const duet::Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
    fs::remove(bad);
  };
  std::ifstream in(p, std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  expectError("GLTF1234", "bad magic");
  expectError(good.substr(0, good.size() - 7), "truncated");
  expectError(good + "x", "trailing bytes");
  std::string v3 = good;
  v3[8] = 3;
  expectError(v3, "version 3");
  std::string v2 = good;  // a version 2 file must go on with its hidden layer
  v2[8] = 2;
  expectError(v2, "truncated");
  std::string huge = good;  // 4000 bins, 1024 outputs: 12M weights promised
  const std::uint32_t bins = 4000, outs = 1024;
  std::memcpy(&huge[12], &bins, 4);
  std::memcpy(&huge[24], &outs, 4);
  expectError(huge, "at most 4M");
  std::string nan = good;
  const float q = std::nanf("");
  std::memcpy(&nan[nan.size() - 4], &q, 4);
  expectError(nan, "not a finite number");
  fs::remove(p);
  EXPECT_THROW(EmbeddingModel::read(tempFile("missing.bin")), duet::Error);
}

TEST(Embedding, ThePartIsAUnitShareAppendedAfterTheChromaAndProcessDoesNotAllocate) {
  FeatureConfig base;
  base.embeddingWeight = 0;
  const FeatureExtractor plain(base);
  const auto p = tempFile("model2.bin");
  smallModel(plain.bins()).write(p);
  FeatureConfig cfg = base;
  cfg.embedding = p.string();
  cfg.embeddingWeight = 0.2;
  cfg.onsetWeight = 0.5;
  cfg.chromaWeight = 0.3;
  FeatureExtractor fx(cfg);
  ASSERT_EQ(fx.dimensions(), plain.dimensions() + 5);
  ASSERT_EQ(fx.embeddingOffset(), plain.dimensions());
  EXPECT_EQ(plain.embeddingOffset(), -1);
  const auto x = tone(440, 1.0);
  std::vector<float> f(static_cast<std::size_t>(fx.dimensions()));
  const auto before = duet::test::allocationsOnThisThread();
  for (std::size_t t = 0; t + 441 <= x.size(); t += 441) fx.process(x.data() + t, f.data());
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
  double all = 0, emb = 0, spec = 0;
  for (int i = 0; i < fx.dimensions(); ++i) all += double(f[static_cast<std::size_t>(i)]) * f[static_cast<std::size_t>(i)];
  for (int i = fx.embeddingOffset(); i < fx.dimensions(); ++i) emb += double(f[static_cast<std::size_t>(i)]) * f[static_cast<std::size_t>(i)];
  for (int i = 0; i <= fx.bins(); ++i) spec += double(f[static_cast<std::size_t>(i)]) * f[static_cast<std::size_t>(i)];
  EXPECT_NEAR(all, 1.0, 1e-4);
  EXPECT_NEAR(emb, 0.2, 1e-4);
  EXPECT_NEAR(spec, 1.0 - 0.5 - 0.3 - 0.2, 1e-4);
  fs::remove(p);

  // Weights that add up to more than one, and a model for other bins, are refused.
  cfg.onsetWeight = 0.6;
  cfg.embeddingWeight = 0.3;
  EXPECT_THROW(FeatureExtractor{cfg}, duet::Error);
  auto other = smallModel(plain.bins() + 3);
  const auto p2 = tempFile("model3.bin");
  other.write(p2);
  FeatureConfig c2 = base;
  c2.embedding = p2.string();
  c2.embeddingWeight = 0.1;
  try {
    FeatureExtractor bad(c2);
    ADD_FAILURE() << "a model for other bins was accepted";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("spectrum bins"), std::string::npos) << e.what();
  }
  fs::remove(p2);
}

// Version 2: e = W z + W2 relu(W1 z + b1). With W = 0, W1 = the projection, b1 = 0 and W2 the
// identity, each output is the linear model's where that is positive and 0 where it is not.
TEST(Embedding, AHiddenLayerAddsItsRectifiedUnitsToTheProjection) {
  FeatureConfig base;
  base.embeddingWeight = 0;
  const FeatureExtractor plain(base);
  const auto linear = smallModel(plain.bins());
  auto layered = linear;
  layered.hidden = linear.outDims;
  layered.w1 = linear.w;
  layered.b1.assign(static_cast<std::size_t>(layered.hidden), 0.f);
  layered.w2.assign(static_cast<std::size_t>(layered.outDims * layered.hidden), 0.f);
  for (int k = 0; k < layered.outDims; ++k) layered.w2[static_cast<std::size_t>(k * layered.hidden + k)] = 1.f;
  layered.w.assign(layered.w.size(), 0.f);
  const auto p1 = tempFile("linear.bin"), p2 = tempFile("layered.bin");
  linear.write(p1);
  layered.write(p2);
  const auto back = EmbeddingModel::read(p2);
  EXPECT_EQ(back.hidden, layered.hidden);
  EXPECT_EQ(back.w1, layered.w1);
  EXPECT_EQ(back.b1, layered.b1);
  EXPECT_EQ(back.w2, layered.w2);
  auto bad = layered;
  bad.w2.pop_back();
  EXPECT_THROW(bad.write(tempFile("bad-layer.bin")), duet::Error);
  auto run = [&](const fs::path& model) {
    FeatureConfig cfg = base;
    cfg.embedding = model.string();
    cfg.embeddingWeight = 0.2;
    FeatureExtractor fx(cfg);
    std::vector<float> x = tone(440, 0.6);
    const auto low = tone(110, 0.6, 0.5);
    x.insert(x.end(), low.begin(), low.end());
    std::vector<float> f(static_cast<std::size_t>(fx.dimensions())), parts;
    parts.reserve(x.size() / 441 * static_cast<std::size_t>(linear.outDims));
    const auto before = duet::test::allocationsOnThisThread();
    for (std::size_t t = 0; t + 441 <= x.size(); t += 441) {
      fx.process(x.data() + t, f.data());
      // The raw outputs, from the normalised part and its constant 1e-3 last entry.
      const float* e = f.data() + fx.embeddingOffset();
      for (int k = 0; k < linear.outDims; ++k) parts.push_back(1e-3f * e[k] / e[linear.outDims]);
    }
    EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
    return parts;
  };
  const auto a = run(p1), b = run(p2);
  ASSERT_EQ(a.size(), b.size());
  int positive = 0, negative = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(b[i], std::max(0.f, a[i]), 1e-4f + 1e-3f * std::abs(a[i])) << "output " << i;
    if (a[i] > 1e-3f) ++positive;
    if (a[i] < -1e-3f) ++negative;
  }
  EXPECT_GT(positive, 10);  // both sides of the rectifier were seen
  EXPECT_GT(negative, 10);
  fs::remove(p1);
  fs::remove(p2);
}

TEST(Embedding, TheInputRingGivesEachLagsFrameAndTheOldestBeforeThereAreEnough) {
  EmbeddingInput in(3, {0, 2}, true);
  ASSERT_EQ(in.dims(), 9);
  std::vector<float> x(9);
  const float onset[3] = {7, 8, 9};
  for (int t = 0; t < 5; ++t) {
    const float s[3] = {float(t), float(t) + 0.5f, float(t) + 0.25f};
    in.push(s, onset, x.data());
    EXPECT_EQ(x[0], float(t));
    EXPECT_EQ(x[3], float(std::max(0, t - 2))) << "frame " << t;
    EXPECT_EQ(x[6], 7.f);
  }
  in.reset();
  const float s[3] = {42, 0, 0};
  in.push(s, onset, x.data());
  EXPECT_EQ(x[3], 42.f);
}

// The trainer finds the directions where the same moment agrees across renderings: data whose
// first two dimensions carry the music and whose others carry a "piano" that changes per
// rendering. The learnt rows must weigh the music dimensions and nearly ignore the others.
TEST(Embedding, TheTrainerIgnoresWhatDiffersBetweenRenderingsOfTheSameMoment) {
  const int n = 6;
  EmbeddingTrainer tr(n);
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0, 1);
  for (int t = 0; t < 4000; ++t) {
    const float m0 = std::sin(0.05f * t), m1 = std::cos(0.031f * t);
    float a[n] = {m0, m1}, b[n] = {m0 + 0.05f * g(rng), m1 + 0.05f * g(rng)};
    for (int k = 2; k < n; ++k) {
      a[k] = 2.f * g(rng);
      b[k] = 2.f * g(rng);
    }
    tr.addSame(a, b);
    const int u = t + 40;
    float c[n] = {std::sin(0.05f * u), std::cos(0.031f * u)};
    for (int k = 2; k < n; ++k) c[k] = 2.f * g(rng);
    tr.addDifferent(a, c);
  }
  EmbeddingModel m;
  m.bins = 2;  // inDims = 3 * 2 = 6 with one lag and onsets
  m.specLags = {0};
  m.onsets = true;
  tr.solve(2, 1e-6, m);
  ASSERT_EQ(m.inDims(), n);
  for (int k = 0; k < 2; ++k) {
    double music = 0, piano = 0;
    for (int i = 0; i < n; ++i) (i < 2 ? music : piano) += std::abs(m.w[static_cast<std::size_t>(k * n + i)]);
    EXPECT_GT(music, 20 * piano) << "row " << k;
  }
  EXPECT_GT(m.eigenvalues[0], 10.f);
  EXPECT_THROW(EmbeddingTrainer(3).solve(1, 1e-3, m), duet::Error);  // no pairs
}
