#pragma once
#include <stdexcept>
#include <string>

namespace duet {

// Setup-time failure with a message that names the problem (file, field, value).
// Thrown only outside real-time paths; main() turns it into exit code 1.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// A command-line misuse (unknown flag, missing value): main() exits with code 2.
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& what) : Error(what) {}
};

}  // namespace duet
