// The audio-to-body model: the C++ forward pass equals PyTorch's on a fixture the training
// script wrote (scripts/train-motion --parity), the weight file round-trips and refuses bad
// files by name, the delay is undone, and the log-mel features put a tone in its band.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "animator/motion/audio_model.hpp"
#include "common/error.hpp"
#include "duet/eval_motion.hpp"

using namespace animator::motion;
namespace fs = std::filesystem;

namespace {
fs::path temp(const std::string& name) { return fs::temp_directory_path() / (name + "-" + std::to_string(::getpid())); }
const fs::path kFixtures = fs::path(DUET_TEST_DATA) / "motion";
// The C++ forward pass of a fixture model on the fixture input against PyTorch's output.
float parityError(const AudioModel& model, const std::string& outputFile, Eigen::Index columns) {
  const auto x = readFloat32Rows(kFixtures / "parity-input.f32", 12, 6);
  const auto expected = readFloat32Rows(kFixtures / outputFile, 12, columns);
  const Eigen::MatrixXf y = model.forward(x);
  EXPECT_EQ(y.rows(), 12);
  EXPECT_EQ(y.cols(), columns);
  return y.rows() == 12 && y.cols() == columns ? (y - expected).cwiseAbs().maxCoeff() : 1e9f;
}
}  // namespace

TEST(AudioModel, TheForwardPassEqualsPyTorch) {
  const auto model = AudioModel::load(kFixtures / "parity.bin");
  EXPECT_EQ(model.inputs(), 6);
  EXPECT_EQ(model.hidden(), 5);
  EXPECT_EQ(model.delay(), 2);
  EXPECT_EQ(model.attackHeads(), 0);
  EXPECT_LT(parityError(model, "parity-output.f32", 45), 1e-5f);
}

TEST(AudioModel, AttackHeadsEqualPyTorchAndKeepTheirThreshold) {
  const auto model = AudioModel::load(kFixtures / "parity-heads.bin");
  EXPECT_EQ(model.outputs(), 45);
  EXPECT_EQ(model.attackHeads(), 3);
  EXPECT_FLOAT_EQ(model.attackThreshold(), 0.4f);
  EXPECT_LT(parityError(model, "parity-heads-output.f32", 48), 1e-5f);
}

TEST(StrokeShaping, IsotonicPoolsViolators) {
  EXPECT_EQ(isotonic({1, 3, 2, 4}, true), (std::vector<double>{1, 2.5, 2.5, 4}));
  EXPECT_EQ(isotonic({3, 1, 2}, false), (std::vector<double>{3, 1.5, 1.5}));
  EXPECT_EQ(isotonic({5, 4, 3, 2}, true), (std::vector<double>{3.5, 3.5, 3.5, 3.5}));
  EXPECT_TRUE(isotonic({}, true).empty());
}

TEST(StrokeShaping, PicksPeaksAtOrAboveTheThreshold) {
  //                          0    1    2    3    4    5    6    7    8    9   10   11
  const std::vector<float> p{0.1, 0.6, 0.9, 0.6, 0.1, 0.1, 0.5, 0.5, 0.2, 0.3, 0.4, 0.3};
  EXPECT_EQ(pickAttacks(p, 0.5f), (std::vector<int>{2, 6}));  // 6: the first of two equal; 10 is below
  EXPECT_EQ(pickAttacks(p, 0.35f), (std::vector<int>{2, 6, 10}));
  EXPECT_EQ(pickAttacks(p, 0.5f, 0), (std::vector<int>{1, 2, 3, 6, 7}));
}

TEST(StrokeShaping, TheWristTurnsExactlyAtTheAttacksAndStaysClose) {
  // A bow stroke pattern with a wobble that has turns of its own.
  std::vector<double> s;
  for (int t = 0; t < 100; ++t) s.push_back(0.3 * std::sin(t * std::numbers::pi / 25) + 0.01 * std::sin(t * 1.7));
  EXPECT_GT(duet::tools::attackFrames(s).size(), 10u);
  const std::vector<int> attacks{12, 37, 62, 87};
  const auto shaped = shapeStrokes(s, attacks);
  ASSERT_EQ(shaped.size(), s.size());
  const auto turns = duet::tools::attackFrames(shaped);
  EXPECT_EQ(std::vector<int>(turns.begin(), turns.end()), attacks);
  double l1 = 0;
  for (std::size_t i = 0; i < s.size(); ++i) l1 += std::abs(shaped[i] - s[i]) / double(s.size());
  EXPECT_LT(l1, 0.02);
  // No attacks: one stroke, monotone; attacks at the ends are ignored.
  EXPECT_TRUE(duet::tools::attackFrames(shapeStrokes(s, {})).empty());
  EXPECT_TRUE(duet::tools::attackFrames(shapeStrokes(s, {0, 99})).empty());
}

TEST(AudioModel, AttackHeadsShapeOnlyTheRightWrist) {
  const auto m = AudioModel::random(16, 12, 45, 3, 5, 3);
  const auto path = temp("duet-model-heads.bin");
  m.save(path);
  const auto back = AudioModel::load(path);
  EXPECT_EQ(back.attackHeads(), 3);
  Eigen::MatrixXf mel = Eigen::MatrixXf::Random(120, 16) * 4.0f;
  const auto shaped = back.predict(mel), plain = back.predict(mel, {.shapeStrokes = false});
  ASSERT_EQ(shaped.size(), 120u);
  for (std::size_t k = 0; k < shaped.size(); ++k)
    for (int j = 0; j < kJointCount; ++j)
      if (j != kRWrist) {
        EXPECT_EQ(shaped.frames[k][j], plain.frames[k][j]);
      }
  // The wrist's turns along each axis are the attack head's picks.
  Eigen::MatrixXf x(123, 16);
  for (int t = 0; t < 123; ++t) x.row(t) = ((mel.row(std::min(t, 119)).array() + 3.0f) / 2.0f).matrix();
  const Eigen::MatrixXf raw = back.forward(x);
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<float> p;
    std::vector<double> w;
    for (int k = 0; k < 120; ++k) {
      p.push_back(1.0f / (1.0f + std::exp(-raw(k + 3, 45 + axis))));
      w.push_back(shaped.frames[static_cast<std::size_t>(k)][kRWrist][axis]);
    }
    std::vector<int> expected;
    for (int a : pickAttacks(p, back.attackThreshold()))
      if (a > 0 && a < 119) expected.push_back(a);
    const auto turns = duet::tools::attackFrames(w);
    EXPECT_EQ(std::vector<int>(turns.begin(), turns.end()), expected) << "axis " << axis;
    EXPECT_FALSE(expected.empty());
  }
  fs::remove(path);
}

TEST(AudioModel, SavesLoadsAndUndoesTheDelay) {
  const auto m = AudioModel::random(128, 16, 45, 6, 3);
  const auto path = temp("duet-model.bin");
  m.save(path);
  const auto back = AudioModel::load(path);
  Eigen::MatrixXf mel = Eigen::MatrixXf::Random(50, 128);
  const auto a = m.predict(mel, {.medianFrames = 1}), b = back.predict(mel, {.medianFrames = 1});
  ASSERT_EQ(a.size(), 50u);  // one pose per feature frame
  for (std::size_t k = 0; k < a.size(); ++k)
    for (int j = 0; j < kJointCount; ++j) EXPECT_EQ(a.frames[k][j], b.frames[k][j]);
  EXPECT_DOUBLE_EQ(a.times[30], 1.0);
  // The pose of frame k is the network's output at step k + delay.
  Eigen::MatrixXf x(56, 128);
  for (int t = 0; t < 56; ++t) x.row(t) = ((mel.row(std::min(t, 49)).array() + 3.0f) / 2.0f).matrix();  // random(): mean -3, std 2
  const Eigen::MatrixXf raw = m.forward(x);
  EXPECT_NEAR(a.frames[10][0].x(), raw(16, 0) * 0.1f, 1e-5);
  fs::remove(path);
}

TEST(AudioModel, BadWeightFilesAreNamedErrors) {
  const auto good = temp("duet-model-good.bin");
  AudioModel::random(8, 4, 45, 6, 1).save(good);
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto expectError = [&](const std::string& content, const std::string& what) {
    const auto p = temp("duet-model-bad.bin");
    std::ofstream(p, std::ios::binary) << content;
    try {
      AudioModel::load(p);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const duet::Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
    fs::remove(p);
  };
  expectError("not a model at all", "no DUETLSTM header");
  expectError(bytes.substr(0, bytes.size() - 10), "truncated");
  std::string v3 = bytes;
  v3[8] = 3;
  expectError(v3, "version 3");
  std::string heads = bytes;
  heads[40] = 2;  // version 2's attack-head count
  expectError(heads, "2 attack heads");
  std::string nan = bytes;
  const float bad = NAN;
  std::memcpy(&nan[48 + 8 * 4 * 2], &bad, 4);  // inside Wih (after version 2's 48-byte header)
  expectError(nan, "non-finite");
  expectError(bytes + "xx", "trailing bytes");
  fs::remove(good);
  EXPECT_THROW(AudioModel::load("/nonexistent/model.bin"), duet::Error);
}

TEST(AudioModel, LogMelFeaturesPutAToneInItsBand) {
  MelConfig cfg;
  std::vector<float> tone(cfg.sampleRate * 2);
  for (std::size_t i = 0; i < tone.size(); ++i) tone[i] = 0.5f * static_cast<float>(std::sin(2 * std::numbers::pi * 440.0 * double(i) / cfg.sampleRate));
  const Eigen::MatrixXf mel = melSpectrogram(tone, cfg);
  EXPECT_EQ(mel.rows(), static_cast<Eigen::Index>(std::floor(tone.size() / (cfg.sampleRate / cfg.fps))) + 1);
  EXPECT_EQ(mel.cols(), 128);
  Eigen::Index band = 0;
  mel.row(30).maxCoeff(&band);
  // The band whose centre is nearest 440 Hz on the HTK mel scale between 30 Hz and 10 kHz.
  auto melOf = [](double hz) { return 2595.0 * std::log10(1.0 + hz / 700.0); };
  const double step = (melOf(cfg.maxHz) - melOf(cfg.minHz)) / 129;
  const double expected = (melOf(440) - melOf(cfg.minHz)) / step - 1;
  EXPECT_NEAR(double(band), expected, 1.0);
}
