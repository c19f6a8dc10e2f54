#include "animator/vmc/vmc.hpp"

#include <string>

#include "common/error.hpp"
#include "protocol/osc.hpp"

namespace animator::vmc {
using motion::kBoneCount;
using protocol::osc::Arg;

const std::array<const char*, kBoneCount> kUnityBoneNames = {
    "Hips", "Spine", "Chest", "Neck", "Head",
    "LeftShoulder", "LeftUpperArm", "LeftLowerArm", "LeftHand",
    "RightShoulder", "RightUpperArm", "RightLowerArm", "RightHand",
    "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "RightUpperLeg", "RightLowerLeg", "RightFoot",
    // Unity's HumanBodyBones names the thumb's three Proximal, Intermediate, Distal.
    "LeftThumbProximal", "LeftThumbIntermediate", "LeftThumbDistal",
    "LeftIndexProximal", "LeftIndexIntermediate", "LeftIndexDistal",
    "LeftMiddleProximal", "LeftMiddleIntermediate", "LeftMiddleDistal",
    "LeftRingProximal", "LeftRingIntermediate", "LeftRingDistal",
    "LeftLittleProximal", "LeftLittleIntermediate", "LeftLittleDistal",
    "RightThumbProximal", "RightThumbIntermediate", "RightThumbDistal",
    "RightIndexProximal", "RightIndexIntermediate", "RightIndexDistal",
    "RightMiddleProximal", "RightMiddleIntermediate", "RightMiddleDistal",
    "RightRingProximal", "RightRingIntermediate", "RightRingDistal",
    "RightLittleProximal", "RightLittleIntermediate", "RightLittleDistal"};

namespace {
Arg f(double v) { return Arg{'f', static_cast<float>(v), {}, 0}; }
Arg i(int v) { return Arg{'i', 0, {}, v}; }
Arg s(const std::string& v) { return Arg{'s', 0, v, 0}; }

// The avatar's right-handed space to Unity's left-handed one: mirror x.
std::vector<Arg> transform(const std::string& name, const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond n = q.normalized();
  return {s(name), f(-p.x()), f(p.y()), f(p.z()), f(n.x()), f(-n.y()), f(-n.z()), f(n.w())};
}
}  // namespace

std::vector<std::vector<std::uint8_t>> frame(const motion::Rig& rig, const motion::RigPose& pose,
                                             const std::optional<Instruments>& instruments, double timeS) {
  using protocol::osc::message;
  std::vector<std::vector<std::uint8_t>> messages;
  messages.push_back(message("/VMC/Ext/OK", {i(1), i(3), i(0), i(1)}));
  messages.push_back(message("/VMC/Ext/T", {f(timeS)}));
  messages.push_back(message("/VMC/Ext/Root/Pos", transform("root", Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity())));
  for (int b = 0; b < kBoneCount; ++b) {
    const auto bi = static_cast<std::size_t>(b);
    const int parent = rig.parent[bi];
    Eigen::Quaterniond local = pose.rotation[bi];
    Eigen::Vector3d offset = pose.head[bi];  // the hips: where they are
    if (parent >= 0) {
      const auto pi = static_cast<std::size_t>(parent);
      local = pose.rotation[pi].conjugate() * pose.rotation[bi];
      offset = rig.rest[bi] - rig.rest[pi];
    }
    messages.push_back(message("/VMC/Ext/Bone/Pos", transform(kUnityBoneNames[bi], offset, local)));
  }
  if (instruments) {
    messages.push_back(message("/VMC/Ext/Tra/Pos", transform("duet-violin", instruments->violin.translation(),
                                                             Eigen::Quaterniond(instruments->violin.rotation()))));
    messages.push_back(message("/VMC/Ext/Tra/Pos", transform("duet-bow", instruments->bow.translation(),
                                                             Eigen::Quaterniond(instruments->bow.rotation()))));
  }
  // Bundles that fit one datagram each (16 bytes of header, 4 of size per message).
  std::vector<std::vector<std::uint8_t>> out;
  std::vector<std::vector<std::uint8_t>> group;
  std::size_t size = 16;
  for (auto& m : messages) {
    if (!group.empty() && size + 4 + m.size() > kMaxDatagram) {
      out.push_back(protocol::osc::bundle(group));
      group.clear();
      size = 16;
    }
    size += 4 + m.size();
    group.push_back(std::move(m));
  }
  if (!group.empty()) out.push_back(protocol::osc::bundle(group));
  return out;
}

VmcSender::VmcSender(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& to)
    : m_socket(io), m_to(to) {
  boost::system::error_code ec;
  m_socket.open(to.protocol(), ec);
  if (!ec) m_socket.non_blocking(true, ec);
  if (ec) throw duet::Error("cannot open a socket for VMC output to " + to.address().to_string() + ": " + ec.message());
}

void VmcSender::send(const std::vector<std::vector<std::uint8_t>>& datagrams) {
  bool ok = true;
  for (const auto& d : datagrams) {
    boost::system::error_code ec;
    m_socket.send_to(boost::asio::buffer(d), m_to, 0, ec);
    if (ec) ok = false;
  }
  ++m_frames;
  if (!ok) ++m_failures;
}

}  // namespace animator::vmc
