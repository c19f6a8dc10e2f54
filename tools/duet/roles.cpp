#include "duet/roles.hpp"

#include <algorithm>
#include <array>
#include <sstream>

#include "common/error.hpp"

namespace duet::tools {
namespace {
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), ::tolower);
  return s;
}
bool nameHas(const midi::Track& t, std::initializer_list<const char*> words) {
  const std::string n = lower(t.name + " " + t.instrumentName);
  return std::any_of(words.begin(), words.end(), [&](const char* w) { return n.find(w) != std::string::npos; });
}
// The GM program a track's notes sound with: its own first program change; without one, the
// first program change on its notes' (most used) channel in any track; without that, GM's
// default, 0 (Acoustic Grand Piano). A score's second piano staff often has no program change.
int soundingProgram(const midi::File& f, const midi::Track& t) {
  if (t.program >= 0) return t.program;
  std::array<int, 16> uses{};
  for (const auto& n : t.notes) ++uses[n.channel & 15];
  const int channel = static_cast<int>(std::max_element(uses.begin(), uses.end()) - uses.begin());
  const midi::Event* first = nullptr;
  for (const auto& other : f.tracks)
    for (const auto& e : other.events)
      if (e.kind == midi::EventKind::kProgramChange && e.channel == channel && (!first || e.tick < first->tick)) first = &e;
  return first ? first->a : 0;
}
}  // namespace

std::vector<int> parseTrackList(const std::string& text, const std::string& what) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 65535)
      throw UsageError(what + ": '" + text + "' must be a comma-separated list of track numbers");
    out.push_back(static_cast<int>(v));
  }
  if (out.empty()) throw UsageError(what + ": empty track list");
  return out;
}

bundle::Roles detectRoles(const midi::File& f, const RoleChoice& choice, std::vector<std::string>* warnings) {
  const int n = static_cast<int>(f.tracks.size());
  auto check = [&](int t, const char* what) {
    if (t < 0 || t >= n)
      throw Error(std::string(what) + ": track " + std::to_string(t) + " does not exist (the file has " +
                  std::to_string(n) + " tracks, 0.." + std::to_string(n - 1) + ")");
    if (f.tracks[static_cast<std::size_t>(t)].notes.empty())
      throw Error(std::string(what) + ": track " + std::to_string(t) + " has no notes");
  };
  bundle::Roles roles;
  if (choice.violinTrack) {
    roles.violinTrack = *choice.violinTrack;
    if (roles.violinTrack >= 0) check(roles.violinTrack, "--violin-track");
  } else {
    std::vector<int> found;
    for (int i = 0; i < n; ++i) {
      const auto& t = f.tracks[static_cast<std::size_t>(i)];
      if (t.notes.empty() || t.playsDrums()) continue;
      if (soundingProgram(f, t) == 40 || (t.program < 0 && nameHas(t, {"violin", "violino", "geige", "violon"})))
        found.push_back(i);
    }
    if (found.size() > 1 && warnings)
      warnings->push_back("several violin-like tracks; using track " + std::to_string(found[0]) +
                          " (choose with --violin-track)");
    roles.violinTrack = found.empty() ? -1 : found[0];
    if (found.empty() && warnings)
      warnings->push_back("no violin part found (GM program 40 or a track named 'violin'): "
                          "the bundle is for tracking only");
  }
  if (choice.pianoTracks) {
    for (int t : *choice.pianoTracks) check(t, "--piano-tracks");
    roles.pianoTracks = *choice.pianoTracks;
  } else {
    for (int i = 0; i < n; ++i) {
      const auto& t = f.tracks[static_cast<std::size_t>(i)];
      if (t.notes.empty() || i == roles.violinTrack || t.playsDrums()) continue;
      const int program = soundingProgram(f, t);
      const bool pianoProgram = program >= 0 && program <= 7;
      const bool pianoName = nameHas(t, {"piano", "klavier", "pianoforte", "cembalo", "keyboard"});
      if (pianoProgram || (t.program < 0 && pianoName)) roles.pianoTracks.push_back(i);
    }
    if (roles.pianoTracks.empty())
      throw Error("no piano part found (GM programs 0-7 or tracks named 'piano'); choose with --piano-tracks");
  }
  if (std::find(roles.pianoTracks.begin(), roles.pianoTracks.end(), roles.violinTrack) != roles.pianoTracks.end())
    throw Error("track " + std::to_string(roles.violinTrack) + " cannot be both the piano and the violin");
  return roles;
}

}  // namespace duet::tools
