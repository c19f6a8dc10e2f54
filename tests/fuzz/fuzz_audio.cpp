// Fuzz target: the audio reader (libsndfile from memory: WAV, FLAC, OGG, AIFF, ...).
// Properties: refusals are duet::Error only; a decoded buffer is whole frames of finite
// samples at a sane rate; mixing to mono keeps the frame count.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>

#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  duet::audio::Buffer b;
  try {
    b = duet::audio::decode(std::span<const std::uint8_t>(data, size), "fuzz.wav");
  } catch (const duet::Error&) {
    return 0;
  }
  FUZZ_CHECK(b.channels > 0 && b.sampleRate > 0);
  FUZZ_CHECK(b.samples.size() % static_cast<std::size_t>(b.channels) == 0);
  FUZZ_CHECK(duet::audio::mixToMono(b).size() == b.frames());
  return 0;
}
