#pragma once
// The symbolic tracker's configuration (tracker/symbolic.hpp has the algorithm); a section of
// TrackerConfig, so one config file tunes both trackers.
#include "common/config.hpp"

namespace tracker {

struct SymbolicConfig {
  double chordSeconds = 0.05;   // reference notes within this of an event's first note join it
  int window = 8;               // an advance passes at most this many events minus one
  double missCost = 0.3;        // per reference note passed unplayed
  double wrongCost = 1.0;       // a note in place of the next event's, not one of its notes
  double extraCost = 0.7;       // a note that is no event's: the path stays where it is
  // A note of the event before the path's (a chord's note that came after the next event's
  // first, or a missed note played late) within orderSeconds of the path's entry there: the
  // miss charged for it is refunded, less orderCost.
  double orderSeconds = 0.2;
  double orderCost = 0.1;
  double lateSeconds = 0.15;    // a chord's note this long after its first costs more ...
  double latePerSecond = 2.0;   // ... this per second later, up to extraCost
  // The timing of an advance: d = |reference time covered - tempo x live time taken|, costing
  // timingWeight x min(timingCap, d / (timingFloorSeconds + timingShare x the larger of the two)).
  double timingWeight = 0.4;
  double timingFloorSeconds = 0.05;
  double timingShare = 0.3;
  double timingCap = 3.0;
  double tempoGain = 0.3;       // a path's tempo moves this share toward each advance's (log domain)
  double jumpCost = 3.0;        // a path started at another place by a note of it, ...
  double jumpPerSecond = 0.05;  // ... plus this per second from the chosen place, ...
  double jumpMaxExtra = 4.0;    // ... up to this more (the same music 200 s away needs more evidence)
  double farSeconds = 1.5;      // the best event farther than this from the chosen path's ...
  double switchMargin = 0.5;    // ... takes over when cheaper by this ...
  int switchHoldNotes = 1;      // ... for this many notes in a row
  double switchHoldSeconds = 0.15;  // ... and this long, ...
  int troubleNotes = 6;         // ... and only from a path whose own-note rate over about this many
  double troubleShare = 0.6;    // notes is below this (a restart; not look-alike music elsewhere)
  double troubleDiscount = 2.0;  // a path in trouble gives way to a far place up to this less switchMargin dearer ...
  int troubleRunNotes = 3;        // ... whose last this many notes were its own
  double tempoWindowSeconds = 3.0;
  double minTempo = 0.3, maxTempo = 3.0;  // reference seconds per live second
  double memberSeconds = 0.05;  // a note of the chosen event places the position at most this past it
  double aheadSeconds = 0.2;    // between notes, at most this past the next event not yet played
  int confidenceNotes = 12;
  double lostShare = 0.35;
  double cueSpreadSeconds = 1.0;  // a cue opens the events this far after the cued place
};
void fields(duet::config::Visitor& v, SymbolicConfig& c);

}  // namespace tracker
