#pragma once
// A performance tempo curve: piecewise-linear bpm over beats (quarter notes of the reference
// MIDI), or a piecewise-linear ratio to the MIDI's own tempo map. It gives a performance timeline
// whose exact relation to the reference timeline is known, for rendering test performances.
//
// File format (text): a header line "beat,bpm" or "beat,ratio", then one "beat,value" per line;
// '#' starts a comment. Between points the value changes linearly in beats; before the first
// and after the last it stays constant. Example: "beat,bpm\n0,80\n64,160\n" is an accelerando
// from 80 to 160 bpm over 16 bars of 4/4: beat 64 is reached after 60*ln(2)*64/80 = 33.3 s.
#include <filesystem>
#include <string>
#include <vector>

#include "common/midi.hpp"

namespace duet {

class TempoCurve {
 public:
  enum class Kind { kBpm, kRatio };
  struct Point {
    double beat;
    double value;
  };

  TempoCurve() = default;  // identity: the MIDI's own timing
  TempoCurve(Kind kind, std::vector<Point> points);
  static TempoCurve load(const std::filesystem::path& path);
  static TempoCurve parse(const std::string& text, const std::string& source);

  bool identity() const { return m_points.empty(); }
  // Performance seconds at a reference beat, given the MIDI's tempo map (needed for kRatio).
  double secondsAtBeat(double beat, const midi::TempoMap& tempo) const;
  // A dense table (step in beats) of (performance seconds, reference seconds, beat).
  struct Sample {
    double performanceSeconds, referenceSeconds, beat;
  };
  std::vector<Sample> table(const midi::TempoMap& tempo, double endBeat, double stepBeats) const;

 private:
  double valueAt(double beat) const;
  Kind m_kind = Kind::kRatio;
  std::vector<Point> m_points;
  // Cumulative seconds at each point (kBpm only), filled by the constructor.
  std::vector<double> m_secondsAtPoint;
};

}  // namespace duet
