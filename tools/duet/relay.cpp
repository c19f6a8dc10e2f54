#include "duet/relay.hpp"

#include <poll.h>

#include <algorithm>
#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <fstream>
#include <map>

#include "common/cli.hpp"
#include "common/error.hpp"
#include "protocol/udp/udp.hpp"

namespace duet::tools {

FaultPlan::FaultPlan(const FaultConfig& cfg) : m_cfg(cfg), m_rng(cfg.seed) {}

std::vector<double> FaultPlan::fate(double t) {
  if (!m_haveFirst) {
    m_haveFirst = true;
    m_first = t;
  }
  // Draw every random number every time, so one fault's setting does not reshuffle another's.
  const double uLoss = m_u(m_rng), uBurst = m_u(m_rng), uJitter = m_u(m_rng), uDup = m_u(m_rng),
               uJitter2 = m_u(m_rng);
  if (m_bad) {
    if (uBurst < 1.0 / std::max(1.0, m_cfg.burstLength)) m_bad = false;
  } else if (uBurst < m_cfg.burstStart) {
    m_bad = true;
  }
  const double since = t - m_first;
  const bool inGap = m_cfg.gapStart >= 0 && since >= m_cfg.gapStart && since < m_cfg.gapStart + m_cfg.gapSeconds;
  if (inGap || m_bad || uLoss < m_cfg.loss) {
    ++m_dropped;
    return {};
  }
  std::vector<double> out{t + m_cfg.delaySeconds + uJitter * m_cfg.jitterSeconds};
  if (uDup < m_cfg.duplicate) {
    ++m_duplicated;
    out.push_back(t + m_cfg.delaySeconds + uJitter2 * m_cfg.jitterSeconds);
  }
  return out;
}

RelayStats runRelay(const std::string& listen, const std::string& forward, const FaultConfig& cfg,
                    const std::string& portFile, const std::atomic<bool>& stop, double idleExitS) {
  namespace ip = boost::asio::ip;
  boost::asio::io_context io;
  auto [lh, lp] = cli::parseEndpoint(listen, "--listen");
  auto [fh, fp] = cli::parseEndpoint(forward, "--forward");
  const auto from = protocol::udp::resolve(io, lh, lp);
  const auto to = protocol::udp::resolve(io, fh, fp);
  ip::udp::socket in(io), out(io);
  boost::system::error_code ec;
  in.open(from.protocol(), ec);
  if (!ec) in.bind(from, ec);
  if (ec) throw Error("relay: cannot listen on " + listen + ": " + ec.message());
  out.open(to.protocol(), ec);
  if (ec) throw Error("relay: cannot open a socket to " + forward + ": " + ec.message());
  in.non_blocking(true);
  if (!portFile.empty()) std::ofstream(portFile) << in.local_endpoint().port() << "\n";

  using Clock = std::chrono::steady_clock;
  auto now = [] { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); };
  FaultPlan plan(cfg);
  RelayStats stats;
  std::multimap<double, std::string> pending;  // send time -> datagram
  std::array<char, 65536> buf{};
  double last = now();
  bool any = false;
  while (!stop) {
    pollfd p{in.native_handle(), POLLIN, 0};
    const int waitMs = pending.empty() ? 5 : std::clamp(static_cast<int>((pending.begin()->first - now()) * 1000), 0, 5);
    ::poll(&p, 1, waitMs);
    for (;;) {
      ip::udp::endpoint sender;
      const std::size_t n = in.receive_from(boost::asio::buffer(buf), sender, 0, ec);
      if (ec) break;
      ++stats.received;
      any = true;
      last = now();
      for (double at : plan.fate(last)) pending.emplace(at, std::string(buf.data(), n));
    }
    const double t = now();
    while (!pending.empty() && pending.begin()->first <= t) {
      out.send_to(boost::asio::buffer(pending.begin()->second), to, 0, ec);
      if (!ec) ++stats.forwarded;
      pending.erase(pending.begin());
    }
    if (idleExitS > 0 && any && pending.empty() && t - last > idleExitS) break;
  }
  stats.dropped = plan.dropped();
  stats.duplicated = plan.duplicated();
  return stats;
}

}  // namespace duet::tools
