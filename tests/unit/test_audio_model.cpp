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

using namespace animator::motion;
namespace fs = std::filesystem;

namespace {
fs::path temp(const std::string& name) { return fs::temp_directory_path() / (name + "-" + std::to_string(::getpid())); }
}  // namespace

TEST(AudioModel, TheForwardPassEqualsPyTorch) {
  const fs::path dir = fs::path(DUET_TEST_DATA) / "motion";
  const auto model = AudioModel::load(dir / "parity.bin");
  EXPECT_EQ(model.inputs(), 6);
  EXPECT_EQ(model.hidden(), 5);
  EXPECT_EQ(model.delay(), 2);
  const auto x = readFloat32Rows(dir / "parity-input.f32", 12, 6);
  const auto expected = readFloat32Rows(dir / "parity-output.f32", 12, 45);
  const Eigen::MatrixXf y = model.forward(x);
  ASSERT_EQ(y.rows(), 12);
  ASSERT_EQ(y.cols(), 45);
  EXPECT_LT((y - expected).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(AudioModel, SavesLoadsAndUndoesTheDelay) {
  const auto m = AudioModel::random(128, 16, 45, 6, 3);
  const auto path = temp("duet-model.bin");
  m.save(path);
  const auto back = AudioModel::load(path);
  Eigen::MatrixXf mel = Eigen::MatrixXf::Random(50, 128);
  const auto a = m.predict(mel, 1), b = back.predict(mel, 1);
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
  std::string v2 = bytes;
  v2[8] = 2;
  expectError(v2, "version 2");
  std::string nan = bytes;
  const float bad = NAN;
  std::memcpy(&nan[40 + 8 * 4 * 2], &bad, 4);  // inside Wih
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
