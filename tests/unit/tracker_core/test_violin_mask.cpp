#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "tracker/features.hpp"
#include "tracker/violin_mask.hpp"

using namespace tracker;

namespace {
// Decaying partials of a pitch from `at` seconds on, reaching full level after `attack` (a bowed
// note's is tens of ms: a step would be a click in every band, which no pitch mask can hide).
void addNote(std::vector<float>& x, int pitch, double at, double amp, double attack = 0.0, int rate = 22050) {
  const double f0 = 440.0 * std::pow(2.0, (pitch - 69) / 12.0);
  for (std::size_t i = static_cast<std::size_t>(at * rate); i < x.size(); ++i) {
    const double t = double(i) / rate - at;
    double s = 0;
    for (int h = 1; h <= 6; ++h) s += std::sin(2 * M_PI * f0 * h * t) / h;
    const double rise = attack > 0 ? std::min(1.0, t / attack) : 1.0;
    x[i] += static_cast<float>(amp * rise * std::exp(-2 * t) * s);
  }
}
duet::midi::Note violinNote(int pitch, double on, double off) {
  duet::midi::Note n;
  n.pitch = static_cast<std::uint8_t>(pitch);
  n.onSeconds = on;
  n.offSeconds = off;
  return n;
}
const duet::MonotoneMap kIdentity({{0.0, 0.0}, {100.0, 100.0}});
ViolinMaskConfig on() {
  ViolinMaskConfig c;  // opt-in (tracker.violin.mask): off by default
  c.enabled = true;
  return c;
}
}  // namespace

TEST(ViolinMask, NoViolinOrDisabledChangesNothing) {
  FeatureConfig fc;
  EXPECT_FALSE(ViolinMaskConfig{}.enabled);
  EXPECT_TRUE(ViolinMask(ViolinMaskConfig{}, fc, {violinNote(69, 0.5, 1.0)}, kIdentity, 100).empty());
  EXPECT_TRUE(ViolinMask(on(), fc, {}, kIdentity, 100).empty());
  const ViolinMask m(on(), fc, {violinNote(69, 0.5, 1.0)}, kIdentity, 100);
  EXPECT_FALSE(m.empty());
  EXPECT_EQ(m.maskedBins(5), 0u);   // 0.12 s: before the note (and its 0.15 s lead)
  EXPECT_GT(m.maskedBins(30), 3u);  // 0.62 s: A4 and its partials
  EXPECT_EQ(m.maskedBins(80), 0u);  // 1.62 s: long after it
}

// The point of it: the onsets of a violin leaking into the piano's microphone are masked out of
// the features, so the mix matches the piano alone much better than unmasked; the piano's own
// onset at another pitch stays. apply() does not allocate.
TEST(ViolinMask, TheLeakingViolinsOnsetsAreMaskedOut) {
  // The mask works on the spectrum, onset and chroma parts; the embedding part is left as it is
  // (it is trained to ignore the leak), so the total cost below is measured without it.
  FeatureConfig fc;
  fc.embeddingWeight = 0;
  fc.onsetWeight = 0.6;
  fc.chromaWeight = 0.3;
  const int rate = fc.sampleRate;
  std::vector<float> piano(static_cast<std::size_t>(2.0 * rate), 0.f);
  addNote(piano, 48, 0.2, 0.2);  // C3
  addNote(piano, 55, 0.2, 0.2);  // G3
  std::vector<float> mix = piano;
  addNote(mix, 76, 1.0, 0.1, 0.04);  // E5 from the loudspeakers, 1.0 s
  FeatureExtractor fx(fc);
  std::size_t frames = 0;
  const auto a = fx.computeAll(piano, &frames);
  const auto b = fx.computeAll(mix, &frames);
  const int dims = fx.dimensions();
  const ViolinMaskConfig cfg = on();  // onsets only, the default
  const ViolinMask mask(cfg, fc, {violinNote(76, 1.0, 1.8)}, kIdentity, frames);
  const std::size_t j = static_cast<std::size_t>(std::lround(1.05 / fc.hopSeconds()));  // just after the violin's onset
  std::vector<float> pa(a.begin() + long(j * dims), a.begin() + long((j + 1) * dims));
  std::vector<float> pb(b.begin() + long(j * dims), b.begin() + long((j + 1) * dims));
  const float before = frameCost(pa.data(), pb.data(), dims);
  const auto allocs = duet::test::allocationsOnThisThread();
  mask.apply(j, pa.data());
  mask.apply(j, pb.data());
  EXPECT_EQ(duet::test::allocationsOnThisThread(), allocs);
  const float after = frameCost(pa.data(), pb.data(), dims);
  const int o0 = fx.bins() + 1, on = fx.bins() + 1;
  auto onsetCost = [&](const std::vector<float>& x, const std::vector<float>& y) {
    return 1.0 - dot(x.data() + o0, y.data() + o0, on) / fc.onsetWeight;
  };
  std::vector<float> ua(a.begin() + long(j * dims), a.begin() + long((j + 1) * dims));
  std::vector<float> ub(b.begin() + long(j * dims), b.begin() + long((j + 1) * dims));
  std::printf("piano vs piano + violin at the violin's onset: cost %.3f unmasked, %.3f masked; onset part %.3f, %.3f\n",
              before, after, onsetCost(ua, ub), onsetCost(pa, pb));
  // The violin's onset is most of what the live frame's onsets say; masked, half of that is left
  // (the partials' energy spills into neighbouring semitone bands, which the mask keeps: they
  // may be the piano's). The spectrum and chroma keep the violin's tone by design.
  EXPECT_GT(onsetCost(ua, ub), 0.5);
  EXPECT_LT(onsetCost(pa, pb), 0.6 * onsetCost(ua, ub));
  EXPECT_LT(after, 0.7 * before);
  // Each part keeps its weight.
  double norm = 0;
  for (int k = o0; k < o0 + on; ++k) norm += double(pb[static_cast<std::size_t>(k)]) * pb[static_cast<std::size_t>(k)];
  EXPECT_NEAR(norm, fc.onsetWeight, 1e-4);
  // The piano's onset (0.2 s) is not in the violin's mask and survives.
  const std::size_t k = static_cast<std::size_t>(std::lround(0.25 / fc.hopSeconds()));
  EXPECT_EQ(mask.maskedBins(k), 0u);
}

// Where the piano part sounds the same partials at the same time, the bins stay: they carry the
// piano's own onsets (masking them cost the duet's loopback test its timing: 13 -> 26 ms).
// The default when the mask is on.
TEST(ViolinMask, BinsThePianoSoundsTooStay) {
  FeatureConfig fc;
  const std::vector<duet::midi::Note> violin = {violinNote(76, 1.0, 1.8)};  // E5
  const ViolinMask alone(on(), fc, violin, kIdentity, 100);
  const ViolinMask withPiano(on(), fc, violin, kIdentity, 100, {violinNote(64, 0.9, 1.5)});  // E4 below
  const std::size_t j = 60;  // 1.22 s
  EXPECT_GT(alone.maskedBins(j), 0u);
  // E4's partials include E5, B5, E6...: those bins are the piano's too.
  EXPECT_LT(withPiano.maskedBins(j), alone.maskedBins(j));
  ViolinMaskConfig all = on();
  all.keepPianoBins = false;
  EXPECT_EQ(ViolinMask(all, fc, violin, kIdentity, 100, {violinNote(64, 0.9, 1.5)}).maskedBins(j), alone.maskedBins(j));
}
