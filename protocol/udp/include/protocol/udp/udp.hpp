#pragma once
// UDP transport for duet/1 on Boost.Asio.
//
// Sender: thread-safe send of one encoded packet to one or more endpoints (synchronous
// non-blocking send_to; a full socket buffer drops the packet and counts it).
// Receiver: binds HOST:PORT, decodes and validates each datagram, keeps per-reason rejection
// counters, judges each decoded packet with the Gate (sequence and plausibility, v1/gate.hpp),
// and calls the handler for each accepted packet from the thread running the io_context. A bad
// datagram is logged (rate-limited), counted and skipped.
#include <array>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <functional>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "protocol/v1/auth.hpp"
#include "protocol/v1/codec.hpp"
#include "protocol/v1/gate.hpp"

namespace protocol::udp {

boost::asio::ip::udp::endpoint resolve(boost::asio::io_context& io, const std::string& host,
                                       unsigned short port);

// Nothing reaches or leaves the machine unless asked. Throws duet::UsageError naming `option`
// and `allowFlag` unless `allowNetwork` or the traffic stays on this machine: a loopback address
// (127.0.0.0/8, ::1), or a multicast group used through a loopback interface.
void requireOnMachine(const boost::asio::ip::udp::endpoint& endpoint, const std::string& multicastInterface,
                      bool allowNetwork, const std::string& option, const std::string& allowFlag);
void requireOnMachine(const std::string& interfaceAddress, bool allowNetwork, const std::string& option,
                      const std::string& allowFlag);

class Sender {
 public:
  // A multicast target (IPv4 224.0.0.0/4) goes out of the interface with address
  // `multicastInterface` (loopback by default: nothing leaves the machine unless asked), TTL 1.
  // `oscTargets` get the position as OSC messages (protocol/osc.hpp) instead of duet/1 JSON.
  Sender(boost::asio::io_context& io, std::vector<boost::asio::ip::udp::endpoint> targets,
         const std::string& multicastInterface = "127.0.0.1",
         std::vector<boost::asio::ip::udp::endpoint> oscTargets = {});
  // Encodes and sends; returns false if any target failed (counted in failures()).
  bool send(const v1::Position& p);
  // Signs every duet/1 packet with this key from now on (see protocol/v1/auth.hpp).
  void setKey(const v1::Key& key) { m_key = key; }
  std::uint64_t sent() const { return m_sent; }
  std::uint64_t failures() const { return m_failures; }

 private:
  boost::asio::ip::udp::socket m_socket4;
  boost::asio::ip::udp::socket m_socket6;
  std::vector<boost::asio::ip::udp::endpoint> m_targets, m_osc;
  std::optional<v1::Key> m_key;
  std::atomic<std::uint64_t> m_sent{0}, m_failures{0};
};

struct ReceiverCounters {
  std::uint64_t received = 0;
  std::uint64_t accepted = 0;
  std::array<std::uint64_t, v1::kRejectCount> rejected{};
  std::array<std::uint64_t, v1::kRuleCount> implausibleByRule{};
  std::uint64_t stale = 0, duplicates = 0, lostBySeqGap = 0, sessionChanges = 0, jumpsFollowed = 0;
  std::uint64_t handlerErrors = 0;  // exceptions while handling a datagram (receiving went on)
  nlohmann::json toJson() const;
};

// What the receiver knows of an accepted packet besides its content.
struct Delivery {
  double arrivalS = 0;          // the receive clock (steady seconds, or the injected clock)
  bool sessionChanged = false;  // the first packet of a new tracker session
  bool rebased = false;         // the gate followed a confirmed change of the same session's
                                // stream (its live clock or position moved): re-base on it
};

class Receiver {
 public:
  using Handler = std::function<void(const v1::Position&, const Delivery&)>;
  // Binding to a multicast group (IPv4) joins it on the interface with address
  // `multicastInterface` and shares the port with other listeners of the group.
  Receiver(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& bindTo, Handler handler,
           const std::string& multicastInterface = "127.0.0.1", const v1::GateConfig& gate = {});
  void start();
  // Safe from any thread: the socket is closed on the io_context's thread (or, if that has
  // stopped by then, by the destructor).
  void stop();
  boost::asio::ip::udp::endpoint localEndpoint() const { return m_socket.local_endpoint(); }
  // Safe from any thread: a snapshot of the counters.
  ReceiverCounters counters() const;

  // Accepts only packets signed with this key from now on (others: rejected, "unauthenticated").
  void setKey(const v1::Key& key) { m_key = key; }
  // The receive clock (seconds of a monotonic clock; the steady clock by default). Tests inject
  // a simulated one. Set before start().
  void setClock(double (*now)()) { m_now = now; }
  // Exposed for tests: handles one datagram as if it had arrived now (on the receive clock).
  void handleDatagram(const char* data, std::size_t size);

 private:
  void receiveNext();
  void drainQueued();
  void handleSafely(const char* data, std::size_t size) noexcept;
  boost::asio::ip::udp::socket m_socket;
  Handler m_handler;
  std::array<char, 65536> m_buffer{};
  std::vector<char> m_batch;  // recvmmsg slots
  boost::asio::ip::udp::endpoint m_from;
  v1::Gate m_gate;
  double (*m_now)();
  std::optional<v1::Key> m_key;
  std::atomic<std::uint64_t> m_received{0}, m_accepted{0};
  std::array<std::atomic<std::uint64_t>, v1::kRejectCount> m_rejected{};
  std::array<std::atomic<std::uint64_t>, v1::kRuleCount> m_implausible{};
  std::atomic<std::uint64_t> m_stale{0}, m_duplicates{0}, m_lost{0}, m_sessions{0}, m_jumps{0}, m_errors{0};
};

}  // namespace protocol::udp
