#include "protocol/udp/cue.hpp"

#include <boost/asio/post.hpp>
#include <chrono>
#include <cstring>
#include <thread>

#include "common/error.hpp"
#include "common/log.hpp"

namespace protocol::udp {
namespace asio = boost::asio;
using udp = asio::ip::udp;

CueSender::CueSender(asio::io_context& io, const udp::endpoint& to)
    : m_socket(io), m_to(to), m_session(v1::makeSessionId()) {
  boost::system::error_code ec;
  m_socket.open(to.protocol(), ec);
  if (ec) throw duet::Error("cannot open a socket for cues to " + to.address().to_string() + ": " + ec.message());
}

bool CueSender::send(double refS, int bar) {
  v1::Cue c;
  c.seq = ++m_seq;
  c.session = m_session;
  c.sentNs = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  c.refS = refS;
  c.bar = bar;
  const std::string bytes = m_key ? v1::sign(v1::encode(c), *m_key) : v1::encode(c);
  bool ok = false;
  for (int copy = 0; copy < 2; ++copy) {
    if (copy) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    boost::system::error_code ec;
    m_socket.send_to(asio::buffer(bytes), m_to, 0, ec);
    if (ec) ++m_failures;
    else ok = true;
  }
  if (ok) ++m_sent;
  return ok;
}

CueReceiver::CueReceiver(asio::io_context& io, const udp::endpoint& bindTo, Handler handler)
    : m_socket(io), m_handler(std::move(handler)) {
  boost::system::error_code ec;
  m_socket.open(bindTo.protocol(), ec);
  if (!ec) m_socket.bind(bindTo, ec);
  if (ec) throw duet::Error("--control " + bindTo.address().to_string() + ":" + std::to_string(bindTo.port()) +
                            ": cannot listen: " + ec.message());
}

void CueReceiver::start() { receiveNext(); }

void CueReceiver::stop() {
  asio::post(m_socket.get_executor(), [this] {  // on the socket's thread (see Receiver::stop)
    boost::system::error_code ec;
    m_socket.close(ec);
  });
}

void CueReceiver::receiveNext() {
  m_socket.async_receive_from(asio::buffer(m_buffer), m_from, [this](boost::system::error_code ec, std::size_t n) {
    if (ec == asio::error::operation_aborted || !m_socket.is_open()) return;
    if (!ec) handleDatagram(m_buffer.data(), n);
    receiveNext();
  });
}

void CueReceiver::handleDatagram(const char* data, std::size_t size) {
  m_received.fetch_add(1, std::memory_order_relaxed);
  auto refuse = [&](v1::Reject r, const std::string& why) {
    m_rejected[static_cast<std::size_t>(r)].fetch_add(1, std::memory_order_relaxed);
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    if (m_lastWarn < 0 || now - m_lastWarn >= 1.0) {
      m_lastWarn = now;
      duet::log::warn("control: a cue was refused: " + why);
    }
  };
  std::string body;
  std::string_view text(data, size);
  if (m_key) {
    const auto verdict = v1::verify(text, *m_key, &body);
    if (verdict != v1::AuthVerdict::kOk)
      return refuse(v1::Reject::kUnauthenticated, verdict == v1::AuthVerdict::kMissing ? "not signed (a key is set)" : "bad signature");
    text = body;
  }
  const auto d = v1::decodeCue(text);
  if (!d.ok()) return refuse(d.reject, d.message);
  const bool sameSession = m_any && std::memcmp(d.cue.session.data(), m_session.data(), m_session.size()) == 0;
  if (sameSession && d.cue.seq <= m_lastSeq) {
    m_duplicates.fetch_add(1, std::memory_order_relaxed);  // the resent copy, or a replay
    return;
  }
  m_any = true;
  m_session = d.cue.session;
  m_lastSeq = d.cue.seq;
  m_accepted.fetch_add(1, std::memory_order_relaxed);
  m_handler(d.cue);
}

nlohmann::json CueReceiver::counters() const {
  nlohmann::json rej = nlohmann::json::object();
  for (std::size_t i = 1; i < v1::kRejectCount; ++i)
    if (const auto n = m_rejected[i].load(); n > 0) rej[std::string(v1::toString(static_cast<v1::Reject>(i)))] = n;
  return {{"received", m_received.load()}, {"accepted", m_accepted.load()}, {"duplicates", m_duplicates.load()},
          {"rejected", rej}};
}

}  // namespace protocol::udp
