#pragma once
// A small command-line parser shared by the binaries: "--name value" or "--name=value" options,
// flags without values, positional arguments. Unknown options and missing values throw
// duet::UsageError naming them (main exits with code 2).
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace duet::cli {

struct Option {
  std::string name;  // "--input"
  std::string valueName;  // "FILE"; empty for a flag
  std::string help;
  bool repeatable = false;   // may be given more than once (all() has every value)
  std::string positional;    // non-empty: may also be given as this positional argument
};

class Args {
 public:
  Args(int argc, char** argv, const std::vector<Option>& options, int firstArg = 1);
  // Already parsed (common/app.hpp's parseTable): option name -> values, in order.
  Args(std::multimap<std::string, std::string> values, std::vector<std::string> positional)
      : m_values(std::move(values)), m_positional(std::move(positional)) {}
  bool has(const std::string& name) const { return m_values.count(name) > 0; }
  std::optional<std::string> get(const std::string& name) const;
  std::string require(const std::string& name) const;
  std::string value(const std::string& name, const std::string& fallback) const;
  double number(const std::string& name, double fallback) const;
  std::vector<std::string> all(const std::string& name) const;  // repeated options
  const std::vector<std::string>& positional() const { return m_positional; }

 private:
  std::multimap<std::string, std::string> m_values;
  std::vector<std::string> m_positional;
};

std::string usage(const std::string& synopsis, const std::vector<Option>& options);

// "HOST:PORT" -> (host, port). Throws UsageError on a malformed address.
std::pair<std::string, unsigned short> parseEndpoint(const std::string& text, const std::string& what);

}  // namespace duet::cli
