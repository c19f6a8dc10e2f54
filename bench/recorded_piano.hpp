#pragma once
// The benchmarks' pianos: a soundfont's name or file, or a piano recorded note by note in
// bench/pianos (bench/pianos/README.md).
#include <filesystem>
#include <iostream>
#include <map>
#include <string>

#include <unistd.h>

#include "animator/synth/synth.hpp"
#include "duet/sampled_piano.hpp"

namespace duet::bench {

// `choice`: fluid / timgm / musescore / csound or a soundfont file (animator::synth::
// resolveSoundfont), "sonivox" for bench/pianos/sonivox's soundfont, or "recorded:NAME" for
// bench/pianos/NAME, built once per process into `work`/pianos/NAME.sf2.
inline std::filesystem::path pianoSound(const std::filesystem::path& work, const std::string& choice) {
  // The piano no choice has seen (bench/pianos/README.md): a soundfont kept in the repository.
  if (choice == "sonivox") return std::filesystem::path(DUET_SOURCE_DIR) / "bench/pianos/sonivox/sonivox.sf3";
  static const std::string kRecorded = "recorded:";
  if (choice.rfind(kRecorded, 0) != 0) return animator::synth::resolveSoundfont(choice);
  const std::string name = choice.substr(kRecorded.size());
  static std::map<std::string, std::filesystem::path> built;
  if (auto it = built.find(name); it != built.end()) return it->second;
  const auto out = work / "pianos" / (name + ".sf2");
  std::cerr << "bench: building " << out.string() << " from bench/pianos/" << name << "\n";
  // Built under this process's own name and renamed into place: two benchmarks started at once
  // (say tracking and --alignment) each get a whole file, never one the other is still writing.
  const auto mine = work / "pianos" / (name + "." + std::to_string(::getpid()) + ".sf2");
  tools::writeSampledSoundfont(std::filesystem::path(DUET_SOURCE_DIR) / "bench/pianos" / name, mine, name);
  std::filesystem::rename(mine, out);
  return built[name] = out;
}

}  // namespace duet::bench
