// The project's own avatar: generated in code, written as glTF 2.0 and read back; skinning
// weights, the humanoid bone map, and what a bad file says.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "animator/avatar/avatar.hpp"
#include "common/error.hpp"

using namespace animator;
namespace fs = std::filesystem;

namespace {
void expectSane(const avatar::Avatar& a) {
  ASSERT_FALSE(a.body.empty());
  std::size_t verts = 0;
  for (const auto& p : a.body) {
    verts += p.vertices.size();
    ASSERT_EQ(p.indices.size() % 3, 0u) << p.material;
    for (auto i : p.indices) ASSERT_LT(i, p.vertices.size());
    for (const auto& v : p.vertices) {
      float sum = 0;
      for (int k = 0; k < 4; ++k) {
        EXPECT_LT(v.joints[k], motion::kBoneCount);
        EXPECT_GE(v.weights[k], 0.0f);
        sum += v.weights[k];
      }
      EXPECT_NEAR(sum, 1.0f, 1e-5);
      EXPECT_TRUE(v.position.allFinite() && v.normal.allFinite());
      EXPECT_NEAR(v.normal.norm(), 1.0f, 1e-3);
    }
  }
  EXPECT_GT(verts, 1000u);
  EXPECT_FALSE(a.violin.empty());
  EXPECT_FALSE(a.bow.empty());
}
}  // namespace

TEST(Avatar, TheDefaultIsAWholeSkinnedHumanoidWithInstruments) {
  const auto a = avatar::makeDefaultAvatar();
  expectSane(a);
  // Every bone drives some of the skin; the figure is about 1.75 m tall and stands on y = 0.
  std::array<int, motion::kBoneCount> used{};
  float top = -1, bottom = 10;
  for (const auto& p : a.body)
    for (const auto& v : p.vertices) {
      used[v.joints[0]]++;
      top = std::max(top, v.position.y());
      bottom = std::min(bottom, v.position.y());
    }
  for (int b = 0; b < motion::kBoneCount; ++b) EXPECT_GT(used[b], 0) << motion::kBoneNames[b];
  EXPECT_NEAR(top, 1.76, 0.05);
  EXPECT_NEAR(bottom, 0.0, 0.05);
  EXPECT_NEAR(a.bowLength, 0.75, 1e-9);
}

TEST(Avatar, GltfRoundTripKeepsTheRigTheMeshAndTheInstruments) {
  const fs::path dir = fs::temp_directory_path() / ("duet-avatar-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto a = avatar::makeDefaultAvatar();
  for (const char* name : {"avatar.gltf", "avatar.glb"}) {
    avatar::writeGltf(a, dir / name);
    const auto b = avatar::loadGltf(dir / name);
    expectSane(b);
    for (int k = 0; k < motion::kBoneCount; ++k) EXPECT_LT((b.rig.rest[k] - a.rig.rest[k]).norm(), 1e-6) << name << k;
    ASSERT_EQ(b.body.size(), a.body.size());
    for (std::size_t p = 0; p < a.body.size(); ++p) {
      ASSERT_EQ(b.body[p].vertices.size(), a.body[p].vertices.size());
      EXPECT_EQ(b.body[p].indices, a.body[p].indices);
      EXPECT_EQ(b.body[p].material, a.body[p].material);
      for (std::size_t i = 0; i < a.body[p].vertices.size(); i += 37) {
        const auto &x = a.body[p].vertices[i], &y = b.body[p].vertices[i];
        EXPECT_LT((x.position - y.position).norm(), 1e-6);
        // Same weights per bone (the loader may order them differently).
        for (int k = 0; k < 4; ++k) {
          float w = 0;
          for (int l = 0; l < 4; ++l)
            if (y.joints[l] == x.joints[k]) w += y.weights[l];
          if (x.weights[k] > 0 && (k == 0 || x.joints[k] != x.joints[0])) {
            EXPECT_NEAR(w, x.weights[k], 1e-5);
          }
        }
      }
    }
    EXPECT_NEAR(b.bowLength, a.bowLength, 1e-4);
  }
  fs::remove_all(dir);
}

TEST(Avatar, BadFilesAreNamed) {
  const fs::path dir = fs::temp_directory_path() / ("duet-avatar-bad-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto expectError = [&](const fs::path& p, const std::string& what) {
    try {
      avatar::loadGltf(p);
      FAIL() << "accepted " << p;
    } catch (const duet::Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expectError(dir / "none.glb", "avatar file not found");
  std::ofstream(dir / "junk.gltf") << "{ not json";
  expectError(dir / "junk.gltf", "not a readable glTF 2.0 file");
  std::ofstream(dir / "empty.gltf") << R"({"asset":{"version":"2.0"},"nodes":[{"name":"hips"}],"scenes":[{"nodes":[0]}]})";
  expectError(dir / "empty.gltf", "no skin");
  // A skin whose joints are not named as humanoid bones.
  auto a = avatar::makeDefaultAvatar();
  avatar::writeGltf(a, dir / "ok.gltf");
  std::ifstream in(dir / "ok.gltf");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const char* bone : {"\"leftUpperArm\"", "\"head\""}) {
    const auto pos = text.find(std::string("\"name\":") + bone);
    ASSERT_NE(pos, std::string::npos) << bone;
    text.replace(pos + 7, std::strlen(bone), "\"Bone.007\"");
  }
  std::ofstream(dir / "unnamed.gltf") << text;
  expectError(dir / "unnamed.gltf", "the skin lacks humanoid bones: head, leftUpperArm");
  fs::remove_all(dir);
}

TEST(Avatar, ABoneMapBindsARigNamedOtherwise) {
  const fs::path dir = fs::temp_directory_path() / ("duet-avatar-map-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  avatar::writeGltf(avatar::makeDefaultAvatar(), dir / "ours.gltf");
  std::ifstream in(dir / "ours.gltf");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string map = "{";
  for (int b = 0; b < motion::kBoneCount; ++b) {  // rename every joint as another tool would
    const std::string from = std::string("\"name\":\"") + motion::kBoneNames[b] + "\"";
    const std::string to = "rig:Bone" + std::to_string(b);
    const auto pos = text.find(from);
    ASSERT_NE(pos, std::string::npos);
    text.replace(pos, from.size(), "\"name\":\"" + to + "\"");
    map += std::string(b ? "," : "") + "\"" + motion::kBoneNames[b] + "\":\"" + to + "\"";
  }
  map += "}";
  std::ofstream(dir / "theirs.gltf") << text;
  std::ofstream(dir / "map.json") << map;
  EXPECT_THROW(avatar::loadGltf(dir / "theirs.gltf"), duet::Error);  // no humanoid names
  const auto a = avatar::loadGltf(dir / "theirs.gltf", avatar::readBoneMap(dir / "map.json"));
  const auto ref = avatar::makeDefaultAvatar();
  for (int b = 0; b < motion::kBoneCount; ++b) EXPECT_LT((a.rig.rest[b] - ref.rig.rest[b]).norm(), 1e-6);
  std::ofstream(dir / "bad.json") << R"({"pelvis": "rig:Bone0"})";
  try {
    avatar::readBoneMap(dir / "bad.json");
    FAIL();
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'pelvis' is not a humanoid bone"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

#include <nlohmann/json.hpp>

namespace {
// Our avatar as a .gltf whose joints are renamed, with a VRM humanoid extension naming them.
nlohmann::json asVrm(const fs::path& gltf, bool vrm0) {
  std::ifstream in(gltf);
  auto j = nlohmann::json::parse(in);
  nlohmann::json bones = vrm0 ? nlohmann::json::array() : nlohmann::json::object();
  for (std::size_t n = 0; n < j["nodes"].size(); ++n) {
    const std::string name = j["nodes"][n].value("name", "");
    for (int b = 0; b < motion::kBoneCount; ++b)
      if (name == motion::kBoneNames[b]) {
        j["nodes"][n]["name"] = "J_Bip_" + std::to_string(b);
        if (vrm0) {
          // VRM 0.x names the thumb's bones Proximal, Intermediate, Distal.
          std::string v0 = name;
          if (v0.ends_with("ThumbProximal")) v0.replace(v0.size() - 8, 8, "Intermediate");
          else if (v0.ends_with("ThumbMetacarpal")) v0.replace(v0.size() - 10, 10, "Proximal");
          bones.push_back({{"bone", v0}, {"node", n}});
        }
        else bones[name] = {{"node", n}};
      }
  }
  if (vrm0) j["extensions"]["VRM"] = {{"humanoid", {{"humanBones", bones}}}};
  else j["extensions"]["VRMC_vrm"] = {{"specVersion", "1.0"}, {"humanoid", {{"humanBones", bones}}}};
  j["extensionsUsed"] = {vrm0 ? "VRM" : "VRMC_vrm"};
  return j;
}
}  // namespace

TEST(Avatar, VrmHumanoidMapsAreReadAndVrm0IsTurnedToFaceTheAudience) {
  const fs::path dir = fs::temp_directory_path() / ("duet-avatar-vrm-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto ours = avatar::makeDefaultAvatar();
  avatar::writeGltf(ours, dir / "ours.gltf");
  for (bool vrm0 : {false, true}) {
    const fs::path p = dir / (vrm0 ? "v0.gltf" : "v1.gltf");
    std::ofstream(p) << asVrm(dir / "ours.gltf", vrm0).dump();
    const auto a = avatar::loadGltf(p);
    for (int b = 0; b < motion::kBoneCount; ++b) {
      Eigen::Vector3d expect = ours.rig.rest[b];
      if (vrm0) expect = Eigen::Vector3d(-expect.x(), expect.y(), -expect.z());  // 0.x faces -z
      EXPECT_LT((a.rig.rest[b] - expect).norm(), 1e-6) << (vrm0 ? "VRM 0.x " : "VRM 1.0 ") << motion::kBoneNames[b];
    }
    ASSERT_EQ(a.body.size(), ours.body.size());
    const auto& v = a.body[0].vertices[10];
    const auto& w = ours.body[0].vertices[10];
    EXPECT_NEAR(v.position.x(), vrm0 ? -w.position.x() : w.position.x(), 1e-6);
  }
  fs::remove_all(dir);
}
