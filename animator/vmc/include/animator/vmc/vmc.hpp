#pragma once
// VMC protocol output (the Virtual Motion Capture protocol, protocol.vmc.info; OSC over UDP,
// port 39539 by default): the violinist's pose for VTuber software (VSeeFace, VNyan, EVMC4U in
// Unity, VMC4B in Blender, ...), Duet being the "performer" and the app the "marionette".
//
// One frame is these messages, packed into OSC bundles of at most kMaxDatagram bytes:
//   /VMC/Ext/OK   i 1  i 3  i 0  i 1             model loaded, calibrated, normal mode, tracking
//   /VMC/Ext/T    f seconds                      the sender's time
//   /VMC/Ext/Root/Pos s "root" f px py pz qx qy qz qw        the model root (identity)
//   /VMC/Ext/Bone/Pos s <name> f px py pz qx qy qz qw        19 bones, Unity HumanBodyBones
//                                                 names, each local to its parent
//   /VMC/Ext/Tra/Pos  s "duet-violin" | "duet-bow" f px py pz qx qy qz qw
//                                                 the instruments as virtual trackers (absolute),
//                                                 for apps that attach props to trackers
// Coordinates are Unity's (left-handed, y up, the avatar facing +z): positions (-x, y, z) and
// quaternions (x, -y, -z, w) of the avatar's own space (right-handed, its left at +x). A bone's
// local rotation is relative to the rest (T-)pose, as a normalised VRM humanoid expects; its
// local position is its rest offset from the parent (the hips: their position above the root).
// Pure: bytes out; VmcSender puts them on a socket.
#include <Eigen/Geometry>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <cstdint>
#include <optional>
#include <vector>

#include "animator/motion/ik.hpp"

namespace animator::vmc {

inline constexpr unsigned short kDefaultPort = 39539;
inline constexpr std::size_t kMaxDatagram = 1200;

// Unity's HumanBodyBones names of the bones the binder drives (motion::Bone order).
extern const std::array<const char*, motion::kBoneCount> kUnityBoneNames;

struct Instruments {
  Eigen::Affine3d violin, bow;  // instrument frame -> avatar space
};

// The datagrams (OSC bundles) of one frame.
std::vector<std::vector<std::uint8_t>> frame(const motion::Rig& rig, const motion::RigPose& pose,
                                             const std::optional<Instruments>& instruments, double timeS);

// Sends frames to one VMC receiver; a send that fails (no receiver yet, a full buffer) is
// counted and skipped: VMC is a stream of whole frames, the next one replaces it.
class VmcSender {
 public:
  VmcSender(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& to);
  void send(const std::vector<std::vector<std::uint8_t>>& datagrams);
  std::uint64_t frames() const { return m_frames; }
  std::uint64_t failures() const { return m_failures; }

 private:
  boost::asio::ip::udp::socket m_socket;
  boost::asio::ip::udp::endpoint m_to;
  std::uint64_t m_frames = 0, m_failures = 0;
};

}  // namespace animator::vmc
