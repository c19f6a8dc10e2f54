#include "common/config.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "common/error.hpp"

namespace duet::config {

nlohmann::json loadJsonFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open config file");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(path.string() + ": not valid JSON: " + e.what());
  }
}

Reader::Reader(const nlohmann::json* node, std::string path, std::vector<std::string>* errors)
    : m_node(node), m_path(std::move(path)), m_errors(errors) {
  if (m_node && !m_node->is_object()) {
    m_errors->push_back((m_path.empty() ? std::string("config") : m_path) +
                        ": expected an object, got " + m_node->type_name());
    m_node = nullptr;
  }
}

const nlohmann::json* Reader::find(const char* key) {
  m_seen.insert(key);
  if (!m_node) return nullptr;
  auto it = m_node->find(key);
  return it == m_node->end() ? nullptr : &*it;
}

namespace {
std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

void Reader::number(const char* key, double& value, Range range, const char*) {
  const double min = range.lo, max = range.hi;
  const bool minOpen = range.loOpen, maxOpen = range.hiOpen;
  const auto* j = find(key);
  if (!j) return;
  if (!j->is_number()) {
    error(dotted(key) + ": expected a number, got " + j->type_name());
    return;
  }
  const double v = j->get<double>();
  const bool ok = std::isfinite(v) && (minOpen ? v > min : v >= min) && (maxOpen ? v < max : v <= max);
  if (!ok) {
    error(dotted(key) + " = " + fmt(v) + ": must be in " + (minOpen ? "(" : "[") + fmt(min) + ", " +
          fmt(max) + (maxOpen ? ")" : "]"));
    return;
  }
  value = v;
}

void Reader::integer(const char* key, int& value, int min, int max, const char*) {
  const auto* j = find(key);
  if (!j) return;
  if (!j->is_number_integer()) {
    error(dotted(key) + ": expected an integer, got " + (j->is_number() ? "a fraction" : j->type_name()));
    return;
  }
  const auto v = j->get<long long>();
  if (v < min || v > max) {
    error(dotted(key) + " = " + std::to_string(v) + ": must be in [" + std::to_string(min) + ", " +
          std::to_string(max) + "]");
    return;
  }
  value = static_cast<int>(v);
}

void Reader::boolean(const char* key, bool& value, const char*) {
  const auto* j = find(key);
  if (!j) return;
  if (!j->is_boolean()) {
    error(dotted(key) + ": expected true or false, got " + j->type_name());
    return;
  }
  value = j->get<bool>();
}

void Reader::string(const char* key, std::string& value, const char*, const std::vector<std::string>& allowed) {
  const auto* j = find(key);
  if (!j) return;
  if (!j->is_string()) {
    error(dotted(key) + ": expected a string, got " + j->type_name());
    return;
  }
  auto v = j->get<std::string>();
  if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    error(dotted(key) + " = \"" + v + "\": must be one of " + list);
    return;
  }
  value = std::move(v);
}

void Reader::strings(const char* key, std::vector<std::string>& value) {
  const auto* j = find(key);
  if (!j) return;
  if (!j->is_array()) {
    error(dotted(key) + ": expected an array of strings, got " + j->type_name());
    return;
  }
  std::vector<std::string> v;
  for (std::size_t i = 0; i < j->size(); ++i) {
    if (!(*j)[i].is_string()) {
      error(dotted(key) + "[" + std::to_string(i) + "]: expected a string, got " + (*j)[i].type_name());
      return;
    }
    v.push_back((*j)[i].get<std::string>());
  }
  value = std::move(v);
}

void Reader::section(const char* key, const std::function<void(Visitor&)>& body) {
  Reader child(find(key), dotted(key), m_errors);
  body(child);
  child.finish();
}

void Writer::section(const char* key, const std::function<void(Visitor&)>& body) {
  nlohmann::json& node = (*m_out)[key];
  node = nlohmann::json::object();
  Writer child(&node, dotted(key));
  body(child);
}

namespace {
// The shortest text that reads back to v: fixed point for everyday sizes (30, 0.0015), an
// exponent for the rest (1e+15).
std::string shortest(double v) {
  char buf[64];
  const double a = std::fabs(v);
  if (v == 0 || (a >= 1e-4 && a < 1e7)) {
    for (int decimals = 0; decimals <= 17; ++decimals) {
      std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
      if (std::strtod(buf, nullptr) == v) return buf;
    }
  }
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) return buf;
  }
  return buf;
}
}  // namespace

void Doc::number(const char* key, double& value, Range r, const char* doc) {
  m_rows->push_back({dotted(key), shortest(value),
                     std::string(r.loOpen ? "(" : "[") + shortest(r.lo) + ", " + shortest(r.hi) + (r.hiOpen ? ")" : "]"), doc});
}
void Doc::integer(const char* key, int& value, int lo, int hi, const char* doc) {
  char range[64];
  std::snprintf(range, sizeof range, "[%d, %d] integer", lo, hi);
  m_rows->push_back({dotted(key), std::to_string(value), range, doc});
}
void Doc::boolean(const char* key, bool& value, const char* doc) {
  m_rows->push_back({dotted(key), value ? "true" : "false", "true / false", doc});
}
void Doc::string(const char* key, std::string& value, const char* doc, const std::vector<std::string>& allowed) {
  std::string range;
  for (const auto& a : allowed) range += (range.empty() ? "" : " / ") + ("`" + a + "`");
  m_rows->push_back({dotted(key), value.empty() ? "\"\"" : "`" + value + "`", range.empty() ? "text" : range, doc});
}
void Doc::section(const char* key, const std::function<void(Visitor&)>& body) {
  Doc child(m_rows, dotted(key));
  body(child);
}

std::string markdownTable(const std::vector<DocRow>& rows) {
  auto cell = [](const std::string& s) {
    std::string out;
    for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  std::string t = "| key | default | range | meaning |\n|---|---|---|---|\n";
  for (const auto& r : rows)
    t += "| `" + r.key + "` | " + cell(r.value) + " | " + cell(r.range) + " | " + cell(r.doc) + " |\n";
  return t;
}

Reader Reader::child(const char* key) { return Reader(find(key), dotted(key), m_errors); }

void Reader::finish() {
  if (!m_node) return;
  for (const auto& [k, v] : m_node->items())
    if (!m_seen.count(k)) error(dotted(k.c_str()) + ": unknown key");
}

void path(Reader& r, const char* key, std::optional<std::filesystem::path>& value, const std::filesystem::path& base) {
  std::string s = value ? value->string() : std::string();
  if (!r.raw(key)) return;
  r.string(key, s);
  if (s.empty()) value.reset();
  else value = std::filesystem::path(s).is_absolute() ? std::filesystem::path(s) : base / s;
}

void text(Reader& r, const char* key, std::optional<std::string>& value) {
  std::string s = value.value_or("");
  if (!r.raw(key)) return;
  r.string(key, s);
  if (s.empty()) value.reset();
  else value = s;
}

void configValue(Reader& r, const char* key, const std::filesystem::path& base,
                 const std::function<void(Reader& root)>& read) {
  const auto* j = r.raw(key);
  if (!j) return;
  nlohmann::json loaded;
  std::string where = r.dotted(key);
  if (j->is_string()) {
    const std::filesystem::path p = j->get<std::string>();
    const auto full = p.is_absolute() ? p : base / p;
    try {
      loaded = loadJsonFile(full);
    } catch (const std::exception& e) {
      r.error(where + ": " + e.what());
      return;
    }
    j = &loaded;
    where = full.string();
  } else if (!j->is_object()) {
    r.error(where + ": expected a config file's path or the config itself, got " + j->type_name());
    return;
  }
  std::vector<std::string> own;
  Reader root(j, "", &own);
  read(root);
  root.finish();
  for (const auto& e : own) r.error(where + ": " + e);
}

void throwIfAny(const std::vector<std::string>& errors, const std::string& source) {
  if (errors.empty()) return;
  std::string msg = source + ": invalid configuration:";
  for (const auto& e : errors) msg += "\n  " + e;
  throw Error(msg);
}

void Errors::throwIfErrors(const std::string& source) const { throwIfAny(m_list, source); }

}  // namespace duet::config
