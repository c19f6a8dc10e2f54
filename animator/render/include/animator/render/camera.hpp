#pragma once
// The camera: a few framings of the violinist (and the piano behind), and a director that
// changes framing on the violin part's phrase boundaries, eased (or cut), holding each a
// minimum time and drifting slowly within it. A pure function of reference time, so the window,
// the concert video and a rerun agree frame for frame. No OpenGL.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "animator/motion/generator.hpp"
#include "animator/render/stage.hpp"

namespace animator::render {

struct CameraShot {
  Eigen::Vector3d eye{1.0, 1.45, 3.7};
  Eigen::Vector3d target{0.0, 0.95, 0.0};
  double fovDegrees = 32;
};

enum class Framing { kFull, kWide, kMedium, kClose, kBowSide };
constexpr int kFramings = 5;
const char* framingName(Framing f);
Framing framingByName(const std::string& name);  // throws duet::UsageError naming the choices
// A framing's shot at `u` in [0, 1] of its hold (the slow drift from start to end).
CameraShot shotOf(Framing f, double u = 0.5);

// Phrase starts (reference seconds): the first note, and every note after a rest of at least
// `minRestSeconds` in the violin part.
std::vector<double> phraseStarts(const std::vector<motion::BowNote>& notes, double minRestSeconds);

class CameraDirector {
 public:
  // `camera == "fixed"`: always the full framing, no drift.
  CameraDirector(const StageConfig& cfg, const std::vector<double>& phraseStarts);
  // On the phrase starts of a score's violin track (none: the stage's opening shot throughout).
  static CameraDirector forPiece(const StageConfig& cfg, const duet::midi::File& score, int violinTrack);
  CameraShot at(double refS) const noexcept;
  // The framing in force at refS (the one being eased into counts from its cut).
  Framing framingAt(double refS) const noexcept;
  const std::vector<double>& cuts() const { return m_cuts; }

 private:
  struct Hold {
    Framing framing;
    double from, until;  // reference seconds; until: the next cut (or from + hold at the end)
  };
  CameraShot holdShot(std::size_t i, double refS) const noexcept;
  bool m_fixed = false;
  double m_ease = 0;
  std::vector<double> m_cuts;
  std::vector<Hold> m_holds;  // m_holds[0] starts at -infinity (before the first cut)
};

}  // namespace animator::render
