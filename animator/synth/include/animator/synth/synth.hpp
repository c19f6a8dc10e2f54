#pragma once
// FluidSynth adapter: one synthesizer with a loaded soundfont, driven by explicit events and
// rendered by pull (render() writes interleaved stereo float). No FluidSynth audio driver is
// used: the caller owns the clock (a paced thread, a device callback, or an offline loop).
//
// render() and the event methods are realtime-safe in FluidSynth's own sense (no allocation in
// steady state once voices are preallocated); soundfont loading is not, and happens in the
// constructor.
#include <filesystem>
#include <string>
#include <vector>

#include "common/midi.hpp"
#include "common/config.hpp"

namespace animator::synth {

// The first of Debian's General MIDI soundfonts that is installed, or "" if none.
std::filesystem::path defaultSoundfont();
// Resolves a user choice: a path, or one of the names "fluid", "timgm", "musescore".
std::filesystem::path resolveSoundfont(const std::string& choice);

struct SynthConfig {
  int sampleRate = 44100;
  double gain = 0.5;
  bool reverb = false;
  bool chorus = false;
  int polyphony = 128;
};
// Its keys, once (common/config.hpp): part of the animator's "synth" section.
void fields(duet::config::Visitor& v, SynthConfig& c);

class Synth {
 public:
  Synth(const SynthConfig& cfg, const std::filesystem::path& soundfont);
  ~Synth();
  Synth(const Synth&) = delete;
  Synth& operator=(const Synth&) = delete;

  void send(const duet::midi::Event& e) noexcept;  // channel messages; others ignored
  void allNotesOff() noexcept;                     // releases every sounding note on all channels
  void allSoundOff() noexcept;                     // stops immediately
  void render(float* interleavedStereo, int frames) noexcept;
  int activeVoices() const noexcept;
  int sampleRate() const { return m_cfg.sampleRate; }

 private:
  SynthConfig m_cfg;
  void* m_settings = nullptr;
  void* m_synth = nullptr;
  std::vector<float> m_left, m_right;
};

}  // namespace animator::synth
