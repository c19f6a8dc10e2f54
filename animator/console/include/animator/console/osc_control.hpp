#pragma once
// The console's commands as OSC messages, for TouchOSC, Max or Pure Data: a UDP socket of its
// own (Asio, on its own thread), each datagram parsed by liblo.
//
//   /duet/hold   /duet/resume   /duet/mute   /duet/unmute   /duet/panic
//   /duet/jump   i|f|d bar      /duet/volume f|d|i value    /duet/lead f|d|i ms
//
// A message with a missing or wrong argument, an unknown address or bytes that are not OSC is
// counted by reason and logged (at most once a second) and changes nothing. OSC carries no token:
// the socket listens on the loopback unless --allow-network names another address, as every
// other socket here does; give it a private interface on a stage network.
#include <boost/asio/ip/udp.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "animator/console/server.hpp"

namespace animator::console {

class OscControl {
 public:
  // Binds now (throws duet::Error naming the address).
  OscControl(const boost::asio::ip::udp::endpoint& at, const Bars& bars, CommandHandler onCommand);
  ~OscControl();
  OscControl(const OscControl&) = delete;
  OscControl& operator=(const OscControl&) = delete;
  unsigned short port() const;
  void start();
  void stop();  // idempotent
  nlohmann::json counters() const;

  // One datagram to a command, or an error naming the problem (pure; tests use it).
  static Parsed parse(const void* data, std::size_t size, const Bars& bars);

  struct Impl;

 private:
  std::unique_ptr<Impl> m;
};

}  // namespace animator::console
