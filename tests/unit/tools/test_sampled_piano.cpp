// A piano recorded note by note becomes a SoundFont FluidSynth plays (the benchmark's recorded
// pianos): each key sounds its nearest recording at the right pitch, on time although the
// recording starts with silence (as an MP3's encoder delay does), and stops when the key is let go.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "common/midi.hpp"
#include "duet/render.hpp"
#include "duet/sampled_piano.hpp"
#include "midi_builder.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace duet;

namespace {
using duet::test::TempDir;


// A struck-string-like note: `silence` s of nothing, then a decaying tone with two partials.
void writeNote(const fs::path& file, double hz, double silence) {
  audio::Buffer b{44100, 2, {}};
  const int n = static_cast<int>((silence + 3.0) * 44100);
  for (int i = 0; i < n; ++i) {
    const double t = i / 44100.0 - silence;
    const double x = t < 0 ? 0 : std::exp(-t / 0.8) * (0.5 * std::sin(2 * std::numbers::pi * hz * t) + 0.2 * std::sin(4 * std::numbers::pi * hz * t));
    b.samples.push_back(static_cast<float>(x));
    b.samples.push_back(static_cast<float>(x));
  }
  audio::write(file, b);
}

// Power of `hz` in mono[from, from + len) (Goertzel).
double power(const std::vector<float>& mono, int rate, std::size_t from, std::size_t len, double hz) {
  const double w = 2 * std::numbers::pi * hz / rate, c = 2 * std::cos(w);
  double s1 = 0, s2 = 0;
  for (std::size_t i = from; i < from + len && i < mono.size(); ++i) {
    const double s0 = mono[i] + c * s1 - s2;
    s2 = s1, s1 = s0;
  }
  return (s1 * s1 + s2 * s2 - c * s1 * s2) / (double(len) * len);
}

double rms(const std::vector<float>& mono, std::size_t from, std::size_t len) {
  double e = 0;
  for (std::size_t i = from; i < from + len && i < mono.size(); ++i) e += double(mono[i]) * mono[i];
  return std::sqrt(e / len);
}

}  // namespace

TEST(SampledPiano, EveryKeyPlaysItsNearestRecordingAtItsPitchOnTime) {
  TempDir dir("duet-sampled");
  const fs::path notes = dir.path / "notes";
  fs::create_directories(notes);
  writeNote(notes / "A3.wav", 220.0, 0.030);    // with a 30 ms lead like an MP3's
  writeNote(notes / "Cs5v8.wav", 554.37, 0.0);  // another naming scheme
  const auto found = tools::recordedNotes(notes);
  ASSERT_EQ(found.size(), 2u);
  EXPECT_EQ(found[0].pitch, 57);
  EXPECT_EQ(found[1].pitch, 73);
  const auto sf2 = tools::writeSampledSoundfont(notes, dir.path / "piano.sf2", "test piano");

  // C4 (60, from the A3 recording, 3 semitones up) at 0.5 s for 1 s; B5 (83, from C#5) at 2.0 s.
  test::TrackBuilder t;
  t.tempo(0, 500000).program(0, 0, 0).on(480, 0, 60, 100).off(960, 0, 60).on(480, 0, 83, 100).off(960, 0, 83).end(960);
  const auto score = midi::parse(test::buildSmf(0, 480, {t}));
  tools::RenderOptions ro;
  ro.soundfont = sf2;
  ro.tailSeconds = 1.0;
  const auto r = tools::renderMidi(score, ro);
  const auto mono = audio::mixToMono(r.audio);
  const int rate = r.audio.sampleRate;
  auto at = [&](double s) { return static_cast<std::size_t>(s * rate); };

  // On time: the first sample 20 dB under the note's early level lies within 5 ms of 0.5 s.
  const double level = rms(mono, at(0.52), at(0.1));
  ASSERT_GT(level, 1e-3);
  std::size_t first = at(0.4);
  while (first < at(0.6) && std::fabs(mono[first]) < 0.1 * level) ++first;
  EXPECT_NEAR(first / double(rate), 0.5, 0.005);
  EXPECT_LT(rms(mono, at(0.3), at(0.19)), 1e-4);  // nothing before it

  // At its pitch: C4 (261.6 Hz) and not its recording's A3 or a semitone off.
  const double c4 = power(mono, rate, at(0.6), at(0.5), 261.63);
  EXPECT_GT(c4, 20 * power(mono, rate, at(0.6), at(0.5), 220.0));
  EXPECT_GT(c4, 20 * power(mono, rate, at(0.6), at(0.5), 277.18));
  const double b5 = power(mono, rate, at(2.1), at(0.5), 987.77);
  EXPECT_GT(b5, 20 * power(mono, rate, at(2.1), at(0.5), 554.37));
  EXPECT_GT(b5, 20 * power(mono, rate, at(2.1), at(0.5), 932.33));

  // Held, it rings; let go (at 1.5 s, a 0.3 s release), it dies away before the next key.
  EXPECT_GT(rms(mono, at(1.25), at(0.2)), 0.2 * level);
  EXPECT_LT(rms(mono, at(1.86), at(0.13)), 0.02 * level);
  const double b5Level = rms(mono, at(2.02), at(0.1));
  EXPECT_LT(rms(mono, at(3.5), at(0.2)), 0.02 * b5Level);
}

TEST(SampledPiano, AFolderThatIsNotAPianoIsRefusedByName) {
  TempDir dir("duet-sampled-bad");
  EXPECT_THROW(tools::recordedNotes(dir.path / "missing"), Error);
  EXPECT_THROW(tools::recordedNotes(dir.path), Error);  // no notes at all
  writeNote(dir.path / "A4.wav", 440.0, 0);
  writeNote(dir.path / "A4v2.wav", 440.0, 0);
  try {
    tools::recordedNotes(dir.path);
    FAIL() << "two recordings of A4 were accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the same note"), std::string::npos) << e.what();
  }
  fs::remove(dir.path / "A4v2.wav");
  writeNote(dir.path / "H2.wav", 440.0, 0);
  try {
    tools::recordedNotes(dir.path);
    FAIL() << "H2.wav was read as a note";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("H2.wav"), std::string::npos) << e.what();
  }
}
