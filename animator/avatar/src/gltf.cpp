#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cstring>
#include <functional>
#include <map>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "animator/avatar/avatar.hpp"
#include "common/error.hpp"

namespace animator::avatar {
namespace {
using Eigen::Matrix4d;
using Eigen::Vector3d;
using motion::Bone;
using motion::kBoneCount;
using motion::kBoneNames;

// ---- writing ----
struct Writer {
  tinygltf::Model m;
  std::vector<unsigned char>& data() { return m.buffers[0].data; }
  int view(const void* bytes, std::size_t n, int target) {
    auto& d = data();
    while (d.size() % 4) d.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = d.size();
    v.byteLength = n;
    if (target) v.target = target;
    d.insert(d.end(), static_cast<const unsigned char*>(bytes), static_cast<const unsigned char*>(bytes) + n);
    m.bufferViews.push_back(v);
    return static_cast<int>(m.bufferViews.size() - 1);
  }
  int accessor(int viewIndex, int componentType, int type, std::size_t count) {
    tinygltf::Accessor a;
    a.bufferView = viewIndex;
    a.componentType = componentType;
    a.type = type;
    a.count = count;
    m.accessors.push_back(a);
    return static_cast<int>(m.accessors.size() - 1);
  }
  int material(const Primitive& p) {
    for (std::size_t i = 0; i < m.materials.size(); ++i)
      if (m.materials[i].name == p.material) return static_cast<int>(i);
    tinygltf::Material mat;
    mat.name = p.material;
    mat.pbrMetallicRoughness.baseColorFactor = {p.color[0], p.color[1], p.color[2], p.color[3]};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.8;
    m.materials.push_back(mat);
    return static_cast<int>(m.materials.size() - 1);
  }
  int mesh(const std::string& name, const std::vector<Primitive>& prims, bool skinned) {
    tinygltf::Mesh mesh;
    mesh.name = name;
    for (const auto& p : prims) {
      std::vector<float> pos, nor, wts;
      std::vector<std::uint16_t> jts;
      std::vector<double> lo(3, 1e30), hi(3, -1e30);
      for (const auto& v : p.vertices) {
        for (int c = 0; c < 3; ++c) {
          pos.push_back(v.position[c]);
          nor.push_back(v.normal[c]);
          lo[c] = std::min(lo[c], double(v.position[c]));
          hi[c] = std::max(hi[c], double(v.position[c]));
        }
        for (int k = 0; k < 4; ++k) {
          jts.push_back(v.weights[k] > 0 ? v.joints[k] : 0);  // an unused influence names joint 0 (glTF 2.0 §3.7.3.3)
          wts.push_back(v.weights[k]);
        }
      }
      tinygltf::Primitive gp;
      gp.mode = TINYGLTF_MODE_TRIANGLES;
      gp.material = material(p);
      const int ap = accessor(view(pos.data(), pos.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                              TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, p.vertices.size());
      m.accessors[ap].minValues = lo;
      m.accessors[ap].maxValues = hi;
      gp.attributes["POSITION"] = ap;
      gp.attributes["NORMAL"] = accessor(view(nor.data(), nor.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                                         TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, p.vertices.size());
      if (skinned) {
        gp.attributes["JOINTS_0"] = accessor(view(jts.data(), jts.size() * 2, TINYGLTF_TARGET_ARRAY_BUFFER),
                                             TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, p.vertices.size());
        gp.attributes["WEIGHTS_0"] = accessor(view(wts.data(), wts.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                                              TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, p.vertices.size());
      }
      gp.indices = accessor(view(p.indices.data(), p.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                            TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, p.indices.size());
      mesh.primitives.push_back(gp);
    }
    m.meshes.push_back(mesh);
    return static_cast<int>(m.meshes.size() - 1);
  }
};

// ---- reading ----
std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
Matrix4d local(const tinygltf::Node& n) {
  Matrix4d m = Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = n.matrix[static_cast<std::size_t>(i)];
    return m;
  }
  Eigen::Affine3d a = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) a.translate(Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4) a.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) a.scale(Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return a.matrix();
}
double component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: { float f; std::memcpy(&f, p, 4); return f; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? *p / 255.0 : *p;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { std::uint16_t s; std::memcpy(&s, p, 2); return normalized ? s / 65535.0 : s; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { std::uint32_t s; std::memcpy(&s, p, 4); return s; }
    default: return 0;
  }
}
// Reads accessor element i, component c, as a double, whatever its component type.
struct Reader {
  const tinygltf::Model& m;
  const tinygltf::Accessor* a = nullptr;
  const unsigned char* base = nullptr;
  std::size_t stride = 0, count = 0;
  int comps = 0;
  Reader(const tinygltf::Model& model, int index, const std::string& what, const std::string& file) : m(model) {
    if (index < 0 || index >= static_cast<int>(m.accessors.size())) throw duet::Error(file + ": " + what + ": no such accessor");
    a = &m.accessors[static_cast<std::size_t>(index)];
    if (a->bufferView < 0 || a->bufferView >= static_cast<int>(m.bufferViews.size()))
      throw duet::Error(file + ": " + what + ": accessor without data (sparse accessors are not supported)");
    const auto& v = m.bufferViews[static_cast<std::size_t>(a->bufferView)];
    const auto& b = m.buffers.at(static_cast<std::size_t>(v.buffer));
    comps = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a->type));
    const int elem = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a->componentType)) * comps;
    stride = v.byteStride ? v.byteStride : std::size_t(elem);
    count = a->count;
    if (elem <= 0 || v.byteOffset + a->byteOffset + (count ? (count - 1) * stride + std::size_t(elem) : 0) > b.data.size())
      throw duet::Error(file + ": " + what + ": accessor runs past its buffer");
    base = b.data.data() + v.byteOffset + a->byteOffset;
  }
  double get(std::size_t i, int c) const {
    const int size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a->componentType));
    return component(base + i * stride + std::size_t(c * size), a->componentType, a->normalized);
  }
};

std::vector<Primitive> readMesh(const tinygltf::Model& m, int meshIndex, const std::vector<int>* jointToBone,
                                const std::string& file, const Eigen::Matrix3d& turn) {
  std::vector<Primitive> out;
  const auto& mesh = m.meshes.at(static_cast<std::size_t>(meshIndex));
  for (const auto& gp : mesh.primitives) {
    if (gp.mode != TINYGLTF_MODE_TRIANGLES && gp.mode != -1) continue;
    auto attr = [&](const char* n) { auto it = gp.attributes.find(n); return it == gp.attributes.end() ? -1 : it->second; };
    if (attr("POSITION") < 0) throw duet::Error(file + ": mesh '" + mesh.name + "' has a primitive without POSITION");
    Primitive p;
    if (gp.material >= 0 && gp.material < static_cast<int>(m.materials.size())) {
      const auto& mat = m.materials[static_cast<std::size_t>(gp.material)];
      p.material = mat.name;
      const auto& c = mat.pbrMetallicRoughness.baseColorFactor;
      if (c.size() == 4) p.color = {float(c[0]), float(c[1]), float(c[2]), float(c[3])};
    }
    const Reader pos(m, attr("POSITION"), "POSITION", file);
    const int ni = attr("NORMAL");
    std::unique_ptr<Reader> nor = ni >= 0 ? std::make_unique<Reader>(m, ni, "NORMAL", file) : nullptr;
    std::unique_ptr<Reader> jts, wts;
    if (jointToBone) {
      if (attr("JOINTS_0") < 0 || attr("WEIGHTS_0") < 0)
        throw duet::Error(file + ": skinned mesh '" + mesh.name + "' lacks JOINTS_0/WEIGHTS_0");
      jts = std::make_unique<Reader>(m, attr("JOINTS_0"), "JOINTS_0", file);
      wts = std::make_unique<Reader>(m, attr("WEIGHTS_0"), "WEIGHTS_0", file);
    }
    p.vertices.resize(pos.count);
    for (std::size_t i = 0; i < pos.count; ++i) {
      auto& v = p.vertices[i];
      v.position = (turn * Vector3d(pos.get(i, 0), pos.get(i, 1), pos.get(i, 2))).cast<float>();
      v.normal = nor ? Eigen::Vector3f((turn * Vector3d(nor->get(i, 0), nor->get(i, 1), nor->get(i, 2))).normalized().cast<float>())
                     : Eigen::Vector3f::UnitY();
      if (jointToBone) {
        std::map<int, float> w;
        for (int k = 0; k < 4; ++k) {
          const int j = static_cast<int>(jts->get(i, k));
          const float x = static_cast<float>(wts->get(i, k));
          if (x <= 0) continue;
          if (j < 0 || j >= static_cast<int>(jointToBone->size()))
            throw duet::Error(file + ": vertex " + std::to_string(i) + " names joint " + std::to_string(j) + " of a smaller skin");
          w[(*jointToBone)[static_cast<std::size_t>(j)]] += x;
        }
        std::vector<std::pair<float, int>> ws;
        for (auto [b, x] : w) ws.emplace_back(x, b);
        std::sort(ws.rbegin(), ws.rend());
        float sum = 0;
        for (std::size_t k = 0; k < ws.size() && k < 4; ++k) sum += ws[k].first;
        for (std::size_t k = 0; k < 4; ++k) {
          v.joints[k] = k < ws.size() ? static_cast<std::uint16_t>(ws[k].second) : 0;
          v.weights[k] = k < ws.size() && sum > 0 ? ws[k].first / sum : 0;
        }
        if (ws.empty()) v.weights[0] = 1;  // unweighted: follows the hips
      } else {
        v.weights = {1, 0, 0, 0};
      }
    }
    if (gp.indices >= 0) {
      const Reader idx(m, gp.indices, "indices", file);
      for (std::size_t i = 0; i < idx.count; ++i) {
        const auto k = static_cast<std::uint32_t>(idx.get(i, 0));
        if (k >= pos.count) throw duet::Error(file + ": mesh '" + mesh.name + "': index " + std::to_string(k) + " out of range");
        p.indices.push_back(k);
      }
    } else {
      for (std::uint32_t i = 0; i < pos.count; ++i) p.indices.push_back(i);
    }
    out.push_back(std::move(p));
  }
  return out;
}
}  // namespace

void writeGltf(const Avatar& av, const std::filesystem::path& path) {
  Writer w;
  w.m.asset.version = "2.0";
  w.m.asset.generator = "duet (animator/avatar)";
  w.m.buffers.emplace_back();
  const auto& R = av.rig.rest;
  // Nodes: 0 root, 1.. the bones in Bone order, then the meshes.
  tinygltf::Node root;
  root.name = "duet-avatar";
  w.m.nodes.push_back(root);
  for (int b = 0; b < kBoneCount; ++b) {
    tinygltf::Node n;
    n.name = kBoneNames[static_cast<std::size_t>(b)];
    const int par = av.rig.parent[static_cast<std::size_t>(b)];
    const Vector3d t = par < 0 ? R[static_cast<std::size_t>(b)] : Vector3d(R[static_cast<std::size_t>(b)] - R[static_cast<std::size_t>(par)]);
    n.translation = {t.x(), t.y(), t.z()};
    w.m.nodes.push_back(n);
  }
  for (int b = 0; b < kBoneCount; ++b) {
    const int par = av.rig.parent[static_cast<std::size_t>(b)];
    (par < 0 ? w.m.nodes[0] : w.m.nodes[static_cast<std::size_t>(par + 1)]).children.push_back(b + 1);
  }
  // The skin: inverse bind matrices undo each bone's rest position (rest frames are unrotated).
  std::vector<float> ibm;
  for (int b = 0; b < kBoneCount; ++b) {
    Matrix4d m = Matrix4d::Identity();
    m.block<3, 1>(0, 3) = -R[static_cast<std::size_t>(b)];
    for (int i = 0; i < 16; ++i) ibm.push_back(static_cast<float>(m(i % 4, i / 4)));
  }
  tinygltf::Skin skin;
  skin.name = "humanoid";
  skin.skeleton = 1;
  for (int b = 0; b < kBoneCount; ++b) skin.joints.push_back(b + 1);
  skin.inverseBindMatrices =
      w.accessor(w.view(ibm.data(), ibm.size() * 4, 0), TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, kBoneCount);
  w.m.skins.push_back(skin);
  // A skinned mesh's node is a root of the scene (its own transform is ignored: the joints place
  // it); the instruments hang under the avatar's root.
  std::vector<int> sceneRoots = {0};
  auto meshNode = [&](const std::string& name, int mesh, int skinIndex) {
    tinygltf::Node n;
    n.name = name;
    n.mesh = mesh;
    n.skin = skinIndex;
    w.m.nodes.push_back(n);
    const int index = static_cast<int>(w.m.nodes.size() - 1);
    if (skinIndex >= 0) sceneRoots.push_back(index);
    else w.m.nodes[0].children.push_back(index);
  };
  meshNode("body", w.mesh("body", av.body, true), 0);
  meshNode("violin", w.mesh("violin", av.violin, false), -1);
  meshNode("bow", w.mesh("bow", av.bow, false), -1);
  tinygltf::Scene scene;
  scene.name = "duet";
  scene.nodes = sceneRoots;
  w.m.scenes.push_back(scene);
  w.m.defaultScene = 0;
  tinygltf::TinyGLTF io;
  const bool binary = lower(path.extension().string()) == ".glb";
  if (!io.WriteGltfSceneToFile(&w.m, path.string(), true, true, false, binary))
    throw duet::Error(path.string() + ": cannot write the glTF file");
}

BoneMap readBoneMap(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw duet::Error(path.string() + ": cannot open the bone map");
  const auto j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_object()) throw duet::Error(path.string() + ": a bone map is a JSON object {\"hips\": \"NodeName\", ...}");
  BoneMap m;
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* b : kBoneNames) known = known || it.key() == b;
    if (!known) throw duet::Error(path.string() + ": '" + it.key() + "' is not a humanoid bone (hips, spine, chest, neck, head, leftUpperArm, ...)");
    if (!it.value().is_string()) throw duet::Error(path.string() + ": '" + it.key() + "' must map to a node name (a string)");
    m[it.key()] = it.value().get<std::string>();
  }
  return m;
}

Avatar loadGltf(const std::filesystem::path& path, const BoneMap& boneMap) {
  const std::string file = path.string();
  if (!std::filesystem::exists(path)) throw duet::Error(file + ": avatar file not found");
  tinygltf::Model m;
  tinygltf::TinyGLTF io;
  std::string err, warn;
  const std::string ext = lower(path.extension().string());
  const bool ok = (ext == ".glb" || ext == ".vrm") ? io.LoadBinaryFromFile(&m, &err, &warn, file)
                                                   : io.LoadASCIIFromFile(&m, &err, &warn, file);
  if (!ok) throw duet::Error(file + ": not a readable glTF 2.0 file: " + (err.empty() ? warn : err));
  if (m.skins.empty()) throw duet::Error(file + ": no skin: the avatar must be a rigged (skinned) humanoid");
  const auto& skin = m.skins[0];
  // Node -> humanoid bone: VRM 1.0 and 0.x humanoid maps, else the nodes' names.
  std::map<int, int> nodeBone;
  bool vrm0 = false;
  auto boneByName = [](const std::string& name) {
    const std::string n = lower(name);
    for (int b = 0; b < kBoneCount; ++b)
      if (lower(kBoneNames[static_cast<std::size_t>(b)]) == n) return b;
    return -1;
  };
  if (!boneMap.empty()) {
    for (const auto& [bone, nodeName] : boneMap) {
      const int b = boneByName(bone);
      for (std::size_t n = 0; n < m.nodes.size(); ++n)
        if (m.nodes[n].name == nodeName && b >= 0) nodeBone[static_cast<int>(n)] = b;
    }
  } else if (auto it = m.extensions.find("VRMC_vrm"); it != m.extensions.end()) {
    const auto& hb = it->second.Get("humanoid").Get("humanBones");
    for (const auto& key : hb.Keys()) {
      const int b = boneByName(key);
      if (b >= 0 && hb.Get(key).Has("node")) nodeBone[hb.Get(key).Get("node").GetNumberAsInt()] = b;
    }
  } else if (auto it0 = m.extensions.find("VRM"); it0 != m.extensions.end()) {
    vrm0 = true;
    const auto& hb = it0->second.Get("humanoid").Get("humanBones");
    for (std::size_t i = 0; i < hb.ArrayLen(); ++i) {
      // VRM 0.x's thumb is Proximal, Intermediate, Distal; 1.0's (ours) Metacarpal, Proximal, Distal.
      std::string name = hb.Get(static_cast<int>(i)).Get("bone").Get<std::string>();
      if (name.ends_with("ThumbProximal")) name.replace(name.size() - 8, 8, "Metacarpal");
      else if (name.ends_with("ThumbIntermediate")) name.replace(name.size() - 12, 12, "Proximal");
      const int b = boneByName(name);
      if (b >= 0) nodeBone[hb.Get(static_cast<int>(i)).Get("node").GetNumberAsInt()] = b;
    }
  } else {
    for (int j : skin.joints)
      if (j >= 0 && j < static_cast<int>(m.nodes.size()))
        if (const int b = boneByName(m.nodes[static_cast<std::size_t>(j)].name); b >= 0) nodeBone[j] = b;
  }
  // VRM 0.x models face -z: turn them about y to face the audience (+z) like every other.
  const Eigen::Matrix3d turn = vrm0 ? Eigen::Matrix3d(Eigen::AngleAxisd(3.14159265358979323846, Vector3d::UnitY()))
                                    : Eigen::Matrix3d::Identity();
  // Global rest transforms and parents of every node.
  std::vector<int> parentOf(m.nodes.size(), -1);
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children)
      if (c >= 0 && c < static_cast<int>(m.nodes.size())) parentOf[static_cast<std::size_t>(c)] = static_cast<int>(i);
  std::vector<Matrix4d> global(m.nodes.size());
  std::vector<bool> done(m.nodes.size(), false);
  std::function<const Matrix4d&(int, int)> g = [&](int n, int depth) -> const Matrix4d& {
    if (depth > 256) throw duet::Error(file + ": the node hierarchy has a cycle");
    auto i = static_cast<std::size_t>(n);
    if (!done[i]) {
      global[i] = (parentOf[i] >= 0 ? g(parentOf[i], depth + 1) : Matrix4d::Identity()) * local(m.nodes[i]);
      done[i] = true;
    }
    return global[i];
  };
  Avatar av;
  std::array<bool, kBoneCount> have{};
  for (auto [node, b] : nodeBone) {
    if (node < 0 || node >= static_cast<int>(m.nodes.size())) continue;
    av.rig.rest[static_cast<std::size_t>(b)] = turn * g(node, 0).block<3, 1>(0, 3);
    have[static_cast<std::size_t>(b)] = true;
  }
  const motion::Rig standard = motion::Rig::standard();
  av.rig.parent = standard.parent;
  std::string missing;
  using namespace motion;
  for (int b = 0; b < kBoneCount; ++b) {
    const bool optional =
        b == kBLShoulder || b == kBRShoulder || b == kBLFoot || b == kBRFoot || b == kBChest || b >= kBodyBoneCount;
    if (!have[static_cast<std::size_t>(b)] && !optional) missing += std::string(missing.empty() ? "" : ", ") + kBoneNames[static_cast<std::size_t>(b)];
  }
  if (!missing.empty())
    throw duet::Error(file + ": the skin lacks humanoid bones: " + missing +
                      " (name the joints as VRM's humanoid bones, or use a VRM file)");
  auto& R = av.rig.rest;
  if (!have[kBChest]) R[kBChest] = 0.5 * (R[kBSpine] + R[kBNeck]);
  if (!have[kBLShoulder]) R[kBLShoulder] = R[kBChest] + 0.2 * (R[kBLUpperArm] - R[kBChest]);
  if (!have[kBRShoulder]) R[kBRShoulder] = R[kBChest] + 0.2 * (R[kBRUpperArm] - R[kBChest]);
  if (!have[kBLFoot]) R[kBLFoot] = R[kBLLowerLeg] + Vector3d(0, -0.4, 0);
  if (!have[kBRFoot]) R[kBRFoot] = R[kBRLowerLeg] + Vector3d(0, -0.4, 0);
  av.rig.leftHandTail = R[kBLHand] + 0.7 * (R[kBLHand] - R[kBLLowerArm]);
  av.rig.rightHandTail = R[kBRHand] + 0.7 * (R[kBRHand] - R[kBRLowerArm]);
  av.rig.headTail = R[kBHead] + Vector3d(0, 0.18, 0);
  // Fingers the avatar lacks (many VRMs have no thumbs or no distal bones) stand where the
  // project's own hand has them, from their nearest present ancestor, scaled to the forearm;
  // their vertices follow that ancestor. Each tip continues its distal bone.
  for (int side = 0; side < 2; ++side) {
    const Bone hand = side == 0 ? kBLHand : kBRHand, lower = side == 0 ? kBLLowerArm : kBRLowerArm;
    const double k = (R[hand] - R[lower]).norm() / std::max(1e-6, (standard.rest[hand] - standard.rest[lower]).norm());
    for (int f = 0; f < kFingers; ++f) {
      for (int j = 0; j < 3; ++j) {
        const auto b = static_cast<std::size_t>(fingerBone(side, f, j));
        if (have[b]) continue;
        const auto anc = static_cast<std::size_t>(standard.parent[b]);
        R[b] = R[anc] + k * (standard.rest[b] - standard.rest[anc]);
      }
      const auto d = static_cast<std::size_t>(fingerBone(side, f, 2)), m1 = static_cast<std::size_t>(fingerBone(side, f, 1));
      const double tipLength = k * (standard.fingerTip[static_cast<std::size_t>(side * kFingers + f)] - standard.rest[d]).norm();
      const Vector3d dir = R[d] - R[m1];
      av.rig.fingerTip[static_cast<std::size_t>(side * kFingers + f)] =
          dir.norm() > 1e-6 ? Vector3d(R[d] + tipLength * dir.normalized())
                            : Vector3d(R[d] + k * (standard.fingerTip[static_cast<std::size_t>(side * kFingers + f)] - standard.rest[d]));
    }
  }
  // Skin joint -> bone: its own, else its nearest mapped ancestor's (fingers follow the hand).
  std::vector<int> jointToBone;
  for (int j : skin.joints) {
    int n = j, b = -1;
    for (int depth = 0; n >= 0 && depth < 256 && b < 0; ++depth) {
      if (auto it = nodeBone.find(n); it != nodeBone.end()) b = it->second;
      else n = parentOf[static_cast<std::size_t>(n)];
    }
    jointToBone.push_back(b < 0 ? kBHips : b);
  }
  for (std::size_t i = 0; i < m.nodes.size(); ++i) {
    const auto& n = m.nodes[i];
    if (n.mesh < 0 || n.mesh >= static_cast<int>(m.meshes.size())) continue;
    const std::string name = lower(n.name);
    if (name == "violin") av.violin = readMesh(m, n.mesh, nullptr, file, turn);
    else if (name == "bow") av.bow = readMesh(m, n.mesh, nullptr, file, turn);
    else if (n.skin == 0)
      for (auto& p : readMesh(m, n.mesh, &jointToBone, file, turn)) av.body.push_back(std::move(p));
  }
  if (av.body.empty()) throw duet::Error(file + ": no mesh is skinned to the humanoid");
  // A user avatar without instruments plays the project's own.
  if (av.violin.empty() || av.bow.empty()) {
    const Avatar d = makeDefaultAvatar();
    if (av.violin.empty()) av.violin = d.violin;
    if (av.bow.empty()) av.bow = d.bow;
  }
  auto maxY = [](const std::vector<Primitive>& ps) {
    double y = 0;
    for (const auto& p : ps)
      for (const auto& v : p.vertices) y = std::max(y, double(v.position.y()));
    return y;
  };
  av.bowLength = maxY(av.bow);
  av.violinLength = maxY(av.violin);
  return av;
}

}  // namespace animator::avatar
