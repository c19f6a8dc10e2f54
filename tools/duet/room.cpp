#include "duet/room.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "common/fft.hpp"

namespace duet::tools {
namespace {

std::vector<float> impulseResponse(int rate, const RoomOptions& opt, std::mt19937& rng) {
  const std::size_t len = static_cast<std::size_t>(opt.rt60Seconds * 1.2 * rate) + 1;
  std::vector<float> ir(len, 0.0f);
  ir[0] = 1.0f;
  // Early reflections: 6 taps between 7 and 40 ms.
  std::uniform_real_distribution<double> u(0.007, 0.040);
  for (int k = 0; k < 6; ++k) {
    const auto at = static_cast<std::size_t>(u(rng) * rate);
    if (at < len) ir[at] += static_cast<float>((k % 2 ? -0.35 : 0.4) * std::exp(-k * 0.2));
  }
  // Diffuse tail from 20 ms: decays 60 dB over rt60.
  std::normal_distribution<double> g(0.0, 1.0);
  const double decay = std::log(1000.0) / (opt.rt60Seconds * rate);
  const auto start = static_cast<std::size_t>(0.020 * rate);
  double energy = 0.0;
  std::vector<double> tail(len, 0.0);
  for (std::size_t i = start; i < len; ++i) {
    tail[i] = g(rng) * std::exp(-decay * (i - start));
    energy += tail[i] * tail[i];
  }
  const double k = std::pow(10.0, opt.wetDb / 20.0) / std::sqrt(std::max(energy, 1e-12));
  for (std::size_t i = start; i < len; ++i) ir[i] += static_cast<float>(tail[i] * k);
  return ir;
}

void convolve(std::vector<float>& x, const std::vector<float>& h) {
  std::size_t n = 1;
  while (n < x.size() + h.size()) n <<= 1;
  duet::fft::RealFft fx(static_cast<int>(n), true), fh(static_cast<int>(n));
  std::fill(fx.input(), fx.input() + n, 0.0f);
  std::fill(fh.input(), fh.input() + n, 0.0f);
  std::copy(x.begin(), x.end(), fx.input());
  std::copy(h.begin(), h.end(), fh.input());
  fx.forward();
  fh.forward();
  for (int i = 0; i < fx.bins(); ++i) fx.spectrum()[i] *= fh.spectrum()[i];
  fx.inverse();
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = fx.input()[i] / static_cast<float>(n);
}

}  // namespace

void applyRoom(audio::Buffer& buf, const RoomOptions& opt) {
  std::mt19937 rng(opt.seed);
  const std::size_t frames = buf.frames();
  if (opt.rt60Seconds > 0) {
    for (int c = 0; c < buf.channels; ++c) {
      const auto ir = impulseResponse(buf.sampleRate, opt, rng);  // each channel its own tail
      std::vector<float> ch(frames);
      for (std::size_t i = 0; i < frames; ++i) ch[i] = buf.samples[i * buf.channels + c];
      convolve(ch, ir);
      for (std::size_t i = 0; i < frames; ++i) buf.samples[i * buf.channels + c] = ch[i];
    }
  }
  if (opt.noiseDb > -200) {
    std::normal_distribution<float> g(0.0f, static_cast<float>(std::pow(10.0, opt.noiseDb / 20.0)));
    for (auto& s : buf.samples) s += g(rng);
  }
}

double gainUnder(std::span<const float> piano, std::span<const float> violin, double dbUnder) {
  double pe = 0, ve = 0;
  const std::size_t n = std::min(piano.size(), violin.size());
  for (std::size_t i = 0; i < n; ++i) {
    pe += double(piano[i]) * piano[i];
    ve += double(violin[i]) * violin[i];
  }
  return ve > 0 ? std::sqrt(pe / ve) * std::pow(10.0, -dbUnder / 20.0) : 0.0;
}

void mixUnder(std::span<float> piano, std::span<const float> violin, double dbUnder) {
  const double g = gainUnder(piano, violin, dbUnder);
  const std::size_t n = std::min(piano.size(), violin.size());
  for (std::size_t i = 0; i < n; ++i) piano[i] += static_cast<float>(g * violin[i]);
}

}  // namespace duet::tools
