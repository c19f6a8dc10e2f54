#pragma once
// The avatar: a skinned humanoid mesh on a Rig (animator/motion/ik.hpp), plus a violin and a bow
// in their own frames (Figure 5 of the paper: the violin's origin at the bottom of the chinrest,
// y toward the scroll; the bow's at the frog, the stick along y).
//
// makeDefaultAvatar() generates the project's own avatar in code (no third-party asset);
// writeGltf() stores an avatar as glTF 2.0 (tinygltf: a node per bone named after VRM's
// humanoid bones, a skin with inverse bind matrices, one skinned mesh, "violin" and "bow"
// meshes); loadGltf() reads one back, or a user's skinned humanoid whose joints carry those
// names (VRM avatars and bone maps for other rigs: see animator/README.md for what is supported).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "animator/motion/ik.hpp"

namespace animator::avatar {

struct Vertex {
  Eigen::Vector3f position, normal;
  std::array<std::uint16_t, 4> joints{};  // Bone indices
  std::array<float, 4> weights{};         // sum to 1
};

struct Primitive {
  std::string material;               // "skin", "shirt", "trousers", "hair", "wood", "ebony", "bow"
  std::array<float, 4> color{1, 1, 1, 1};  // base colour, linear RGBA
  std::vector<Vertex> vertices;
  std::vector<std::uint32_t> indices;  // triangles
};

struct Avatar {
  motion::Rig rig;
  std::vector<Primitive> body;    // skinned to the rig
  std::vector<Primitive> violin;  // in the violin's frame (unskinned)
  std::vector<Primitive> bow;     // in the bow's frame (unskinned)
  double bowLength = 0.75;        // frog to tip, metres
  double violinLength = 0.59;     // chinrest bottom to scroll tip
};

Avatar makeDefaultAvatar();

// Throws duet::Error naming the file and the problem.
void writeGltf(const Avatar& a, const std::filesystem::path& path);
// boneMap: humanoid bone name (as in motion::kBoneNames) -> the rig's node name, for rigs named
// otherwise (Mixamo's "mixamorig:Hips", Blender's "upper_arm.L", ...); it takes precedence over
// a VRM map and over node names.
using BoneMap = std::map<std::string, std::string>;
Avatar loadGltf(const std::filesystem::path& path, const BoneMap& boneMap = {});
// Reads a bone map from JSON: {"hips": "mixamorig:Hips", ...}; unknown humanoid names are errors.
BoneMap readBoneMap(const std::filesystem::path& path);

}  // namespace animator::avatar
