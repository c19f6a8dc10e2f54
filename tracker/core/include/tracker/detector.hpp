#pragma once
// Music detector (Arzt & Widmer's "any-time" tracker, first stage): is the live input the
// beginning of the piece? The first `templateSeconds` of sounding rehearsal are the template;
// each live frame extends a subsequence DTW of the template against the live stream (the
// template may begin at any live frame). When the mean path cost of a complete match falls
// below `threshold`, music is detected and the template's end is the position. Silence, noise
// and a tuning A do not match a piano's opening and keep the tracker waiting.
//
// Step pattern (1,1), (1,2), (2,1): the live input may play the opening at 0.5x to 2x the
// rehearsal's tempo, and no path can squeeze the template into a moment or stretch it forever.
// Costs are compared per path cell (mean local cost).
//
// Example: template 0.5 s = 25 frames; a live take of the opening matches with cost ~0.1-0.3,
// a tuning tone or hall noise stays above 0.5.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/config.hpp"

namespace tracker {

struct DetectorConfig {
  double templateSeconds = 0.5;
  double threshold = 0.3;   // mean local cost (1 - cosine) of the match
  double minLevelDb = -70;  // frames quieter than this never count as music
  // A match squeezed into fewer live frames than the template (a fast path through a held
  // chord: it fires before the live reached the template's end) puts the start where the
  // template's first frame plus the live frames since would be at the rehearsal's tempo, not at
  // the template's end (Kreutzer b200: 0.25 s ahead at the start otherwise).
  bool squeezedStart = true;
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, DetectorConfig& c);
void readConfig(duet::config::Reader& r, DetectorConfig& c);

// Not thread-safe; process() is realtime-safe.
class MusicDetector {
 public:
  // `rehearsal` rows from `startFrame` on are the template (must outlive the detector).
  MusicDetector(const DetectorConfig& cfg, const float* rehearsal, std::size_t frames, int dims,
                std::size_t startFrame, double hopSeconds);
  // One live frame. Returns true when the opening is recognised (from then on it stays true
  // until reset()).
  bool process(const float* live, double levelDb) noexcept;
  void reset() noexcept;
  bool detected() const { return m_detected; }
  // The rehearsal frame where a detected match puts the live now (templateEnd(), or earlier
  // for a squeezed match with squeezedStart).
  std::size_t startFrame() const;
  double cost() const { return m_cost; }            // best complete-match cost of the last frame
  std::size_t templateEnd() const { return m_end; }  // rehearsal frame at the template's end
  std::size_t templateLength() const { return m_len; }
  // Live frames the detected match spans (0 before a detection). Fewer than the template's
  // length: the opening was matched faster than the rehearsal played it.
  std::size_t matchFrames() const { return m_liveFrames; }

 private:
  DetectorConfig m_cfg;
  const float* m_tpl;
  std::size_t m_len;
  int m_dims;
  std::size_t m_end;
  // Columns t, t-1, t-2 of the match: cumulative cost, cells on the path, local cost.
  std::vector<double> m_D, m_L, m_d, m_D1, m_L1, m_d1, m_D2, m_L2;
  std::vector<double> m_S, m_S1, m_S2;  // the live frame at which each cell's path began
  std::size_t m_liveFrames = 0;
  std::int64_t m_t = 0;
  bool m_detected = false;
  double m_cost = 1.0;
};

}  // namespace tracker
