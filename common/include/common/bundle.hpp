#pragma once
// The piece bundle written by `duet prepare` and read by the tracker and the animator:
//
//   BUNDLE/manifest.json         versioned manifest (format "duet-bundle", version 1)
//   BUNDLE/reference.mid         the reference score (piano and violin parts)
//   BUNDLE/reference-piano.wav   the piano part synthesized from the score
//   BUNDLE/rehearsal.wav         the rehearsal (a copy of the given one, or the synthesized piano)
//   BUNDLE/rehearsal.features    rehearsal features (binary, see FeatureMatrix)
//   BUNDLE/alignment.csv         rehearsal_s,reference_s: the monotone map r -> tau
//   BUNDLE/rehearsal-violin.features  optional: the features of the rehearsal with the violin
//                                part mixed in at its timing (what the tracker's microphone hears
//                                when the animator's violin leaks in from the loudspeakers)
//
// The manifest records the feature configuration so the tracker computes live features the same
// way, and refuses a bundle whose major version it does not know.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/monotone_map.hpp"

namespace duet::bundle {

inline constexpr int kFormatVersion = 1;

// Row-major float matrix with a time step, stored as: magic "DUETFEAT", u32 version (1),
// u32 rows, u32 cols, f64 hopSeconds, then rows*cols little-endian float32.
struct FeatureMatrix {
  std::size_t rows = 0, cols = 0;
  double hopSeconds = 0.02;
  std::vector<float> data;
  const float* row(std::size_t i) const { return data.data() + i * cols; }
  float* row(std::size_t i) { return data.data() + i * cols; }
};
void writeFeatures(const std::filesystem::path& path, const FeatureMatrix& m);
FeatureMatrix readFeatures(const std::filesystem::path& path);

struct Roles {
  std::vector<int> pianoTracks;
  int violinTrack = -1;  // -1: tracking only
};

struct Manifest {
  int version = kFormatVersion;
  std::string title;
  std::string createdBy;
  std::string midi = "reference.mid";
  std::string referencePiano = "reference-piano.wav";
  std::string rehearsal = "rehearsal.wav";
  std::string rehearsalSource;  // "synthesized" or the given file name
  std::string features = "rehearsal.features";
  // Optional ("" = none): the same features with the violin part mixed into the rehearsal at its
  // timing, violinLevelDb under the piano's RMS.
  std::string violinFeatures;
  double violinLevelDb = 6.0;
  std::string alignment = "alignment.csv";
  Roles roles;
  nlohmann::json featureConfig;  // the tracker's feature config used to compute `features`
  double referenceSeconds = 0, rehearsalSeconds = 0;
  double alignmentCost = 0;  // mean local cost along the DTW path
  nlohmann::json alignmentConfig;  // how the rehearsal was aligned (tracker::AlignmentConfig); null: older bundles
  // Optional: the performer's body motion, a pose CSV on the reference timeline (see
  // animator/motion/pose.hpp); "" = none (the motion is then generated from the score).
  std::string motion;
  std::string motionSource;  // the given file, and how it was put on the reference timeline
};

nlohmann::json toJson(const Manifest& m);
Manifest manifestFromJson(const nlohmann::json& j, const std::string& source);  // validates

class Bundle {
 public:
  // Reads and validates the manifest and alignment; features are loaded on demand.
  static Bundle open(const std::filesystem::path& dir);
  const std::filesystem::path& dir() const { return m_dir; }
  const Manifest& manifest() const { return m_manifest; }
  std::filesystem::path file(const std::string& name) const { return m_dir / name; }
  const MonotoneMap& rehearsalToReference() const { return m_alignment; }

  static void writeManifest(const std::filesystem::path& dir, const Manifest& m);
  static void writeAlignment(const std::filesystem::path& path,
                             const std::vector<std::pair<double, double>>& points);
  static MonotoneMap readAlignment(const std::filesystem::path& path);

 private:
  std::filesystem::path m_dir;
  Manifest m_manifest;
  MonotoneMap m_alignment;
};

}  // namespace duet::bundle
