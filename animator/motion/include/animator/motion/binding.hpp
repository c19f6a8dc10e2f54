#pragma once
// Instrument binding (the paper's Figure 5), re-solved after every skeleton update:
//  - the violin's origin (the bottom of the chinrest) sits between the left shoulder and the
//    neck, its y axis toward the left hand, its top plate turned up and tilted toward the bow;
//  - the bow's origin (the frog) is in the right hand, its stick (y) aimed at the contact point
//    between bridge and fingerboard on the string being played (G, D, A, E: the bow plane tilts
//    per string).
// Pure (Eigen).
#include <Eigen/Geometry>

#include "animator/motion/generator.hpp"
#include "animator/motion/ik.hpp"

namespace animator::motion {

struct InstrumentPose {
  Eigen::Affine3d violin = Eigen::Affine3d::Identity();  // violin frame -> world
  Eigen::Affine3d bow = Eigen::Affine3d::Identity();     // bow frame -> world
  Eigen::Vector3d contact = Eigen::Vector3d::Zero();     // where the bow meets the string
};

struct BindingConfig {
  double chinOffset = 0.04;    // the chinrest sits this far below the shoulder-neck midpoint
  double tiltDegrees = 30;     // the top plate's tilt toward the bow arm about the violin's y
  double contactAlong = 0.20;  // contact point: this far from the origin along the violin's y
  double stringHeight = 0.06;  // ... and this far above the body
  double stringSpread = 0.012; // G .. E lie across x within +- this
};

InstrumentPose bindInstruments(const RigPose& pose, int string, const BindingConfig& cfg = {});

}  // namespace animator::motion
