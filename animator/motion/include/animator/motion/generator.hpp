#pragma once
// The score-driven motion generator: the violinist's body from the violin part alone, as a pose
// sequence in the pose-CSV format (15 joints, 30 fps, on the reference timeline). Musically right
// by construction:
//  - strokes: the bow changes direction at every stroke; a stroke is one note, or a slur group:
//    notes marked slurred (MIDI CC 68, the legato switch, held over their onsets: the first
//    note under it begins the stroke, the next ones join it) or short notes that follow
//    each other legato (gap <= slurMaxGapSeconds, each <= slurMaxNoteSeconds, at most
//    slurMaxNotes and slurMaxSeconds together). Strokes alternate down (frog -> tip) and up;
//  - bow speed and stroke length from the stroke's duration and dynamics (velocity), eased in
//    and out; bow distribution: a stroke never travels past the frog or the tip, so the bow
//    never runs out;
//  - a bow lift in rests (gaps of restLiftSeconds or more): the bow hand rises and comes back
//    down for the next stroke, without moving along the bow;
//  - string crossings: the bow arm's height per string (the bow plane tilts G, D, A, E);
//  - the left hand moves along the neck with the pitch (higher positions toward the body);
//  - the body sways with the phrase (phraseBars bars) and nods on the beats, more when louder;
//  - it breathes (the chest and shoulders rise and fall, a breath every breathSeconds, fuller in
//    rests); in long rests (restIdleSeconds or more) the weight shifts from foot to foot and the
//    head lifts off the chin rest, onto which it is tilted while playing.
// The right wrist's x is the bow stroke alone, so its turns are the strokes' onsets.
// Pure: notes and beats in, poses out.
#include <nlohmann/json.hpp>
#include <vector>

#include "animator/motion/pose.hpp"
#include "common/config.hpp"
#include "common/midi.hpp"

namespace animator::motion {

// A note of the violin part as the bow sees it (a chord is one entry: its top note).
struct BowNote {
  double start = 0, end = 0;  // reference seconds
  int key = 69;
  int velocity = 80;
  bool slurred = false;  // marked slurred to the previous note (CC 68 held over both onsets)
};
// The part's notes in time order; notes beginning together (a double or triple stop) merge.
std::vector<BowNote> bowNotes(const duet::midi::File& f, int track);

// The string a pitch is played on: 0 = G (below D4), 1 = D, 2 = A, 3 = E (from E5).
int stringForPitch(int midiKey);

// Beats and bar lines in seconds (for the sway and the nod).
struct BeatGrid {
  std::vector<double> beats, bars;
  static BeatGrid of(const duet::midi::File& f);
  static BeatGrid regular(double beatSeconds, int beatsPerBar, double untilS);
};

struct GeneratorConfig {
  double fps = 30;
  // Slur groups (a stroke of several notes).
  double slurMaxGapSeconds = 0.03;
  double slurMaxNoteSeconds = 0.2;
  int slurMaxNotes = 4;
  double slurMaxSeconds = 0.8;
  // Bow: positions from -1 (frog) to +1 (tip); speed in bow units per second at mezzo-forte.
  double bowSpeed = 1.6;
  double dynamicsRange = 0.8;  // speed x (1 - range/2 + range * velocity / 127)
  double minStroke = 0.12;
  double restLiftSeconds = 0.25;
  double liftMetres = 0.05;
  // Left hand: metres along the neck from first position to the highest.
  double neckShiftMetres = 0.12;
  // Body.
  double swayMetres = 0.025;
  double phraseBars = 2;
  double nodMetres = 0.008;
  // Idle: breathing, the head on the chin rest, the weight shifting in long rests.
  double breathSeconds = 4.0;
  double breathMetres = 0.006;     // the chest's rise in a rest (half of it while playing)
  double headTiltMetres = 0.02;    // the head down and toward the violin while playing
  double restIdleSeconds = 1.5;    // a rest this long lifts the head and starts the weight shift ...
  double restRampSeconds = 0.4;    // ... eased in and out over this
  double weightShiftMetres = 0.018;  // the hips' sway from foot to foot in a long rest
  double weightShiftSeconds = 6.0;   // one shift to each side
  // Smoothing of string crossings and shifts (seconds).
  double crossingSeconds = 0.04;
  double shiftSeconds = 0.06;
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, GeneratorConfig& c);
void readConfig(duet::config::Reader& r, GeneratorConfig& c);
nlohmann::json toJson(const GeneratorConfig& c);

struct Stroke {
  double start = 0, end = 0;  // reference seconds: the first note's start, the last note's end
  double from = 0, to = 0;    // bow positions
  std::size_t firstNote = 0, lastNote = 0;
  bool down() const { return to > from; }
};
// Slur groups and bow distribution.
std::vector<Stroke> planStrokes(const std::vector<BowNote>& notes, const GeneratorConfig& cfg);

struct GeneratedMotion {
  PoseSequence poses;          // at cfg.fps from 0 to 1 s after the last note
  std::vector<int> strings;    // per frame: the string being played
  std::vector<double> bow;     // per frame: the bow position
  std::vector<Stroke> strokes;
};
GeneratedMotion generateMotion(const std::vector<BowNote>& notes, const BeatGrid& grid, const GeneratorConfig& cfg = {});
GeneratedMotion generateMotion(const duet::midi::File& f, int violinTrack, const GeneratorConfig& cfg = {});

}  // namespace animator::motion
