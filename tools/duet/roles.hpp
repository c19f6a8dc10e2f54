#pragma once
// Which tracks of a reference MIDI are the piano and which is the violin: from GM programs
// (0-7 pianos, 40 violin) and track names ("piano", "pianoforte", "klavier", "violin", "violino",
// "geige"; case-insensitive). Explicit choices override the guess.
#include <optional>
#include <string>
#include <vector>

#include "common/bundle.hpp"
#include "common/midi.hpp"

namespace duet::tools {

struct RoleChoice {
  std::optional<std::vector<int>> pianoTracks;
  std::optional<int> violinTrack;  // -1 = none
};

// Throws duet::Error when no piano part can be found or a chosen track does not exist.
// `warnings` receives non-fatal findings (no violin part, ambiguous tracks).
bundle::Roles detectRoles(const midi::File& f, const RoleChoice& choice, std::vector<std::string>* warnings);

std::vector<int> parseTrackList(const std::string& text, const std::string& what);

}  // namespace duet::tools
