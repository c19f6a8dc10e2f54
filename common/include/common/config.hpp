#pragma once
// Configs: one definition per key, read with validation, written, documented.
//
// Each component owns a config struct with its defaults and declares every key once, with its
// range and a one-line doc, in a `fields(Visitor&, Struct&)` function:
//
//   void fields(duet::config::Visitor& v, OdtwConfig& c) {
//     v.number("backSeconds", c.backSeconds, {0, 30}, "rehearsal window behind a tracker's position");
//     v.section("decision", [&](Visitor& d) { fields(d, c.decision); });
//   }
//
// Three visitors walk it: the Reader (validates a JSON config; every problem with its dotted
// path, "tracker.odtw.backSeconds = -2: must be in [0, 30]", "animator.synth.gian: unknown key";
// `throwIfErrors()` raises one duet::Error listing them all, before any device or socket opens),
// the Writer (the effective config as JSON: --dump-config and the shipped configs/*.json) and
// the Doc (configs/README.md's tables). A test fails if the shipped files or the README drift.
#include <filesystem>
#include <functional>
#include <optional>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace duet::config {

nlohmann::json loadJsonFile(const std::filesystem::path& path);  // throws with line/column

class Errors;
// A closed interval [lo, hi] by default; either end may be open.
struct Range {
  double lo = 0, hi = 0;
  bool loOpen = false, hiOpen = false;
};

class Visitor {
 public:
  virtual ~Visitor() = default;
  virtual void number(const char* key, double& value, Range range, const char* doc) = 0;
  virtual void integer(const char* key, int& value, int lo, int hi, const char* doc) = 0;
  virtual void boolean(const char* key, bool& value, const char* doc) = 0;
  virtual void string(const char* key, std::string& value, const char* doc,
                      const std::vector<std::string>& allowed = {}) = 0;
  // A nested object: `body` declares its keys (unknown ones are reported when it returns).
  virtual void section(const char* key, const std::function<void(Visitor&)>& body) = 0;
  // A rule across keys: when reading, `ok` false records `message`; the others ignore it.
  virtual void check(bool ok, const std::string& message) = 0;
  // The dotted path of a key here ("tracker.odtw.backSeconds"), for messages.
  virtual std::string dotted(const char* key) const = 0;
};

class Reader final : public Visitor {
 public:
  // `node` may be null (absent section): every field then keeps its default.
  Reader(const nlohmann::json* node, std::string path, std::vector<std::string>* errors);

  void number(const char* key, double& value, Range range, const char* doc) override;
  void integer(const char* key, int& value, int lo, int hi, const char* doc) override;
  void boolean(const char* key, bool& value, const char* doc) override;
  void string(const char* key, std::string& value, const char* doc,
              const std::vector<std::string>& allowed = {}) override;
  void section(const char* key, const std::function<void(Visitor&)>& body) override;
  void check(bool ok, const std::string& message) override {
    if (!ok) error(message);
  }
  // The same without a doc (session files and manifests, documented where they are read).
  void number(const char* key, double& value, double min, double max, bool minOpen = false, bool maxOpen = false) {
    number(key, value, Range{min, max, minOpen, maxOpen}, "");
  }
  void integer(const char* key, int& value, int min, int max) { integer(key, value, min, max, ""); }
  void boolean(const char* key, bool& value) { boolean(key, value, ""); }
  void string(const char* key, std::string& value, const std::vector<std::string>& allowed = {}) {
    string(key, value, "", allowed);
  }
  void strings(const char* key, std::vector<std::string>& value);  // an array of strings
  // The key's JSON as it is (null if absent), for a value of several forms; marks it as read.
  const nlohmann::json* raw(const char* key) { return find(key); }
  Reader child(const char* key);
  // Reports keys present in the JSON object that no call above asked for.
  void finish();

  const std::string& path() const { return m_path; }
  std::string dotted(const char* key) const override { return m_path.empty() ? key : m_path + "." + key; }
  void error(const std::string& what) { m_errors->push_back(what); }

 private:
  const nlohmann::json* find(const char* key);

  const nlohmann::json* m_node;
  std::string m_path;
  std::vector<std::string>* m_errors;
  std::set<std::string> m_seen;
};

// Writes what `fields` declares, with the values `value` holds (a copy is visited).
class Writer final : public Visitor {
 public:
  explicit Writer(nlohmann::json* out, std::string path = "") : m_out(out), m_path(std::move(path)) {}
  void number(const char* key, double& value, Range, const char*) override { (*m_out)[key] = value; }
  void integer(const char* key, int& value, int, int, const char*) override { (*m_out)[key] = value; }
  void boolean(const char* key, bool& value, const char*) override { (*m_out)[key] = value; }
  void string(const char* key, std::string& value, const char*, const std::vector<std::string>&) override {
    (*m_out)[key] = value;
  }
  void section(const char* key, const std::function<void(Visitor&)>& body) override;
  void check(bool, const std::string&) override {}
  std::string dotted(const char* key) const override { return m_path.empty() ? key : m_path + "." + key; }

 private:
  nlohmann::json* m_out;
  std::string m_path;
};

// A config file's `section` ("tracker", "animator") read onto the defaults; throws duet::Error
// listing every problem, each with its dotted path.
template <class T>
T loadSection(const std::filesystem::path& file, const char* section);

// One row per key: dotted path, default, range, doc (configs/README.md).
struct DocRow {
  std::string key, value, range, doc;
};
class Doc final : public Visitor {
 public:
  explicit Doc(std::vector<DocRow>* rows, std::string path = "") : m_rows(rows), m_path(std::move(path)) {}
  void number(const char* key, double& value, Range range, const char* doc) override;
  void integer(const char* key, int& value, int lo, int hi, const char* doc) override;
  void boolean(const char* key, bool& value, const char* doc) override;
  void string(const char* key, std::string& value, const char* doc, const std::vector<std::string>& allowed) override;
  void section(const char* key, const std::function<void(Visitor&)>& body) override;
  void check(bool, const std::string&) override {}
  std::string dotted(const char* key) const override { return m_path.empty() ? key : m_path + "." + key; }

 private:
  std::vector<DocRow>* m_rows;
  std::string m_path;
};

// The three uses of one `fields(Visitor&, T&)` (found by argument-dependent lookup, in T's
// namespace): read a section (and report its unknown keys), write it, document it.
template <class T>
void read(Reader& r, T& value) {
  fields(r, value);
  r.finish();
}
template <class T>
nlohmann::json write(const T& value) {
  T copy = value;
  nlohmann::json out = nlohmann::json::object();
  Writer w(&out);
  fields(w, copy);
  return out;
}
// `path`: the section's dotted path ("tracker"); `defaults`: the values shown as defaults.
template <class T>
std::vector<DocRow> document(const std::string& path, T defaults = T{}) {
  std::vector<DocRow> rows;
  Doc d(&rows, path);
  fields(d, defaults);
  return rows;
}
// The rows as a Markdown table (| key | default | range | meaning |).
std::string markdownTable(const std::vector<DocRow>& rows);

// Session-file helpers. A path key: absent keeps `value`, "" clears it, a relative path is taken
// against `base` (the session file's folder).
void path(Reader& r, const char* key, std::optional<std::filesystem::path>& value, const std::filesystem::path& base);
// An optional string: absent keeps it, "" clears it.
void text(Reader& r, const char* key, std::optional<std::string>& value);
// A key holding a config: a config file's path (against `base`) or the config inline; `read`
// reads the root of that JSON (section and all). Problems are reported with where they are.
void configValue(Reader& r, const char* key, const std::filesystem::path& base,
                 const std::function<void(Reader& root)>& read);

// Throws one duet::Error listing `errors` (if any), headed by `source`.
void throwIfAny(const std::vector<std::string>& errors, const std::string& source);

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

template <class T>
T loadSection(const std::filesystem::path& file, const char* section) {
  std::vector<std::string> errors;
  const auto json = loadJsonFile(file);
  T cfg{};
  Reader root(&json, "", &errors);
  auto s = root.child(section);
  read(s, cfg);
  root.finish();
  throwIfAny(errors, file.string());
  return cfg;
}

}  // namespace duet::config
