// Fuzz target: a piece bundle's manifest (JSON text -> validated Manifest). Properties: any
// text is refused with duet::Error only; an accepted manifest writes back to JSON that is
// accepted again and equal.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>

#include "common/bundle.hpp"
#include "common/error.hpp"
#include "fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto j = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;  // the loader reports the line and column; not this target's concern
  duet::bundle::Manifest m;
  try {
    m = duet::bundle::manifestFromJson(j, "fuzz/manifest.json");
  } catch (const duet::Error&) {
    return 0;
  }
  const auto written = duet::bundle::toJson(m);
  const auto back = duet::bundle::manifestFromJson(written, "round-trip/manifest.json");
  FUZZ_CHECK(duet::bundle::toJson(back) == written);
  return 0;
}
