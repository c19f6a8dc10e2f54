#pragma once
// Config loading with validation. Each component owns a config struct with defaults and a
// `readConfig(ConfigReader&, Struct&)`; the reader records every problem with its dotted path
// ("tracker.odtw.searchSeconds = -2: must be in (0, 60]", "animator.synth.gian: unknown key"),
// and `throwIfErrors()` raises one duet::Error listing them all, before any device or socket opens.
#include <filesystem>
#include <functional>
#include <optional>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace duet::config {

nlohmann::json loadJsonFile(const std::filesystem::path& path);  // throws with line/column

class Reader {
 public:
  // `node` may be null (absent section): every field then keeps its default.
  Reader(const nlohmann::json* node, std::string path, std::vector<std::string>* errors);

  void number(const char* key, double& value, double min, double max, bool minOpen = false,
              bool maxOpen = false);
  void integer(const char* key, int& value, int min, int max);
  void boolean(const char* key, bool& value);
  void string(const char* key, std::string& value, const std::vector<std::string>& allowed = {});
  void strings(const char* key, std::vector<std::string>& value);  // an array of strings
  // The key's JSON as it is (null if absent), for a value of several forms; marks it as read.
  const nlohmann::json* raw(const char* key) { return find(key); }
  Reader child(const char* key);
  // Reports keys present in the JSON object that no call above asked for.
  void finish();

  const std::string& path() const { return m_path; }
  std::string dotted(const char* key) const { return m_path.empty() ? key : m_path + "." + key; }
  void error(const std::string& what) { m_errors->push_back(what); }

 private:
  const nlohmann::json* find(const char* key);

  const nlohmann::json* m_node;
  std::string m_path;
  std::vector<std::string>* m_errors;
  std::set<std::string> m_seen;
};

// Session-file helpers. A path key: absent keeps `value`, "" clears it, a relative path is taken
// against `base` (the session file's folder).
void path(Reader& r, const char* key, std::optional<std::filesystem::path>& value, const std::filesystem::path& base);
// An optional string: absent keeps it, "" clears it.
void text(Reader& r, const char* key, std::optional<std::string>& value);
// A key holding a config: a config file's path (against `base`) or the config inline; `read`
// reads the root of that JSON (section and all). Problems are reported with where they are.
void configValue(Reader& r, const char* key, const std::filesystem::path& base,
                 const std::function<void(Reader& root)>& read);

// Collects errors across sections and throws once.
class Errors {
 public:
  std::vector<std::string>* sink() { return &m_list; }
  bool empty() const { return m_list.empty(); }
  const std::vector<std::string>& list() const { return m_list; }
  void throwIfErrors(const std::string& source) const;

 private:
  std::vector<std::string> m_list;
};

}  // namespace duet::config
