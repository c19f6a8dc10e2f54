#pragma once
// The virtual violin in the room (issue 14). The tracker's microphone hears the violin the
// animator plays from the loudspeakers; its notes (and their onsets, and the chroma they add)
// pull the tracker toward places where the *piano* has those pitches. The tracker knows the
// violin part and where the animator is playing it: at a rehearsal frame the violin's sounding
// notes are known, so their harmonics' bins are masked out of the features, the same way in the
// rehearsal's frames (once, at load) and in the live frame (at the position the packets report,
// which is where the violin plays), and each feature part is renormalised to its weight.
//
// Pure, realtime-safe apply(): the masks are precomputed per rehearsal frame (CSR lists of bins).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/config.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/features.hpp"

namespace tracker {

struct ViolinMaskConfig {
  bool enabled = false;  // opt-in: measured no gain on real music yet (tracker/README.md)
  int harmonics = 8;            // partials masked per violin note (1 = the fundamental only)
  double beforeSeconds = 0.15;  // a note counts from this long before its onset (the animator may lead)
  double afterSeconds = 0.15;   // and this long after its end (release, and the analysis window)
  bool onsetsOnly = true;       // mask the onset part only (the spectrum and chroma keep the violin)
  bool keepPianoBins = true;    // bins the piano part sounds in at the same time stay
};
// Every key of the section, once: name, range, doc (common/config.hpp).
void fields(duet::config::Visitor& v, ViolinMaskConfig& c);
void readConfig(duet::config::Reader& r, ViolinMaskConfig& c);

class ViolinMask {
 public:
  // violinNotes: the violin part on the reference timeline (seconds); the rehearsal frames are
  // mapped there by rehearsalToReference. No notes (a tracking-only bundle) or a disabled
  // config: an empty mask that changes nothing.
  // pianoNotes (optional): the piano part on the same timeline; bins a piano note sounds in at
  // the same time are not masked (they carry the piano's own onsets, and a leak there adds to
  // onsets that are really there), unless keepPianoBins is off.
  ViolinMask(const ViolinMaskConfig& cfg, const FeatureConfig& features, const std::vector<duet::midi::Note>& violinNotes,
             const duet::MonotoneMap& rehearsalToReference, std::size_t rehearsalFrames,
             const std::vector<duet::midi::Note>& pianoNotes = {});
  bool empty() const { return m_list.empty(); }
  std::size_t maskedBins(std::size_t frame) const {
    return frame + 1 < m_start.size() ? m_start[frame + 1] - m_start[frame] : 0;
  }
  // Masks the bins the violin sounds in at rehearsal frame `frame` out of a feature vector (as
  // FeatureExtractor writes it) and renormalises its parts. Realtime-safe.
  void apply(std::size_t frame, float* features) const noexcept;
  // Every frame of a feature matrix (rows x dims), each with its own frame's mask.
  void applyAll(float* rows, std::size_t count) const noexcept;

 private:
  FeatureConfig m_fc;
  bool m_onsetsOnly = false;
  int m_bins = 0, m_dims = 0;
  std::vector<int> m_chromaOf;         // spectrum bin -> pitch class
  std::vector<std::uint32_t> m_start;  // frame -> first entry in m_list (frames + 1 entries)
  std::vector<std::uint16_t> m_list;   // masked spectrum bins, frame after frame
};

}  // namespace tracker
