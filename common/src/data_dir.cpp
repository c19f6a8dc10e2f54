#include "common/data_dir.hpp"

#include <cstdlib>
#include <system_error>
#include <vector>

#include "common/error.hpp"

namespace duet {
namespace {
std::vector<std::filesystem::path> candidates() {
  if (const char* env = std::getenv("DUET_DATA_DIR"); env && *env) return {env};  // set: the only place
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) out.push_back(exe.parent_path().parent_path() / "share" / "duet");
  out.emplace_back(DUET_SOURCE_DIR);
  return out;
}
}  // namespace

std::filesystem::path dataFile(const std::string& relative) {
  std::string looked;
  std::error_code ec;
  for (const auto& d : candidates()) {
    const auto p = d / relative;
    if (std::filesystem::exists(p, ec)) return p;
    looked += (looked.empty() ? "" : ", ") + p.string();
  }
  throw Error(relative + ": not found (looked in " + looked + "; set DUET_DATA_DIR to the folder holding models/ and configs/)");
}

}  // namespace duet
