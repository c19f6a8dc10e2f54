#pragma once
// A simulated concert room for test performances: convolution with a synthetic impulse
// response (direct sound, a few early reflections, an exponentially decaying diffuse tail with
// the given RT60), then additive noise at a level relative to full scale. Deterministic (seeded).
//
// Example: rt60 0.8 s, noise -50 dBFS: a clean piano gets a hall-like tail of ~0.8 s and a
// noise floor 50 dB below a full-scale sine.
#include <cstdint>
#include <span>

#include "common/audio_file.hpp"

namespace duet::tools {

struct RoomOptions {
  double rt60Seconds = 0.0;   // 0: no reverb
  double wetDb = -6.0;        // diffuse tail level relative to the direct sound
  double noiseDb = -200.0;    // RMS of white noise in dBFS; <= -200: none
  std::uint32_t seed = 1;
};

void applyRoom(audio::Buffer& buffer, const RoomOptions& opt);

// The loudspeakers in the room: the gain that puts `violin` dbUnder dB under `piano`'s RMS
// (negative: over it), both measured over the samples they have in common; 0 for a silent violin.
double gainUnder(std::span<const float> piano, std::span<const float> violin, double dbUnder);
// piano += gainUnder(piano, violin, dbUnder) * violin, over the samples they have in common.
void mixUnder(std::span<float> piano, std::span<const float> violin, double dbUnder);

}  // namespace duet::tools
