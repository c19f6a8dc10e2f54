#include "protocol/udp/udp.hpp"

#ifdef __linux__
#include <sys/socket.h>
#endif

#include <boost/asio/ip/address.hpp>
#include <boost/asio/ip/multicast.hpp>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <cstdio>

#include "common/error.hpp"
#include "protocol/osc.hpp"
#include "common/log.hpp"

namespace protocol::udp {
namespace asio = boost::asio;
using asio::ip::udp;

udp::endpoint resolve(asio::io_context& io, const std::string& host, unsigned short port) {
  boost::system::error_code ec;
  auto addr = asio::ip::make_address(host, ec);
  if (!ec) return {addr, port};
  udp::resolver resolver(io);
  auto results = resolver.resolve(host, std::to_string(port), ec);
  if (ec || results.empty()) throw duet::Error("cannot resolve host '" + host + "': " + ec.message());
  return *results.begin();
}

namespace {
asio::ip::address_v4 interfaceAddress(const std::string& text) {
  boost::system::error_code ec;
  const auto a = asio::ip::make_address_v4(text, ec);
  if (ec) throw duet::Error("multicast interface '" + text + "' is not an IPv4 address");
  return a;
}
// An interface that keeps traffic on this machine: a loopback address, or text that is no
// address at all (the socket's setup then names it).
bool staysOnMachine(const std::string& interfaceText) {
  boost::system::error_code ec;
  const auto a = asio::ip::make_address(interfaceText, ec);
  return ec || a.is_loopback();
}
}  // namespace

void requireOnMachine(const std::string& interfaceAddress, bool allowNetwork, const std::string& option,
                      const std::string& allowFlag) {
  if (allowNetwork || staysOnMachine(interfaceAddress)) return;
  throw duet::UsageError(option + " " + interfaceAddress +
                         " is not a loopback interface: packets would cross the network. Add " + allowFlag +
                         " to mean it (and see the README on --key)");
}

void requireOnMachine(const udp::endpoint& endpoint, const std::string& multicastInterface, bool allowNetwork,
                      const std::string& option, const std::string& allowFlag) {
  if (allowNetwork) return;
  const auto a = endpoint.address();
  if (a.is_loopback()) return;
  if (a.is_multicast() && staysOnMachine(multicastInterface)) return;
  throw duet::UsageError(option + " " + endpoint.address().to_string() + ":" + std::to_string(endpoint.port()) +
                         " is not on this machine (not a loopback address): add " + allowFlag +
                         " to use the network (and see the README on --key)");
}

Sender::Sender(asio::io_context& io, std::vector<udp::endpoint> targets, const std::string& multicastInterface,
               std::vector<udp::endpoint> oscTargets)
    : m_socket4(io), m_socket6(io), m_targets(std::move(targets)), m_osc(std::move(oscTargets)) {
  std::vector<udp::endpoint> all = m_targets;
  all.insert(all.end(), m_osc.begin(), m_osc.end());
  for (const auto& t : all) {
    auto& s = t.address().is_v4() ? m_socket4 : m_socket6;
    if (!s.is_open()) {
      s.open(t.protocol());
      s.non_blocking(true);
    }
    if (t.address().is_multicast()) {
      if (!t.address().is_v4()) throw duet::Error("multicast to " + t.address().to_string() + ": only IPv4 groups are supported");
      boost::system::error_code ec;
      s.set_option(asio::ip::multicast::outbound_interface(interfaceAddress(multicastInterface)), ec);
      if (!ec) s.set_option(asio::ip::multicast::hops(1), ec);
      if (!ec) s.set_option(asio::ip::multicast::enable_loopback(true), ec);
      if (ec) throw duet::Error("cannot send to multicast group " + t.address().to_string() + " via " + multicastInterface + ": " + ec.message());
    }
  }
}

bool Sender::send(const v1::Position& p) {
  bool ok = true;
  auto sendTo = [&](const udp::endpoint& t, const auto& bytes) {
    boost::system::error_code ec;
    auto& s = t.address().is_v4() ? m_socket4 : m_socket6;
    s.send_to(asio::buffer(bytes), t, 0, ec);
    if (ec) {
      ok = false;
      ++m_failures;
    } else {
      ++m_sent;
    }
  };
  if (!m_targets.empty()) {
    const std::string bytes = m_key ? v1::sign(v1::encode(p), *m_key) : v1::encode(p);
    for (const auto& t : m_targets) sendTo(t, bytes);
  }
  if (!m_osc.empty())
    for (const auto& msg : osc::positionMessages(p))
      for (const auto& t : m_osc) sendTo(t, msg);
  return ok;
}

nlohmann::json ReceiverCounters::toJson() const {
  nlohmann::json rej = nlohmann::json::object();
  for (std::size_t i = 1; i < v1::kRejectCount; ++i)
    rej[std::string(v1::toString(static_cast<v1::Reject>(i)))] = rejected[i];
  std::uint64_t total = 0;
  for (auto r : rejected) total += r;
  nlohmann::json rules = nlohmann::json::object();
  for (std::size_t i = 1; i < v1::kRuleCount; ++i)
    rules[std::string(v1::toString(static_cast<v1::Rule>(i)))] = implausibleByRule[i];
  return {{"received", received},         {"accepted", accepted},
          {"rejected", total},            {"rejected_by_reason", rej},
          {"stale", stale},               {"duplicates", duplicates},
          {"lost_by_seq_gap", lostBySeqGap}, {"session_changes", sessionChanges},
          {"implausible_by_rule", rules},  {"jumps_followed", jumpsFollowed},
          {"handler_errors", handlerErrors}};
}

namespace {
double steadyNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

Receiver::Receiver(asio::io_context& io, const udp::endpoint& bindTo, Handler handler, const std::string& multicastInterface,
                   const v1::GateConfig& gate)
    : m_socket(io), m_handler(std::move(handler)), m_gate(gate), m_now(&steadyNow) {
  if (const auto problems = v1::validate(gate); !problems.empty()) throw duet::Error("receiver: " + problems.front());
  boost::system::error_code ec;
  const bool group = bindTo.address().is_multicast();
  if (group && !bindTo.address().is_v4())
    throw duet::Error("cannot listen on " + bindTo.address().to_string() + ": only IPv4 multicast groups are supported");
  m_socket.open(bindTo.protocol(), ec);
  if (!ec && group) m_socket.set_option(asio::socket_base::reuse_address(true), ec);
  // A group member binds the port on every address (the group's datagrams are addressed to it).
  if (!ec) m_socket.bind(group ? udp::endpoint(asio::ip::address_v4::any(), bindTo.port()) : bindTo, ec);
  if (!ec && group)
    m_socket.set_option(asio::ip::multicast::join_group(bindTo.address().to_v4(), interfaceAddress(multicastInterface)), ec);
  if (!ec) m_socket.non_blocking(true, ec);
  if (!ec) {
    // Room for bursts (a flood, a stall of this thread): ask for 4 MiB; the kernel may cap it.
    boost::system::error_code ignored;
    m_socket.set_option(asio::socket_base::receive_buffer_size(4 << 20), ignored);
  }
  if (ec)
    throw duet::Error("cannot listen on " + bindTo.address().to_string() + ":" +
                      std::to_string(bindTo.port()) + (group ? " (multicast via " + multicastInterface + ")" : "") + ": " +
                      ec.message());
}

void Receiver::start() { receiveNext(); }

void Receiver::stop() {
  // On the socket's own thread: closing it from another one while a handler runs on it (a
  // flood keeps one running nearly always) races with Asio's reactor (a SIGINT under a flood
  // crashed, rarely). If the io_context is stopped first, the destructor closes it.
  asio::post(m_socket.get_executor(), [this] {
    boost::system::error_code ec;
    m_socket.close(ec);
  });
}

void Receiver::receiveNext() {
  m_socket.async_receive_from(asio::buffer(m_buffer), m_from,
                              [this](const boost::system::error_code& ec, std::size_t n) {
                                if (ec == asio::error::operation_aborted) return;
                                if (!ec) handleSafely(m_buffer.data(), n);
                                // Then whatever else is queued, without a round trip through the
                                // io_context per datagram (a flood is drained at full speed);
                                // bounded, so stop() and other handlers still get their turn.
                                drainQueued();
                                if (m_socket.is_open()) receiveNext();
                              });
}

void Receiver::drainQueued() {
#ifdef __linux__
  // Many datagrams per system call (recvmmsg): under a flood the calls, not the packets, cost.
  constexpr unsigned kBatch = 32;
  constexpr std::size_t kSlot = 2048;  // > kMaxMessageSize: what is cut to this is oversized anyway
  if (m_batch.empty()) m_batch.resize(kBatch * kSlot);
  std::array<mmsghdr, kBatch> msgs{};
  std::array<iovec, kBatch> iov{};
  for (int round = 0; round < 8 && m_socket.is_open(); ++round) {
    for (unsigned i = 0; i < kBatch; ++i) {
      iov[i] = iovec{m_batch.data() + i * kSlot, kSlot};
      msgs[i] = mmsghdr{};
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    const int got = ::recvmmsg(m_socket.native_handle(), msgs.data(), kBatch, MSG_DONTWAIT, nullptr);
    if (got <= 0) return;  // would block: the queue is empty
    for (int i = 0; i < got; ++i) {
      const bool cut = msgs[i].msg_hdr.msg_flags & MSG_TRUNC;
      handleSafely(m_batch.data() + std::size_t(i) * kSlot, cut ? kSlot + 1 : msgs[i].msg_len);
    }
    if (got < static_cast<int>(kBatch)) return;
  }
#else
  boost::system::error_code rec;
  for (int i = 0; i < 256 && m_socket.is_open(); ++i) {
    const std::size_t got = m_socket.receive_from(asio::buffer(m_buffer), m_from, 0, rec);
    if (rec) break;  // would_block: the queue is empty
    handleSafely(m_buffer.data(), got);
  }
#endif
}

void Receiver::handleSafely(const char* data, std::size_t size) noexcept {
  // Whatever a datagram or the handler throws (out of memory, a bug), receiving goes on.
  try {
    handleDatagram(data, size);
  } catch (const std::exception& e) {
    const auto count = ++m_errors;
    try {
      if (count <= 5 || count % 10000 == 0)
        duet::log::error("receiver: error #" + std::to_string(count) + " handling a packet: " + e.what());
    } catch (...) {
    }
  } catch (...) {
    ++m_errors;
  }
}

void Receiver::handleDatagram(const char* data, std::size_t size) {
  ++m_received;
  // Datagrams larger than the buffer arrive truncated; size == buffer size means oversized anyway.
  std::string body;
  if (m_key && size <= v1::kMaxMessageSize) {
    const auto verdict = v1::verify(std::string_view(data, size), *m_key, &body);
    if (verdict != v1::AuthVerdict::kOk) {
      const auto count = ++m_rejected[static_cast<std::size_t>(v1::Reject::kUnauthenticated)];
      if (count <= 5 || count % 10000 == 0)
        duet::log::warn("rejected packet #" + std::to_string(count) + " (unauthenticated): " +
                        (verdict == v1::AuthVerdict::kMissing ? "no auth tag" : "the auth tag does not verify"));
      return;
    }
  }
  const v1::DecodeResult r = v1::decode(m_key && !body.empty() ? std::string_view(body) : std::string_view(data, size));
  if (!r.ok()) {
    const auto count = ++m_rejected[static_cast<std::size_t>(r.reject)];
    // Rate-limited: the first 5 of each reason, then every 10000th (a flood must not flood the log).
    if (count <= 5 || count % 10000 == 0)
      duet::log::warn("rejected packet #" + std::to_string(count) + " (" +
                      std::string(v1::toString(r.reject)) + "): " + r.message);
    return;
  }
  const double arrival = m_now();
  const auto j = m_gate.observe(r.position, arrival);
  switch (j.verdict) {
    case v1::Gate::Verdict::kStale: ++m_stale; return;
    case v1::Gate::Verdict::kDuplicate: ++m_duplicates; return;
    case v1::Gate::Verdict::kImplausible: {
      const auto count = ++m_rejected[static_cast<std::size_t>(v1::Reject::kImplausible)];
      ++m_implausible[static_cast<std::size_t>(j.rule)];
      if (count <= 5 || count % 10000 == 0) {
        char what[160];
        std::snprintf(what, sizeof what, "seq %llu, live_s %.6g, ref_s %.6g, tempo %.4g, %s",
                      static_cast<unsigned long long>(r.position.seq), r.position.liveS, r.position.refS,
                      r.position.tempoRatio, std::string(v1::toString(r.position.state)).c_str());
        duet::log::warn("rejected packet #" + std::to_string(count) + " (implausible: " +
                        std::string(v1::toString(j.rule)) + "): " + what + " contradicts the stream");
      }
      return;
    }
    case v1::Gate::Verdict::kAccept: break;
  }
  m_lost = m_gate.lost();
  m_sessions = m_gate.sessionChanges();
  m_jumps = m_gate.jumpsFollowed();
  if (j.jumpFollowed)
    duet::log::info("the tracker's stream moved (" + std::to_string(m_gate.config().confirmPackets) +
                    " packets agreed): following it");
  ++m_accepted;
  m_handler(r.position, Delivery{arrival, j.sessionChanged, j.jumpFollowed});
}

ReceiverCounters Receiver::counters() const {
  ReceiverCounters c;
  c.received = m_received;
  c.accepted = m_accepted;
  for (std::size_t i = 0; i < v1::kRejectCount; ++i) c.rejected[i] = m_rejected[i];
  c.stale = m_stale;
  c.duplicates = m_duplicates;
  c.lostBySeqGap = m_lost;
  c.sessionChanges = m_sessions;
  c.jumpsFollowed = m_jumps;
  c.handlerErrors = m_errors;
  for (std::size_t i = 0; i < v1::kRuleCount; ++i) c.implausibleByRule[i] = m_implausible[i];
  return c;
}

}  // namespace protocol::udp
