#include "common/bundle.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "common/config.hpp"
#include "common/csv.hpp"
#include "common/error.hpp"

namespace duet::bundle {

namespace {
constexpr char kMagic[8] = {'D', 'U', 'E', 'T', 'F', 'E', 'A', 'T'};
}

void writeFeatures(const std::filesystem::path& path, const FeatureMatrix& m) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string() + ": cannot write features");
  const std::uint32_t hdr[3] = {1u, static_cast<std::uint32_t>(m.rows), static_cast<std::uint32_t>(m.cols)};
  out.write(kMagic, 8);
  out.write(reinterpret_cast<const char*>(hdr), sizeof hdr);
  out.write(reinterpret_cast<const char*>(&m.hopSeconds), sizeof m.hopSeconds);
  out.write(reinterpret_cast<const char*>(m.data.data()), static_cast<std::streamsize>(m.data.size() * sizeof(float)));
  if (!out) throw Error(path.string() + ": write failed");
}

FeatureMatrix readFeatures(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open features file");
  char magic[8];
  std::uint32_t hdr[3];
  FeatureMatrix m;
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(hdr), sizeof hdr);
  in.read(reinterpret_cast<char*>(&m.hopSeconds), sizeof m.hopSeconds);
  if (!in || std::memcmp(magic, kMagic, 8) != 0) throw Error(path.string() + ": not a Duet features file");
  if (hdr[0] != 1) throw Error(path.string() + ": features file version " + std::to_string(hdr[0]) + " is not supported");
  if (hdr[2] == 0 || hdr[2] > 4096 || hdr[1] > 100'000'000 / hdr[2] || !(m.hopSeconds > 0 && m.hopSeconds < 1))
    throw Error(path.string() + ": features file header is out of range");
  m.rows = hdr[1];
  m.cols = hdr[2];
  m.data.resize(m.rows * m.cols);
  in.read(reinterpret_cast<char*>(m.data.data()), static_cast<std::streamsize>(m.data.size() * sizeof(float)));
  if (!in) throw Error(path.string() + ": features file is truncated");
  return m;
}

nlohmann::json toJson(const Manifest& m) {
  nlohmann::json j = {
      {"format", "duet-bundle"},
      {"version", m.version},
      {"title", m.title},
      {"created_by", m.createdBy},
      {"midi", m.midi},
      {"reference_piano", m.referencePiano},
      {"rehearsal", {{"audio", m.rehearsal}, {"source", m.rehearsalSource}}},
      {"features", {{"file", m.features}, {"config", m.featureConfig}}},
      {"alignment", {{"file", m.alignment}, {"mean_cost", m.alignmentCost}}},
      {"roles", {{"piano_tracks", m.roles.pianoTracks}, {"violin_track", m.roles.violinTrack}}},
      {"duration_s", {{"reference", m.referenceSeconds}, {"rehearsal", m.rehearsalSeconds}}},
  };
  if (!m.alignmentConfig.is_null()) j["alignment"]["config"] = m.alignmentConfig;
  if (!m.motion.empty()) j["motion"] = {{"file", m.motion}, {"source", m.motionSource}};
  if (!m.violinFeatures.empty())
    j["features"]["with_violin"] = {{"file", m.violinFeatures}, {"violin_under_piano_db", m.violinLevelDb}};
  return j;
}

namespace {
// A track number from the manifest: an integer JSON number in [lowest, 65535] (a MIDI file has at
// most 65535 tracks). nlohmann's get<int>() would cast a fractional or huge number silently (or
// with undefined behaviour), so the value is checked first.
int trackNumber(const nlohmann::json& v, const std::string& source, const std::string& what, int lowest) {
  if (!v.is_number_integer()) throw Error(source + ": " + what + " must be an integer track number, not " + v.dump());
  const std::int64_t n = v.is_number_unsigned() && v.get<std::uint64_t>() > 65535 ? 65536 : v.get<std::int64_t>();
  if (n < lowest || n > 65535)
    throw Error(source + ": " + what + " " + v.dump() + " is not a track number (" + std::to_string(lowest) + "-65535)");
  return static_cast<int>(n);
}
}  // namespace

Manifest manifestFromJson(const nlohmann::json& j, const std::string& source) {
  const auto format = j.is_object() ? j.find("format") : j.end();
  if (!j.is_object() || format == j.end() || !format->is_string() || format->get<std::string>() != "duet-bundle")
    throw Error(source + ": not a Duet bundle manifest (\"format\" must be \"duet-bundle\")");
  if (!j.contains("version") || !j["version"].is_number_integer())
    throw Error(source + ": manifest has no integer \"version\"");
  Manifest m;
  m.version = j["version"].get<int>();
  if (m.version != kFormatVersion)
    throw Error(source + ": bundle format version " + std::to_string(m.version) +
                " is not supported (this build reads version " + std::to_string(kFormatVersion) + ")");
  try {
    m.title = j.value("title", "");
    m.createdBy = j.value("created_by", "");
    m.midi = j.at("midi").get<std::string>();
    m.referencePiano = j.at("reference_piano").get<std::string>();
    m.rehearsal = j.at("rehearsal").at("audio").get<std::string>();
    m.rehearsalSource = j.at("rehearsal").value("source", "");
    m.features = j.at("features").at("file").get<std::string>();
    m.featureConfig = j.at("features").at("config");
    if (j.at("features").contains("with_violin")) {  // optional
      const auto& w = j.at("features").at("with_violin");
      m.violinFeatures = w.at("file").get<std::string>();
      m.violinLevelDb = w.value("violin_under_piano_db", 6.0);
    }
    m.alignment = j.at("alignment").at("file").get<std::string>();
    m.alignmentCost = j.at("alignment").value("mean_cost", 0.0);
    if (j.at("alignment").contains("config")) m.alignmentConfig = j.at("alignment").at("config");  // optional
    const auto& piano = j.at("roles").at("piano_tracks");
    if (!piano.is_array()) throw Error(source + ": roles.piano_tracks must be an array of track numbers");
    for (const auto& t : piano) m.roles.pianoTracks.push_back(trackNumber(t, source, "roles.piano_tracks", 0));
    m.roles.violinTrack = trackNumber(j.at("roles").at("violin_track"), source, "roles.violin_track", -1);
    m.referenceSeconds = j.at("duration_s").at("reference").get<double>();
    m.rehearsalSeconds = j.at("duration_s").at("rehearsal").get<double>();
    if (j.contains("motion")) {  // optional
      m.motion = j.at("motion").at("file").get<std::string>();
      m.motionSource = j.at("motion").value("source", "");
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error(source + ": manifest is missing a field or has a wrong type: " + e.what());
  }
  for (const auto* name : {&m.midi, &m.referencePiano, &m.rehearsal, &m.features, &m.alignment, &m.motion, &m.violinFeatures})
    if ((name == &m.motion || name == &m.violinFeatures) && name->empty()) continue;
    else if (name->empty() || name->find("..") != std::string::npos || (*name)[0] == '/')
      throw Error(source + ": manifest file name '" + *name + "' must be a plain name inside the bundle");
  return m;
}

void Bundle::writeManifest(const std::filesystem::path& dir, const Manifest& m) {
  std::ofstream out(dir / "manifest.json");
  if (!out) throw Error((dir / "manifest.json").string() + ": cannot write");
  out << toJson(m).dump(2) << "\n";
}

void Bundle::writeAlignment(const std::filesystem::path& path,
                            const std::vector<std::pair<double, double>>& points) {
  std::ofstream out(path);
  if (!out) throw Error(path.string() + ": cannot write");
  out << "rehearsal_s,reference_s\n";
  char buf[64];
  for (const auto& [r, t] : points) {
    std::snprintf(buf, sizeof buf, "%.4f,%.4f\n", r, t);
    out << buf;
  }
}

MonotoneMap Bundle::readAlignment(const std::filesystem::path& path) {
  const auto t = csv::Table::read(path, "alignment");
  if (t.header() != std::vector<std::string>{"rehearsal_s", "reference_s"})
    throw Error(path.string() + ": expected header 'rehearsal_s,reference_s'");
  std::vector<std::pair<double, double>> pts;
  for (std::size_t row = 0; row < t.rows(); ++row) {
    const double r = t.number(row, 0), ref = t.number(row, 1);
    if (!pts.empty() && (r < pts.back().first || ref < pts.back().second))
      throw Error(t.where(row) + ": alignment is not monotone");
    pts.emplace_back(r, ref);
  }
  if (pts.size() < 2) throw Error(path.string() + ": alignment has fewer than two points");
  return MonotoneMap(std::move(pts));
}

Bundle Bundle::open(const std::filesystem::path& dir) {
  if (!std::filesystem::is_directory(dir)) throw Error(dir.string() + ": bundle folder not found");
  const auto manifestPath = dir / "manifest.json";
  if (!std::filesystem::exists(manifestPath))
    throw Error(dir.string() + ": not a bundle (no manifest.json); make one with 'duet prepare'");
  Bundle b;
  b.m_dir = dir;
  b.m_manifest = manifestFromJson(config::loadJsonFile(manifestPath), manifestPath.string());
  b.m_alignment = readAlignment(dir / b.m_manifest.alignment);
  return b;
}

}  // namespace duet::bundle
