#pragma once
// Where the data Duet ships (models/, configs/, pieces/) is found at run time:
//   1. $DUET_DATA_DIR, when set (then nowhere else);
//   2. <prefix>/share/duet beside an installed binary (<prefix>/bin/duet, `cmake --install`);
//   3. the source tree the binary was built from (running from build/bin).
#include <filesystem>
#include <string>

namespace duet {

// The first <place>/relative that exists; throws duet::Error naming every place looked in.
std::filesystem::path dataFile(const std::string& relative);

}  // namespace duet
