#pragma once
// A piano recorded note by note, as a SoundFont FluidSynth can play: the benchmark's live takes
// on a real instrument's sound (bench/pianos/README.md).
#include <filesystem>
#include <string>
#include <vector>

namespace duet::tools {

struct RecordedNote {
  int pitch = 0;                  // MIDI note number, from the file name
  std::filesystem::path file;
};

// The notes of a folder, named by pitch as sample libraries name them: "C4.mp3", "Cs4.mp3",
// "F#2v8.mp3", "Db3.wav" (octave 4 holds middle C; anything after the octave digits is ignored).
// Throws duet::Error if a name cannot be read or two files give the same pitch.
std::vector<RecordedNote> recordedNotes(const std::filesystem::path& folder);

// Writes a SoundFont 2 whose piano presets (bank 0, GM programs 0-7) play each recorded note over
// the keys nearest to it (transposed by FluidSynth), at its recorded decay, with a 0.3 s release
// when the key (or the pedal) lets go. Each sample is mixed to mono, starts 2 ms before its attack
// (an MP3's encoder delay and leading silence are cut, so onsets are not late) and ends where it
// has decayed 80 dB below its peak. Returns `out`.
std::filesystem::path writeSampledSoundfont(const std::filesystem::path& folder, const std::filesystem::path& out,
                                            const std::string& name);

}  // namespace duet::tools
