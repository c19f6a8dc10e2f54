#pragma once
// Cues over UDP (duet/1.2, protocol/README.md): the animator's operator tells the tracker where
// the pianist is. CueSender is the animator's end, CueReceiver the tracker's (duet-tracker
// --control HOST:PORT). A receiver with a key takes only cues signed with it; within a sender's
// session a cue whose seq is not above the last one taken is refused (a replay, a duplicate, a
// reordered resend). Every refusal is counted by reason and logged at most once a second.
#include <array>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "protocol/v1/auth.hpp"
#include "protocol/v1/codec.hpp"

namespace protocol::udp {

class CueSender {
 public:
  CueSender(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& to);
  void setKey(const v1::Key& key) { m_key = key; }
  // Sends a cue at reference seconds `refS` (bar: as named, 0 = none); false if sending failed.
  // Sends it twice, 5 ms apart, so one lost datagram costs nothing (the second is a duplicate
  // by seq, refused quietly).
  bool send(double refS, int bar);
  std::uint64_t sent() const { return m_sent; }
  std::uint64_t failures() const { return m_failures; }

 private:
  boost::asio::ip::udp::socket m_socket;
  boost::asio::ip::udp::endpoint m_to;
  std::optional<v1::Key> m_key;
  std::array<char, v1::kSessionIdLength + 1> m_session;
  std::uint64_t m_seq = 0;
  std::atomic<std::uint64_t> m_sent{0}, m_failures{0};
};

class CueReceiver {
 public:
  using Handler = std::function<void(const v1::Cue&)>;
  CueReceiver(boost::asio::io_context& io, const boost::asio::ip::udp::endpoint& bindTo, Handler handler);
  void setKey(const v1::Key& key) { m_key = key; }
  void start();
  void stop();
  boost::asio::ip::udp::endpoint localEndpoint() const { return m_socket.local_endpoint(); }
  // Handles one datagram as if it had arrived (tests).
  void handleDatagram(const char* data, std::size_t size);
  nlohmann::json counters() const;  // received, accepted, duplicates, rejected by reason

 private:
  void receiveNext();
  boost::asio::ip::udp::socket m_socket;
  Handler m_handler;
  std::array<char, 2048> m_buffer{};
  boost::asio::ip::udp::endpoint m_from;
  std::optional<v1::Key> m_key;
  std::array<char, v1::kSessionIdLength + 1> m_session{};
  std::uint64_t m_lastSeq = 0;
  bool m_any = false;
  double m_lastWarn = -1;
  std::atomic<std::uint64_t> m_received{0}, m_accepted{0}, m_duplicates{0};
  std::array<std::atomic<std::uint64_t>, v1::kRejectCount> m_rejected{};
};

}  // namespace protocol::udp
