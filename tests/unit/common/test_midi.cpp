#include <gtest/gtest.h>

#include "common/error.hpp"
#include "common/midi.hpp"
#include "midi_builder.hpp"

using namespace duet;
using duet::test::buildSmf;
using duet::test::TrackBuilder;

TEST(Midi, TempoMapConvertsTicksSecondsAndBeats) {
  TrackBuilder t;
  t.tempo(0, 500000).tempo(960, 1000000).on(480, 0, 60, 100).off(480, 0, 60).end();
  const auto f = midi::parse(buildSmf(0, 480, {t}));
  EXPECT_EQ(f.format, 0);
  // 960 ticks at 120 bpm = 1 s, then 480 at 60 bpm = 1 s.
  ASSERT_EQ(f.tracks[0].notes.size(), 1u);
  const auto& n = f.tracks[0].notes[0];
  EXPECT_NEAR(n.onSeconds, 2.0, 1e-9);
  EXPECT_NEAR(n.offSeconds, 3.0, 1e-9);
  EXPECT_NEAR(n.onBeats, 3.0, 1e-9);
  EXPECT_NEAR(f.tempo.secondsToBeats(2.5), 3.5, 1e-9);
  EXPECT_NEAR(f.tempo.beatsToSeconds(1.0), 0.5, 1e-9);
  EXPECT_NEAR(f.tempo.bpmAtSeconds(2.5), 60.0, 1e-9);
}

TEST(Midi, RunningStatusAndVelocityZeroNoteOff) {
  TrackBuilder t;
  // 0x90 once, then data bytes only (running status); velocity 0 ends the note.
  t.delta(0).raw({0x90, 60, 100}).delta(240).raw({62, 90}).delta(240).raw({60, 0}).delta(240).raw({62, 0}).end();
  const auto f = midi::parse(buildSmf(0, 480, {t}));
  ASSERT_EQ(f.tracks[0].notes.size(), 2u);
  EXPECT_EQ(f.tracks[0].notes[0].pitch, 60);
  EXPECT_NEAR(f.tracks[0].notes[0].offBeats, 1.0, 1e-9);
  EXPECT_EQ(f.tracks[0].notes[1].pitch, 62);
  EXPECT_EQ(f.tracks[0].notes[1].velocity, 90);
  EXPECT_NEAR(f.tracks[0].notes[1].offBeats, 1.5, 1e-9);
}

TEST(Midi, Format1TracksNamesProgramsAndTempoFromTrackZero) {
  const auto f = midi::parse(duet::test::smallDuet(2, 120));
  EXPECT_EQ(f.format, 1);
  ASSERT_EQ(f.tracks.size(), 3u);
  EXPECT_EQ(f.tracks[1].name, "Violin");
  EXPECT_EQ(f.tracks[1].program, 40);
  EXPECT_EQ(f.tracks[2].program, 0);
  EXPECT_EQ(f.tracks[2].notes.size(), 2u * 4u * 3u);
  EXPECT_EQ(f.tracks[1].notes.size(), 4u);
  EXPECT_NEAR(f.tracks[1].notes[1].onSeconds, 1.0, 1e-9);  // half note at 120 bpm
  EXPECT_NEAR(f.barAtBeats(4.0), 2.0, 1e-9);
  EXPECT_STREQ(midi::gmProgramName(40), "Violin");
}

TEST(Midi, SustainPedalExtendsSoundingEnd) {
  TrackBuilder t;
  t.cc(0, 0, 64, 127).on(0, 0, 60, 100).off(480, 0, 60).cc(480, 0, 64, 0).end();
  const auto f = midi::parse(buildSmf(0, 480, {t}));
  const auto& n = f.tracks[0].notes[0];
  EXPECT_NEAR(n.offSeconds, 0.5, 1e-9);
  EXPECT_NEAR(n.soundingOffSeconds, 1.0, 1e-9);
}

TEST(Midi, TimeSignatureChangeStartsANewBar) {
  TrackBuilder t;
  // 3/4 for 2.5 bars (an incomplete bar), then 4/4.
  t.timeSig(0, 3, 2).timeSig(480 * 7, 4, 2).on(0, 0, 60, 90).off(480, 0, 60).end();
  const auto f = midi::parse(buildSmf(0, 480, {t}));
  EXPECT_NEAR(f.barAtBeats(7.0), 4.0, 1e-9);
  EXPECT_NEAR(f.beatsAtBar(5.0), 11.0, 1e-9);
}

TEST(Midi, WriteReadRoundTripAndExcerpt) {
  const auto f = midi::parse(duet::test::smallDuet(4, 100));
  const auto again = midi::parse(midi::serialize(f));
  ASSERT_EQ(again.tracks.size(), f.tracks.size());
  for (std::size_t i = 0; i < f.tracks.size(); ++i) {
    ASSERT_EQ(again.tracks[i].notes.size(), f.tracks[i].notes.size());
    for (std::size_t k = 0; k < f.tracks[i].notes.size(); ++k)
      EXPECT_NEAR(again.tracks[i].notes[k].onSeconds, f.tracks[i].notes[k].onSeconds, 1e-9);
  }
  // Bars 2..3 (beats 4..12): the violin's 4 half notes, tempo restated at tick 0.
  const auto ex = midi::excerpt(f, 4.0, 12.0);
  EXPECT_EQ(ex.tracks[1].notes.size(), 4u);
  EXPECT_EQ(ex.tracks[1].program, 40);
  EXPECT_NEAR(ex.tempo.bpmAtSeconds(0.0), 100.0, 1e-6);
  EXPECT_NEAR(ex.tracks[1].notes[0].onSeconds, 0.0, 1e-9);
}

TEST(Midi, RepeatPlaysTheExcerptAgainAndAgain) {
  const auto f = midi::parse(duet::test::smallDuet(4, 100));
  const auto ex = midi::excerpt(f, 4.0, 12.0);  // 8 beats at 100 bpm: 4.8 s
  const auto three = midi::repeat(ex, 3);
  ASSERT_EQ(three.tracks[1].notes.size(), 12u);
  EXPECT_NEAR(three.durationSeconds, 3 * 4.8, 1e-6);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(three.tracks[1].notes[k + 4].onSeconds, ex.tracks[1].notes[k].onSeconds + 4.8, 1e-9);
    EXPECT_NEAR(three.tracks[1].notes[k + 8].onSeconds, ex.tracks[1].notes[k].onSeconds + 9.6, 1e-9);
  }
  EXPECT_THROW(midi::repeat(ex, 0), duet::Error);
}

// Corrupt files: each must be rejected with a message that says what is wrong.
struct CorruptCase {
  const char* name;
  std::vector<std::uint8_t> bytes;
  const char* expected;
};

class MidiCorrupt : public ::testing::TestWithParam<int> {};

std::vector<CorruptCase> corruptCases() {
  std::vector<CorruptCase> cases;
  TrackBuilder good;
  good.on(0, 0, 60, 100).off(480, 0, 60).end();
  const auto valid = buildSmf(0, 480, {good});
  cases.push_back({"empty", {}, "not a Standard MIDI File"});
  cases.push_back({"not midi", {'R', 'I', 'F', 'F', 0, 0, 0, 0, 'W', 'A', 'V', 'E', 0, 0}, "not a Standard MIDI File"});
  auto truncated = valid;
  truncated.resize(valid.size() - 5);
  cases.push_back({"truncated track", truncated, "remain"});
  auto wrongCount = valid;
  wrongCount[11] = 3;  // header says 3 tracks, format 0
  cases.push_back({"format 0 with 3 tracks", wrongCount, "format 0 file declares 3 tracks"});
  TrackBuilder noStatus;
  noStatus.delta(0).raw({60, 100}).end();
  cases.push_back({"data without status", buildSmf(0, 480, {noStatus}), "running status not set"});
  TrackBuilder longVar;
  longVar.raw({0x81, 0x81, 0x81, 0x81, 0x01, 0x90, 60, 100}).end();
  cases.push_back({"varlen of 5 bytes", buildSmf(0, 480, {longVar}), "longer than 4 bytes"});
  TrackBuilder badTempo;
  badTempo.delta(0).raw({0xFF, 0x51, 0x02, 0x07, 0xA1}).end();
  cases.push_back({"tempo of length 2", buildSmf(0, 480, {badTempo}), "tempo meta event has length 2"});
  TrackBuilder highData;
  highData.delta(0).raw({0x90, 0x80, 100}).end();
  cases.push_back({"data byte with high bit", buildSmf(0, 480, {highData}), "high bit"});
  TrackBuilder sysRealtime;
  sysRealtime.delta(0).raw({0xF8}).end();
  cases.push_back({"realtime status in file", buildSmf(0, 480, {sysRealtime}), "not allowed"});
  cases.push_back({"division 0", buildSmf(0, 0, {good}), "division of 0"});
  auto missingTrack = buildSmf(1, 480, {good});
  missingTrack[11] = 2;
  cases.push_back({"missing track", missingTrack, "declares 2 tracks but the file holds 1"});
  cases.push_back({"format 2", buildSmf(2, 480, {good}), "format 2"});
  return cases;
}

TEST(Midi, CorruptFilesAreRejectedClearly) {
  for (const auto& c : corruptCases()) {
    try {
      midi::parse(c.bytes, "case.mid");
      ADD_FAILURE() << c.name << ": accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(c.expected), std::string::npos) << c.name << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("case.mid"), std::string::npos) << c.name;
    }
  }
}

TEST(Midi, RandomBytesNeverCrash) {
  std::uint32_t seed = 12345;
  const auto valid = duet::test::smallDuet(2, 120);
  int rejected = 0;
  for (int iter = 0; iter < 2000; ++iter) {
    auto b = valid;
    for (int k = 0; k < 4; ++k) {
      seed = seed * 1664525u + 1013904223u;
      b[14 + seed % (b.size() - 14)] = static_cast<std::uint8_t>(seed >> 24);
    }
    try {
      midi::parse(b);
    } catch (const Error&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);  // some mutations must be caught, none may crash
}

TEST(Midi, MissingFileNamesThePath) {
  try {
    midi::read("/nonexistent/piece.mid");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/piece.mid"), std::string::npos);
  }
}
