// VMC protocol output: the bytes are OSC bundles a VMC receiver parses, every bone is there
// under its Unity name, and the local transforms put back together give the pose that was
// solved (in Unity's mirrored coordinates).
#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <string>

#include "animator/vmc/vmc.hpp"

using namespace animator;

namespace {
// A small OSC reader for the test: bundles of messages with i, f and s arguments.
struct Message {
  std::string address;
  std::vector<float> f;
  std::vector<std::int32_t> i;
  std::vector<std::string> s;
};
std::uint32_t be32(const std::vector<std::uint8_t>& d, std::size_t at) {
  return (std::uint32_t(d.at(at)) << 24) | (std::uint32_t(d.at(at + 1)) << 16) | (std::uint32_t(d.at(at + 2)) << 8) | d.at(at + 3);
}
std::string str(const std::vector<std::uint8_t>& d, std::size_t& at) {
  std::string out;
  while (d.at(at) != 0) out += static_cast<char>(d[at++]);
  at = (at + 4) & ~std::size_t(3);
  return out;
}
Message parseMessage(const std::vector<std::uint8_t>& d) {
  Message m;
  std::size_t at = 0;
  m.address = str(d, at);
  const std::string tags = str(d, at);
  EXPECT_EQ(tags[0], ',');
  for (char t : tags.substr(1)) {
    if (t == 's') {
      m.s.push_back(str(d, at));
    } else {
      const std::uint32_t bits = be32(d, at);
      at += 4;
      if (t == 'i') {
        m.i.push_back(static_cast<std::int32_t>(bits));
      } else {
        EXPECT_EQ(t, 'f');
        float v;
        std::memcpy(&v, &bits, 4);
        m.f.push_back(v);
      }
    }
  }
  EXPECT_EQ(at, d.size()) << m.address;
  return m;
}
std::vector<Message> parseBundle(const std::vector<std::uint8_t>& d) {
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(d.data())), "#bundle");
  EXPECT_EQ(be32(d, 8), 0u);
  EXPECT_EQ(be32(d, 12), 1u);  // immediately
  std::vector<Message> out;
  for (std::size_t at = 16; at < d.size();) {
    const std::uint32_t n = be32(d, at);
    out.push_back(parseMessage(std::vector<std::uint8_t>(d.begin() + long(at + 4), d.begin() + long(at + 4 + n))));
    at += 4 + n;
  }
  return out;
}
// Back from Unity's coordinates to the avatar's.
Eigen::Quaterniond fromUnity(const Message& m) { return Eigen::Quaterniond(m.f[6], m.f[3], -m.f[4], -m.f[5]); }
Eigen::Vector3d posFromUnity(const Message& m) { return {-m.f[0], m.f[1], m.f[2]}; }
}  // namespace

TEST(Vmc, AFrameIsBundlesOfEveryBoneUnderItsUnityName) {
  const auto rig = motion::Rig::standard();
  motion::IkSolver ik(rig);
  const auto& pose = ik.solve(motion::playingPose(0.3));
  vmc::Instruments inst{Eigen::Affine3d(Eigen::Translation3d(0.1, 1.4, 0.2)), Eigen::Affine3d::Identity()};
  const auto datagrams = vmc::frame(rig, pose, inst, 12.5);
  ASSERT_GE(datagrams.size(), 2u);  // 19 bones do not fit one 1200-byte datagram
  std::map<std::string, Message> bones;
  std::map<std::string, int> count;
  std::map<std::string, Message> trackers;
  for (const auto& d : datagrams) {
    EXPECT_LE(d.size(), vmc::kMaxDatagram);
    for (const auto& m : parseBundle(d)) {
      ++count[m.address];
      if (m.address == "/VMC/Ext/Bone/Pos") bones[m.s.at(0)] = m;
      if (m.address == "/VMC/Ext/Tra/Pos") trackers[m.s.at(0)] = m;
      if (m.address == "/VMC/Ext/OK") {
        EXPECT_EQ(m.i, (std::vector<std::int32_t>{1, 3, 0, 1}));
      } else if (m.address == "/VMC/Ext/T") {
        EXPECT_FLOAT_EQ(m.f.at(0), 12.5f);
      } else if (m.address == "/VMC/Ext/Root/Pos") {
        EXPECT_EQ(m.s.at(0), "root");
      }
    }
  }
  EXPECT_EQ(count["/VMC/Ext/OK"], 1);
  EXPECT_EQ(count["/VMC/Ext/T"], 1);
  EXPECT_EQ(count["/VMC/Ext/Root/Pos"], 1);
  EXPECT_EQ(count["/VMC/Ext/Bone/Pos"], motion::kBoneCount);
  for (const char* name : vmc::kUnityBoneNames) EXPECT_TRUE(bones.count(name)) << name;
  ASSERT_TRUE(trackers.count("duet-violin") && trackers.count("duet-bow"));
  EXPECT_NEAR(trackers["duet-violin"].f[0], -0.1f, 1e-6);  // x mirrored

  // Composing the local rotations down each chain gives the solved global rotations; the hips
  // carry their position.
  for (int b = 0; b < motion::kBoneCount; ++b) {
    Eigen::Quaterniond global = Eigen::Quaterniond::Identity();
    std::vector<int> chain;
    for (int x = b; x >= 0; x = rig.parent[static_cast<std::size_t>(x)]) chain.insert(chain.begin(), x);
    for (int x : chain) global = global * fromUnity(bones[vmc::kUnityBoneNames[static_cast<std::size_t>(x)]]);
    EXPECT_LT(global.angularDistance(pose.rotation[static_cast<std::size_t>(b)]), 1e-5) << vmc::kUnityBoneNames[static_cast<std::size_t>(b)];
    const auto& m = bones[vmc::kUnityBoneNames[static_cast<std::size_t>(b)]];
    EXPECT_NEAR(Eigen::Quaternionf(m.f[6], m.f[3], m.f[4], m.f[5]).norm(), 1.0f, 1e-5);
  }
  EXPECT_LT((posFromUnity(bones["Hips"]) - pose.head[motion::kBHips]).norm(), 1e-6);
  EXPECT_LT((posFromUnity(bones["LeftLowerArm"]) - (rig.rest[motion::kBLLowerArm] - rig.rest[motion::kBLUpperArm])).norm(), 1e-6);
}

TEST(Vmc, UnityCoordinatesMirrorX) {
  // The avatar turned 30 degrees toward its left (about +y, right-handed) is, in Unity's
  // left-handed space, the same turn about +y with the opposite sign; its left (+x) is -x there.
  const auto rig = motion::Rig::standard();
  motion::RigPose pose;
  for (int b = 0; b < motion::kBoneCount; ++b) {
    pose.rotation[static_cast<std::size_t>(b)] = Eigen::Quaterniond(Eigen::AngleAxisd(0.5236, Eigen::Vector3d::UnitY()));
    pose.head[static_cast<std::size_t>(b)] = rig.rest[static_cast<std::size_t>(b)] + Eigen::Vector3d(0.25, 0, 0);
  }
  Message hips;
  for (const auto& d : vmc::frame(rig, pose, std::nullopt, 0))
    for (const auto& m : parseBundle(d))
      if (m.address == "/VMC/Ext/Bone/Pos" && m.s[0] == "Hips") hips = m;
  ASSERT_EQ(hips.f.size(), 7u);
  EXPECT_NEAR(hips.f[0], -(rig.rest[motion::kBHips].x() + 0.25), 1e-6);
  EXPECT_NEAR(hips.f[4], -std::sin(0.5236 / 2), 1e-6);  // q.y
  EXPECT_NEAR(hips.f[6], std::cos(0.5236 / 2), 1e-6);   // q.w
}
