#include "commands.hpp"

#include "common/error.hpp"
#include "duet/roles.hpp"

namespace duet::commands {

std::vector<int> tracksFor(const std::string& choice, const duet::midi::File& f) {
  if (choice == "all") return {};
  if (choice == "piano" || choice == "violin") {
    std::vector<std::string> warnings;
    const auto roles = duet::tools::detectRoles(f, {}, &warnings);
    if (choice == "piano") return roles.pianoTracks;
    if (roles.violinTrack < 0) throw duet::Error("--tracks violin: the file has no violin part");
    return {roles.violinTrack};
  }
  return duet::tools::parseTrackList(choice, "--tracks");
}

}  // namespace duet::commands
