// The animator's recorder (animator/io/recorder.hpp): chunks placed on the live timeline,
// files bounded by the wall clock whatever live times arrive, a failing write that stops only
// its own output.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <limits>

#include "animator/io/recorder.hpp"
#include "common/audio_file.hpp"

using animator::io::Recorder;
using animator::io::RecorderConfig;
using animator::synth::OutputChunk;
using animator::synth::SoundedNote;

namespace {
constexpr int kRate = 8000;

struct Fixture {
  duet::SpscRing<OutputChunk> chunks{4096};
  duet::SpscRing<SoundedNote> notes{256};
  std::filesystem::path dir;
  Fixture() {
    dir = std::filesystem::temp_directory_path() / ("duet-recorder-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
  }
  ~Fixture() { std::filesystem::remove_all(dir); }
  // `n` chunks of 200 frames from live time `live`, a 0.5 square wave.
  double push(double live, int n) {
    for (int i = 0; i < n; ++i) {
      OutputChunk c;
      c.liveS = live;
      c.frames = 200;
      for (int k = 0; k < 400; ++k) c.stereo[k] = (k / 20) % 2 ? 0.5f : -0.5f;
      EXPECT_TRUE(chunks.push(c));
      live += 200.0 / kRate;
    }
    return live;
  }
};
RecorderConfig config() { return RecorderConfig{kRate, 0.02, 1.0}; }
}  // namespace

TEST(Recorder, PlacesChunksOnTheLiveTimelineWithTheLeadInAsSilence) {
  Fixture f;
  Recorder r(config(), f.chunks, f.notes);
  r.openViolin(f.dir / "violin.wav");
  f.push(2.0, 40);  // 1 s of audio from live time 2 s
  r.drain(3.5);
  r.close();
  EXPECT_EQ(r.written(), static_cast<std::uint64_t>(3 * kRate));
  const auto a = duet::audio::read(f.dir / "violin.wav");
  ASSERT_EQ(a.frames(), static_cast<std::size_t>(3 * kRate));
  EXPECT_EQ(a.samples[2 * (kRate - 1)], 0.0f);           // the lead-in is silence
  EXPECT_NEAR(std::abs(a.samples[2 * 2 * kRate]), 0.5f, 1e-3);  // the music starts at 2 s
  EXPECT_EQ(r.slips(), 0u);
  EXPECT_EQ(r.gapsCut(), 0u);
}

TEST(Recorder, ALiveTimeFarAheadNeverRunsThePastTheWallClock) {
  for (double forged : {1e12, 1e308, std::numeric_limits<double>::infinity(), std::nan("")}) {
    Fixture f;
    Recorder r(config(), f.chunks, f.notes);
    r.openViolin(f.dir / "violin.wav");
    double live = f.push(0.5, 40);  // 0.5 s .. 1.5 s
    r.drain(2.0);
    f.push(forged, 1);  // one chunk where no live time can be
    r.drain(2.1);
    EXPECT_LE(r.written(), static_cast<std::uint64_t>((2.1 + 1.0) * kRate)) << forged;
    EXPECT_EQ(r.gapsCut(), 1u) << forged;
    // The real stream goes on, contiguous after the cut.
    const auto before = r.written();
    live = f.push(live, 40);
    r.drain(3.5);
    EXPECT_EQ(r.written(), before + 40 * 200) << forged;
    r.close();
    EXPECT_TRUE(r.failures().empty());
    EXPECT_LT(std::filesystem::file_size(f.dir / "violin.wav"), 4u * 5 * kRate) << forged;
  }
}

TEST(Recorder, ChunksFasterThanTheWallClockAreNotWritten) {
  Fixture f;
  Recorder r(config(), f.chunks, f.notes);
  f.push(0.0, 400);  // 10 s of audio handed over within the first half second
  r.drain(0.5);
  EXPECT_LE(r.written(), static_cast<std::uint64_t>(1.5 * kRate));
  EXPECT_GT(r.gapsCut(), 0u);
}

TEST(Recorder, AFailingWriteStopsThatOutputOnlyAndNamesTheFile) {
  // A file size limit (as a quota or a full disk would): writes fail with EFBIG.
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  Fixture f;
  Recorder r(config(), f.chunks, f.notes);
  r.openViolin(f.dir / "violin.wav");
  r.openNotes(f.dir / "notes.csv");
  rlimit small = saved;
  small.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  double live = 0.1;
  for (int second = 0; second < 8; ++second) {
    live = f.push(live, 40);
    for (int k = 0; k < 5; ++k) ASSERT_TRUE(f.notes.push(SoundedNote{live, live, 0, 60, 90}));
    r.drain(second + 1.1);
  }
  r.close();
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &saved), 0);
  ASSERT_EQ(r.failures().size(), 1u);
  EXPECT_EQ(r.failures()[0].output, "audio-out");
  EXPECT_NE(r.failures()[0].path.find("violin.wav"), std::string::npos);
  EXPECT_NE(r.failures()[0].reason.find("too large"), std::string::npos) << r.failures()[0].reason;
  // The timeline went on, and the note log has every note.
  EXPECT_GT(r.written(), static_cast<std::uint64_t>(7 * kRate));
  EXPECT_EQ(r.notesLogged(), 40u);
  std::ifstream notes(f.dir / "notes.csv");
  int lines = 0;
  for (std::string l; std::getline(notes, l);) ++lines;
  EXPECT_EQ(lines, 41);
}

TEST(Recorder, AbortStopsALongSilence) {
  Fixture f;
  Recorder r(config(), f.chunks, f.notes);
  r.openViolin(f.dir / "violin.wav");
  f.push(3000.0, 1);  // the lead-in would be 50 minutes of silence
  r.requestAbort();
  r.drain(4000.0);
  EXPECT_LT(std::filesystem::file_size(f.dir / "violin.wav"), 100000u);
}
