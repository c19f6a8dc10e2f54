#pragma once
// Training and test data for the audio-to-body model, made here because no violinist skeleton
// data set is reachable: random violin parts (phrases of notes of random lengths at a random
// tempo, swelling dynamics, rests, runs under a slur mark), their sound rendered with FluidSynth,
// and their motion from the score-driven generator. Each piece is written as
//   <name>.features.f32  T x 128 float32, row-major (log-mel, animator/motion/audio_model.hpp)
//   <name>.poses.f32     T x 45 float32, row-major (the 15 joints' x, y, z)
//   <name>.mid, <name>.wav
// and index.json lists every piece with its frame count and downbeat frames (where training
// samples start, as in the paper).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/midi.hpp"
#include "duet/room.hpp"

namespace duet::tools {

// A violin part (track 1; track 0 holds the tempo) of about `seconds`, from a seed.
midi::File randomViolinPart(unsigned seed, double seconds);

struct MotionDataOptions {
  std::filesystem::path out;
  std::vector<unsigned> seeds;
  double seconds = 60;
  std::vector<std::filesystem::path> soundfonts;  // cycled over the pieces
  RoomOptions room;  // a simulated room and noise on the rendered sound (none by default)
};
// Returns the number of frames written in all.
std::size_t writeMotionData(const MotionDataOptions& opt, const std::function<void(const std::string&)>& say);

}  // namespace duet::tools
