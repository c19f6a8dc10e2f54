#pragma once
// Offline rendering of a MIDI file with FluidSynth: all tracks or some, on the MIDI's own timing
// or on a TempoCurve, so that test performances have exactly known timing.
#include <filesystem>
#include <functional>
#include <vector>

#include "common/audio_file.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "common/tempo_curve.hpp"

namespace duet::tools {

struct RenderOptions {
  std::vector<int> tracks;  // empty: all tracks
  std::filesystem::path soundfont;
  TempoCurve curve;         // identity by default
  int sampleRate = 44100;
  double gain = 0.5;
  double tailSeconds = 2.0;
  double leadInSeconds = 0.0;  // silence before the music
  bool reverb = false;
  // An explicit timing instead of the curve: performance seconds at each reference beat (a
  // performance's alignment to the score); empty: the curve.
  MonotoneMap beatToSeconds;
};

struct RenderResult {
  audio::Buffer audio;      // stereo
  MonotoneMap liveToReference;  // output seconds -> reference seconds (known truth)
  double endBeat = 0;
};

RenderResult renderMidi(const midi::File& file, const RenderOptions& opt,
                        const std::function<void(double)>& progress = {});

// When a render's notes sound: reference beat -> performance seconds (with the lead-in), and
// performance seconds -> reference seconds (the truth).
struct PerformanceTiming {
  MonotoneMap beatToPerformance, performanceToReference;
  double endBeat = 0;
};
PerformanceTiming performanceTiming(const midi::File& file, const RenderOptions& opt);
// The performance as a MIDI file: the rendered tracks' channel events at the times they sound
// in the render (120 bpm, 960 ticks a quarter), for MIDI input (duet-tracker --midi-file).
midi::File performedMidi(const midi::File& file, const RenderOptions& opt);

// Writes "live_s,reference_s,reference_beats" every 1/32 beat (the ground truth of a render).
void writeTruth(const std::filesystem::path& path, const midi::File& file, const RenderResult& r);

}  // namespace duet::tools
