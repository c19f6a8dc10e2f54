#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <unistd.h>
#include <vector>

#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "common/resampler.hpp"

using duet::audio::Resampler;
using duet::audio::resampleAligned;

namespace {
std::vector<float> sine(double hz, int rate, double seconds, double phase = 0) {
  std::vector<float> s(static_cast<std::size_t>(seconds * rate));
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * hz * i / rate + phase));
  return s;
}
double rms(const std::vector<float>& x, std::size_t from, std::size_t to) {
  double e = 0;
  for (std::size_t i = from; i < to; ++i) e += double(x[i]) * x[i];
  return std::sqrt(e / double(to - from));
}
}  // namespace

TEST(Resampler, TheUsualRatiosAreRational) {
  EXPECT_TRUE(Resampler::supports(44100, 22050));
  EXPECT_TRUE(Resampler::supports(48000, 22050));
  EXPECT_TRUE(Resampler::supports(96000, 22050));
  EXPECT_TRUE(Resampler::supports(16000, 22050));
  EXPECT_FALSE(Resampler::supports(44056, 22050));  // 11025 phases: libsamplerate's job
  EXPECT_FALSE(Resampler::supports(0, 22050));
  const Resampler r(48000, 22050);
  EXPECT_EQ(r.up(), 147);
  EXPECT_EQ(r.down(), 320);
  EXPECT_THROW(Resampler(44056, 22050), duet::Error);
  EXPECT_THROW(Resampler(-1, 22050), duet::Error);
}

// A tone in the passband comes out as the same tone at the new rate, in phase once the
// group delay is removed; one above the new Nyquist frequency is gone.
TEST(Resampler, PassesTheBandAndStopsAliases) {
  for (int from : {44100, 48000, 96000}) {
    for (double hz : {220.0, 3000.0, 9000.0}) {
      const auto out = resampleAligned(sine(hz, from, 1.0), from, 22050);
      ASSERT_EQ(out.size(), 22050u) << from;
      const auto want = sine(hz, 22050, 1.0);
      std::vector<float> err(out.size());
      for (std::size_t i = 0; i < out.size(); ++i) err[i] = out[i] - want[i];
      // Away from the edges (the filter's start-up), within -45 dB of the tone.
      EXPECT_LT(rms(err, 2000, 20000) / rms(want, 2000, 20000), 0.0056) << from << " Hz in, " << hz << " Hz";
    }
    const auto alias = resampleAligned(sine(from == 44100 ? 13000 : 15000, from, 1.0), from, 22050);
    EXPECT_LT(rms(alias, 2000, 20000), 0.5 / std::sqrt(2) * 0.001) << from;  // -60 dB
  }
}

// Streaming in odd-sized blocks gives exactly the samples of one call.
TEST(Resampler, BlocksDoNotMatter) {
  const auto in = sine(1000, 48000, 0.5);
  Resampler whole(48000, 22050), blocks(48000, 22050);
  std::vector<float> a(whole.maxOutput(in.size())), b;
  a.resize(whole.process(in.data(), in.size(), a.data()));
  std::vector<float> tmp(blocks.maxOutput(5000));
  for (std::size_t at = 0, n = 1; at < in.size(); at += n, n = n * 7 % 4999 + 1) {
    const std::size_t k = std::min(n, in.size() - at);
    const std::size_t got = blocks.process(in.data() + at, k, tmp.data());
    b.insert(b.end(), tmp.begin(), tmp.begin() + static_cast<std::ptrdiff_t>(got));
  }
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << i;
}

// A click stays where it was: the aligned conversion removes the group delay.
TEST(Resampler, AClickKeepsItsTime) {
  std::vector<float> in(48000, 0.f);
  in[24000] = 1.f;  // 0.5 s
  const auto out = resampleAligned(in, 48000, 22050);
  std::size_t peak = 0;
  for (std::size_t i = 1; i < out.size(); ++i)
    if (std::abs(out[i]) > std::abs(out[peak])) peak = i;
  EXPECT_NEAR(double(peak), 11025.0, 1.0);
}

TEST(Resampler, StreamedFileReadingEqualsTheWholeFilePath) {
  // readMono decodes, mixes and resamples block by block; it must give exactly what reading the
  // whole file and converting it at once gives, for a supported ratio, an unsupported one
  // (libsamplerate) and the analysis rate itself.
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("duet-readmono-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  for (int rate : {48000, 44100, 32000, 22050}) {
    duet::audio::Buffer b;
    b.sampleRate = rate;
    b.channels = 2;
    b.samples.resize(static_cast<std::size_t>(rate) * 2 * 3 + 2 * 777);  // 3 s and a bit: not a whole block
    for (auto& x : b.samples) x = u(rng);
    const auto path = dir / ("in-" + std::to_string(rate) + ".wav");
    duet::audio::write(path, b, duet::audio::SampleFormat::kFloat);
    const auto streamed = duet::audio::readMono(path, 22050);
    const auto whole = duet::audio::read(path);
    const auto expected = duet::audio::resample(duet::audio::mixToMono(whole), whole.sampleRate, 22050);
    ASSERT_EQ(streamed.size(), expected.size()) << rate;
    std::size_t differ = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) differ += streamed[i] != expected[i];
    EXPECT_EQ(differ, 0u) << rate << " Hz: " << differ << " samples differ";
  }
  fs::remove_all(dir);
}
