#pragma once
// The hands that play (after the instruments are bound, binding.hpp):
//  - the left hand holds the violin's neck: the wrist below it on the G string's side, the palm
//    toward the fingerboard, the knuckle line along the neck at the hand's position (the first
//    finger's base semitone of its position, fingering.hpp), sliding along the neck on shifts;
//    each finger curls over to its string, the one playing pressed onto its stop (the pitch's
//    place on the string by the 12-TET rule from the bridge) from just before the onset to the
//    note's end, the others hovering above their places; on long notes the hand rocks along the
//    string (vibrato);
//  - the right hand holds the bow: over the stick at the frog, pronated toward the tip, the
//    stick under the fingers' middle joints (the bow is re-bound through that grip, still aimed
//    at the contact point), thumb bent, fingers curled, a little more at a bow change;
//  - fingers are solved per finger by cyclic coordinate descent over their three flexion hinges
//    and the knuckle's spread, within joint limits.
// Pure (Eigen); apply() does not allocate.
#include <Eigen/Geometry>

#include "animator/motion/binding.hpp"
#include "animator/motion/fingering.hpp"
#include "animator/motion/ik.hpp"
#include "common/config.hpp"

namespace animator::motion {

// The strings and fingerboard in the violin's frame (the avatar's violin: y toward the scroll,
// z out of the top plate, the G string at +x).
struct ViolinGeometry {
  double bridgeY = 0.19, nutY = 0.52;          // the strings' sounding length: 0.33 m
  double bridgeZ = 0.063, nutZ = 0.055;        // their height
  double bridgeSpread = 0.012, nutSpread = 0.008;  // G at +spread .. E at -spread
  double fingerboardEndY = 0.22;               // the fingerboard from here to the nut ...
  double fingerboardClearance = 0.004;         // ... this far below the strings
  // The point of `string` at `fromBridge` (a share of the length: 1 at the nut).
  Eigen::Vector3d stringPoint(int string, double fromBridge) const;
  // The stop of `semitones` above the open string.
  Eigen::Vector3d stop(int string, int semitones) const { return stringPoint(string, stopFromBridge(semitones)); }
  // The fingerboard's top at along-the-neck y (violin frame z), for "no finger through the neck".
  double fingerboardTop(double y) const;
};

struct HandConfig {
  double pressMetres = 0.0015;    // a stopped string is pressed this far below its line
  double hoverMetres = 0.012;     // lifted fingers stay this far above their places
  double pressLeadSeconds = 0.03; // the finger lands this long before the onset
  double knuckleOut = 0.030;      // the knuckle line: this far beside the neck's centre (toward G) ...
  double knuckleUp = 0.066;       // ... at this height in the violin's frame ...
  double knuckleAlong = 0.0;      // ... and this far along the neck from the position's middle stop,
  double handFollow = 0.45;        // ... moved this share of the way to put the playing finger's knuckle at its stop
  //                                 (the stops of a position span more of the neck than the knuckles)
  double vibratoMinSeconds = 0.35;  // notes at least this long get vibrato ...
  double vibratoMetres = 0.0025;  // ... rocking this far along the string ...
  double vibratoHz = 5.5;         // ... at this rate, after ...
  double vibratoDelaySeconds = 0.12;  // ... this long into the note, ...
  double vibratoRampSeconds = 0.15;   // ... growing from nothing over this (and fading over the note's last half of it)
  double bowChangeFlexDegrees = 12;   // the bow fingers' extra flexion at a bow change
  double bowPronationDegrees = 30;    // the bow hand's fingers lean this far toward the tip
  double gripDepth = 0.016;           // the stick passes this far under the middle finger's middle joint ...
  double gripAlong = 0.02;            // ... this far up the stick from the frog
};

// Every key of the section, once (common/config.hpp): the animator's `hands` section.
void fields(duet::config::Visitor& v, HandConfig& c);

// What the left hand does at an instant: the note it plays (or is about to), how far into it.
struct LeftHand {
  Stop stop;               // the fingering of the note
  double handSemitones = 2; // where the hand is along the neck (its first finger's semitone), eased on shifts
  bool pressed = false;    // the finger is down
  double vibrato = 0;      // metres along the string toward the bridge (+) or the nut (-)
  Stop next;               // the note after: the hand's lean toward the playing finger eases ...
  double toNext = 0;       // ... this far toward the next note's finger (0: this note's, 1: the next's)
};

class HandPoser {
 public:
  HandPoser(const Rig& rig, const HandConfig& cfg = {}, const ViolinGeometry& geo = {});
  // Both hands on `pose` (in place), and the bow re-bound into the right hand's grip (its stick
  // still aimed at the contact point). `bowChange`: 0..1, how near a bow change is.
  void apply(RigPose& pose, InstrumentPose& inst, const LeftHand& left, double bowChange = 0) const noexcept;
  // The tip of finger `finger` (0 thumb .. 4 little) of hand `side` in a pose (world).
  Eigen::Vector3d fingertip(const RigPose& pose, int side, int finger) const;
  const ViolinGeometry& geometry() const { return m_geo; }

 private:
  void solveFinger(RigPose& pose, int side, int finger, const Eigen::Vector3d& target) const noexcept;
  Rig m_rig;
  HandConfig m_cfg;
  ViolinGeometry m_geo;
};

}  // namespace animator::motion
