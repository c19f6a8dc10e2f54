// One definition per config key: the shipped configs/*.json and configs/README.md's tables are
// what the `fields` declarations say (defaults, ranges, docs). After changing a key, regenerate
// the README's tables with
//   DUET_REGENERATE_DOCS=1 build/bin/duet_configs_tests
// (the shipped JSON files: `duet-tracker --dump-config > configs/tracker.json`, and so on).
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "animator/io/config.hpp"
#include "animator/motion/generator.hpp"
#include "common/config.hpp"
#include "tracker/alignment.hpp"
#include "tracker/features.hpp"
#include "tracker/tracker.hpp"

namespace fs = std::filesystem;
using duet::config::document;
using duet::config::markdownTable;

namespace {
const fs::path kConfigs = fs::path(DUET_SOURCE_DIR) / "configs";

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The README's generated tables, by name: between "<!-- config-table NAME -->" and
// "<!-- end config-table -->".
std::map<std::string, std::string> tables() {
  std::map<std::string, std::string> t;
  t["tracker"] = markdownTable(document<tracker::TrackerConfig>("tracker"));
  auto animator = document<animator::io::Config>("animator");
  t["animator"] = markdownTable(animator);
  auto prepare = document<tracker::FeatureConfig>("features");
  for (auto& r : document<tracker::AlignmentConfig>("alignment")) prepare.push_back(r);
  for (auto& r : document<tracker::DtwConfig>("dtw")) prepare.push_back(r);
  t["prepare"] = markdownTable(prepare);
  t["motion"] = markdownTable(document<animator::motion::GeneratorConfig>("motion"));
  return t;
}

std::string between(const std::string& text, const std::string& name, std::size_t* begin, std::size_t* end) {
  const std::string open = "<!-- config-table " + name + " -->\n", close = "<!-- end config-table -->";
  const auto a = text.find(open);
  if (a == std::string::npos) return "(no marker '" + open + "')";
  const auto b = text.find(close, a);
  *begin = a + open.size();
  *end = b;
  return text.substr(*begin, b - *begin);
}
}  // namespace

TEST(ConfigDocs, TheReadmeTablesAreTheDeclarations) {
  const fs::path readme = kConfigs / "README.md";
  std::string text = slurp(readme);
  const bool regenerate = std::getenv("DUET_REGENERATE_DOCS") != nullptr;
  for (const auto& [name, table] : tables()) {
    std::size_t b = 0, e = 0;
    const std::string have = between(text, name, &b, &e);
    ASSERT_NE(e, 0u) << have;
    if (regenerate) text.replace(b, e - b, table);
    else EXPECT_EQ(have, table) << "configs/README.md's " << name << " table drifted from the code: regenerate it (see the top of this test)";
  }
  if (regenerate) {
    std::ofstream(readme) << text;
    GTEST_SKIP() << "regenerated " << readme;
  }
}

TEST(ConfigDocs, EveryKeyHasADocAndARange) {
  for (const auto& rows : {document<tracker::TrackerConfig>("tracker"), document<animator::io::Config>("animator"),
                           document<tracker::FeatureConfig>("features"), document<animator::motion::GeneratorConfig>("motion")})
    for (const auto& r : rows) {
      EXPECT_GE(r.doc.size(), 12u) << r.key << ": a one-line doc";
      EXPECT_FALSE(r.range.empty()) << r.key;
    }
}

TEST(ConfigDocs, TheShippedConfigsAreTheDefaults) {
  const auto trackerJson = duet::config::loadJsonFile(kConfigs / "tracker.json");
  EXPECT_EQ(trackerJson, (nlohmann::json{{"tracker", tracker::toJson(tracker::TrackerConfig{})}}));
  EXPECT_EQ(duet::config::loadJsonFile(kConfigs / "animator.json"), animator::io::toJson(animator::io::Config{}));
  const nlohmann::json prepare = {{"features", tracker::toJson(tracker::FeatureConfig{})},
                                  {"alignment", tracker::toJson(tracker::AlignmentConfig{})},
                                  {"dtw", tracker::toJson(tracker::DtwConfig{})},
                                  {"motion", animator::motion::toJson(animator::motion::GeneratorConfig{})}};
  EXPECT_EQ(duet::config::loadJsonFile(kConfigs / "prepare.json"), prepare);
}

TEST(ConfigDocs, WhatIsWrittenReadsBackToTheSameConfig) {
  // Every key the writer emits is one the reader knows (no unknown keys, no range errors), and
  // a changed value survives the round trip.
  tracker::TrackerConfig c;
  c.decision.jumpMargin = 0.123;
  c.odtw.liveSteps = false;
  const auto j = tracker::toJson(c);
  std::vector<std::string> errors;
  duet::config::Reader r(&j, "tracker", &errors);
  tracker::TrackerConfig back;
  tracker::readConfig(r, back);
  EXPECT_TRUE(errors.empty()) << errors.front();
  EXPECT_EQ(tracker::toJson(back), j);
  EXPECT_EQ(back.decision.jumpMargin, 0.123);
  EXPECT_FALSE(back.odtw.liveSteps);
}
