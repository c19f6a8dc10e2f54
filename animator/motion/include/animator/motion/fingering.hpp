#pragma once
// Left-hand fingering of a violin part: for each note a string, a position and a finger, from the
// pitch and its neighbours (the string / position / finger targets of published fingering
// models, e.g. SyncViolinist; the cost structure after Maezawa et al. 2012's HMM, simplified to a
// Viterbi over explicit costs):
//  - strings G3 D4 A4 E5; first to fifth position; in position p the first finger stops the
//    semitone base(p) above the open string (2, 3, 5, 7, 8: B on the A string in first position),
//    the second one or two above it, the third three or four, the fourth five (six: an
//    extension);
//  - an open string is finger 0 and leaves the hand where it is;
//  - costs: a shift per position moved (less when an open string gives the hand time), a string
//    crossing per string, a higher position, an open string (a player's colour), an extension,
//    the same finger on two different stopped notes in a row.
// Pitches below G3 are played as the open G (flagged), above the fifth position's reach on E as
// its fourth finger (flagged). Pure.
#include <array>
#include <vector>

namespace animator::motion {

inline constexpr std::array<int, 4> kOpenStrings = {55, 62, 69, 76};  // G3 D4 A4 E5

struct Stop {
  int string = 2;     // 0 G .. 3 E
  int position = 1;   // 1 .. 5
  int finger = 0;     // 0 open, 1 index .. 4 little
  int semitones = 0;  // above the open string (0: open)
  bool outOfRange = false;
};

struct FingeringConfig {
  int maxPosition = 5;
  double shiftCost = 1.0;        // per position moved between two stopped notes
  double shiftOverOpen = 0.3;    // ... this share of it when either is an open string
  double crossCost = 0.3;        // per string crossed
  double positionCost = 0.25;    // per position above the first
  double openCost = 0.15;        // an open string instead of a stopped one
  double extensionCost = 1.5;    // the fourth finger's extension (six above the first finger's base): a shift is likelier
  double sameFingerCost = 0.6;   // the same finger on two different stopped notes in a row
};

// The first finger's semitones above the open string in position p (1..5).
int positionBase(int position);
// The stop's distance from the bridge as a share of the string's length (12-TET): 2^(-n/12).
double stopFromBridge(int semitones);
// One Stop per key (MIDI note number), in order.
std::vector<Stop> planFingering(const std::vector<int>& keys, const FingeringConfig& cfg = {});

}  // namespace animator::motion
