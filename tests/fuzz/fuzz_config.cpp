// Fuzz target: the tracker's and the animator's config files, read as the programs read them.
// Properties: any JSON is either accepted or turned into a list of named errors (never an
// exception); an accepted config dumps to JSON that reads back without errors to the same dump.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>

#include "common/config.hpp"
#include "animator/io/config.hpp"
#include "fuzz_check.hpp"
#include "tracker/tracker.hpp"

namespace {
// Reads `section` of `j` as the programs do; returns the errors.
template <class Cfg, class Read>
duet::config::Errors readSection(const nlohmann::json& j, const char* section, Read read, Cfg& cfg) {
  duet::config::Errors errors;
  duet::config::Reader root(&j, "", errors.sink());
  auto s = root.child(section);
  read(s, cfg);
  root.finish();
  return errors;
}

template <class Cfg, class Read, class Dump>
void roundTrip(const nlohmann::json& j, const char* section, Read read, Dump dump) {
  Cfg cfg;
  const auto errors = readSection(j, section, read, cfg);
  for (const auto& e : errors.list()) FUZZ_CHECK(!e.empty());
  if (!errors.empty()) return;
  const nlohmann::json dumped = dump(cfg);
  Cfg again;
  FUZZ_CHECK(readSection(dumped, section, read, again).empty());
  FUZZ_CHECK(dump(again) == dumped);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto j = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;
  roundTrip<tracker::TrackerConfig>(
      j, "tracker", [](duet::config::Reader& r, tracker::TrackerConfig& c) { tracker::readConfig(r, c); },
      [](const tracker::TrackerConfig& c) { return nlohmann::json{{"tracker", tracker::toJson(c)}}; });
  roundTrip<animator::io::Config>(
      j, "animator", [](duet::config::Reader& r, animator::io::Config& c) { animator::io::readConfig(r, c); },
      [](const animator::io::Config& c) { return animator::io::toJson(c); });
  return 0;
}
