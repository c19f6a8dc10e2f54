#include <gtest/gtest.h>

#include "common/error.hpp"
#include "duet/roles.hpp"
#include "midi_builder.hpp"

using namespace duet;
using duet::test::buildSmf;
using duet::test::TrackBuilder;

namespace {
TrackBuilder part(const std::string& name, int channel, int program, int pitch) {
  TrackBuilder t;
  t.name(name);
  if (program >= 0) t.program(0, channel, program);
  t.on(0, channel, pitch, 90).off(480, channel, pitch).end();
  return t;
}
}  // namespace

TEST(Roles, FromGmProgramsAndNames) {
  const auto byProgram = midi::parse(buildSmf(1, 480, {part("a", 0, 40, 76), part("b", 1, 0, 48), part("c", 2, 1, 36)}));
  std::vector<std::string> warnings;
  auto r = tools::detectRoles(byProgram, {}, &warnings);
  EXPECT_EQ(r.violinTrack, 0);
  EXPECT_EQ(r.pianoTracks, (std::vector<int>{1, 2}));
  EXPECT_TRUE(warnings.empty());
  const auto byName = midi::parse(buildSmf(1, 480, {part("Violino I", 0, -1, 76), part("Klavier", 1, -1, 48)}));
  r = tools::detectRoles(byName, {}, &warnings);
  EXPECT_EQ(r.violinTrack, 0);
  EXPECT_EQ(r.pianoTracks, (std::vector<int>{1}));
}

TEST(Roles, NoViolinIsTrackingOnlyWithAWarning) {
  const auto f = midi::parse(buildSmf(1, 480, {part("Piano", 0, 0, 60)}));
  std::vector<std::string> warnings;
  const auto r = tools::detectRoles(f, {}, &warnings);
  EXPECT_EQ(r.violinTrack, -1);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("tracking only"), std::string::npos);
}

TEST(Roles, FlagsOverrideAndBadChoicesAreNamed) {
  const auto f = midi::parse(buildSmf(1, 480, {part("x", 0, 71, 76), part("y", 1, 71, 48)}));  // clarinets
  EXPECT_THROW(tools::detectRoles(f, {}, nullptr), Error);  // no piano part found
  tools::RoleChoice c;
  c.pianoTracks = std::vector<int>{1};
  c.violinTrack = 0;
  const auto r = tools::detectRoles(f, c, nullptr);
  EXPECT_EQ(r.violinTrack, 0);
  EXPECT_EQ(r.pianoTracks, (std::vector<int>{1}));
  c.pianoTracks = std::vector<int>{5};
  try {
    tools::detectRoles(f, c, nullptr);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("track 5 does not exist"), std::string::npos);
  }
  EXPECT_THROW(tools::parseTrackList("1,x", "--piano-tracks"), UsageError);
}

// A performance MIDI (ASAP's Sham06.mid, say) resets all 16 channels on its single piano track:
// program and controller messages on channel 10 too. A drum track is told by its notes.
TEST(Roles, ADrumTrackIsToldByItsNotesNotBySetupMessages) {
  TrackBuilder piano;
  piano.name("");
  for (int ch = 0; ch < 16; ++ch) piano.program(0, ch, 0).cc(0, ch, 7, 100).cc(0, ch, 121, 0);
  piano.on(0, 0, 60, 80).off(480, 0, 60).on(0, 0, 64, 80).off(480, 0, 64).end();
  TrackBuilder drums;
  drums.name("Drums").program(0, 9, 0);
  drums.on(0, 9, 36, 100).off(120, 9, 36).on(0, 9, 38, 100).off(120, 9, 38).end();
  const auto f = midi::parse(buildSmf(1, 480, {piano, drums}));
  EXPECT_FALSE(f.tracks[0].playsDrums());
  EXPECT_TRUE(f.tracks[1].playsDrums());
  const auto r = tools::detectRoles(f, {}, nullptr);
  EXPECT_EQ(r.pianoTracks, (std::vector<int>{0}));
  // Only the drum track: still no piano part.
  EXPECT_THROW(tools::detectRoles(midi::parse(buildSmf(1, 480, {drums})), {}, nullptr), Error);
}

// A track without a program change sounds with its channel's program (set on another track),
// or GM's default, the piano: a score's second piano staff often has none (ASAP's Bach prelude
// BWV 848: its left hand was left out of the reference before).
TEST(Roles, ATrackWithoutAProgramPlaysItsChannelsProgramOrThePiano) {
  const auto leftHand = midi::parse(buildSmf(1, 480, {part("", 0, 0, 72), part("", 1, -1, 48)}));
  EXPECT_EQ(tools::detectRoles(leftHand, {}, nullptr).pianoTracks, (std::vector<int>{0, 1}));
  // Channel 2's program is set on the first track: the unnamed third track is that violin.
  TrackBuilder setup;
  setup.program(0, 2, 40).program(0, 1, 0).end();
  const auto shared = midi::parse(buildSmf(1, 480, {setup, part("", 1, -1, 48), part("", 2, -1, 76)}));
  const auto r = tools::detectRoles(shared, {}, nullptr);
  EXPECT_EQ(r.violinTrack, 2);
  EXPECT_EQ(r.pianoTracks, (std::vector<int>{1}));
  // A clarinet channel stays a clarinet.
  TrackBuilder clarinet;
  clarinet.program(0, 3, 71).end();
  EXPECT_THROW(tools::detectRoles(midi::parse(buildSmf(1, 480, {clarinet, part("", 3, -1, 60)})), {}, nullptr), Error);
}
