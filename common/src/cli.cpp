#include "common/cli.hpp"

#include <algorithm>
#include <cstdlib>
#include <sstream>

#include "common/error.hpp"

namespace duet::cli {

Args::Args(int argc, char** argv, const std::vector<Option>& options, int firstArg) {
  for (int i = firstArg; i < argc; ++i) {
    std::string a = argv[i];
    if (a.rfind("--", 0) != 0 || a == "--") {
      m_positional.push_back(a);
      continue;
    }
    std::optional<std::string> inlineValue;
    if (auto eq = a.find('='); eq != std::string::npos) {
      inlineValue = a.substr(eq + 1);
      a.resize(eq);
    }
    auto it = std::find_if(options.begin(), options.end(), [&](const Option& o) { return o.name == a; });
    if (it == options.end()) throw UsageError("unknown option '" + a + "' (see --help)");
    if (it->valueName.empty()) {
      if (inlineValue) throw UsageError("option '" + a + "' takes no value");
      m_values.emplace(a, "");
    } else if (inlineValue) {
      m_values.emplace(a, *inlineValue);
    } else {
      if (i + 1 >= argc) throw UsageError("option '" + a + "' needs a value (" + it->valueName + ")");
      m_values.emplace(a, argv[++i]);
    }
  }
}

std::optional<std::string> Args::get(const std::string& name) const {
  auto it = m_values.find(name);
  if (it == m_values.end()) return std::nullopt;
  return it->second;
}

std::string Args::require(const std::string& name) const {
  auto v = get(name);
  if (!v) throw UsageError("missing required option '" + name + "' (see --help)");
  return *v;
}

std::string Args::value(const std::string& name, const std::string& fallback) const {
  return get(name).value_or(fallback);
}

double Args::number(const std::string& name, double fallback) const {
  auto v = get(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double d = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0') throw UsageError("option '" + name + "' expects a number, got '" + *v + "'");
  return d;
}

std::vector<std::string> Args::all(const std::string& name) const {
  std::vector<std::string> out;
  auto [a, b] = m_values.equal_range(name);
  for (auto it = a; it != b; ++it) out.push_back(it->second);
  return out;
}

std::string usage(const std::string& synopsis, const std::vector<Option>& options) {
  std::ostringstream os;
  os << synopsis << "\n\nOptions:\n";
  for (const auto& o : options) {
    std::string left = "  " + o.name + (o.valueName.empty() ? "" : " " + o.valueName);
    os << left;
    if (left.size() < 28) os << std::string(28 - left.size(), ' ');
    else os << "\n" << std::string(28, ' ');
    os << o.help << "\n";
  }
  return os.str();
}

std::pair<std::string, unsigned short> parseEndpoint(const std::string& text, const std::string& what) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size())
    throw UsageError(what + " '" + text + "' must be HOST:PORT");
  std::string host = text.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  char* end = nullptr;
  const long port = std::strtol(text.c_str() + colon + 1, &end, 10);
  if (*end != '\0' || port < 0 || port > 65535)
    throw UsageError(what + " '" + text + "': port must be 0..65535");
  return {host, static_cast<unsigned short>(port)};
}

}  // namespace duet::cli
