#pragma once
// A fresh folder under the system's temp directory for one test, removed with everything in it
// when the test ends. The process id keeps parallel test runs apart.
#include <unistd.h>

#include <filesystem>
#include <string>

namespace duet::test {

struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& name)
      : path(std::filesystem::temp_directory_path() / (name + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace duet::test
