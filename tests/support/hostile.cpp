// duet_hostile: a protocol-aware hostile relay for the process-level tests. It sits between a
// real tracker and an animator, forwards the tracker's packets through a fault plan (loss,
// duplicates, jitter that reorders), and injects forged packets that decode and are in range:
// copies of the newest real packet with the next seq, changed field by field (in-range extremes,
// values that contradict the stream, the session id with other sequence numbers, replays).
// Each forged packet leaves as soon as the real packet it copies arrives, so it reaches the
// animator before the real one with that seq.
//
// Usage: duet_hostile --forward HOST:PORT [--listen HOST:PORT] [--port-file FILE]
//          [--attack NAME|all] [--every S] [--start S] [--count N] [--last NAME]
//          [--loss P] [--duplicate P] [--jitter S] [--seed N] [--idle-exit S] [--list]
//   --attack all cycles through every attack, one every --every seconds (default 0.25) from
//   --start seconds (default 2) after the first real packet, --count of them at most;
//   --last NAME sends one forged packet of that kind once the tracker has been silent 0.3 s
//   (the last packet the animator ever gets). Prints one JSON line: what it forwarded and forged.
#include <poll.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstring>
#include <deque>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "attacks.hpp"
#include "duet/relay.hpp"
#include "protocol/udp/udp.hpp"
#include "protocol/v1/codec.hpp"

namespace {
using duet::test::Attack;
using protocol::v1::Position;

struct Options {
  std::string listen = "127.0.0.1:0", forward, portFile, attack, last;
  double every = 0.25, start = 2.0, idleExit = 1.0;
  long count = -1;
  duet::tools::FaultConfig faults;
};
}  // namespace

int main(int argc, char** argv) {
  Options o;
  const auto all = duet::test::attacks();
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--list") {
      for (const auto& a : all) std::cout << a.name << "\n";
      return 0;
    }
    if (i + 1 >= argc) {
      std::cerr << "duet_hostile: " << k << " needs a value\n";
      return 2;
    }
    const std::string v = argv[++i];
    if (k == "--listen") o.listen = v;
    else if (k == "--forward") o.forward = v;
    else if (k == "--port-file") o.portFile = v;
    else if (k == "--attack") o.attack = v;
    else if (k == "--last") o.last = v;
    else if (k == "--every") o.every = std::stod(v);
    else if (k == "--start") o.start = std::stod(v);
    else if (k == "--count") o.count = std::stol(v);
    else if (k == "--idle-exit") o.idleExit = std::stod(v);
    else if (k == "--loss") o.faults.loss = std::stod(v);
    else if (k == "--duplicate") o.faults.duplicate = std::stod(v);
    else if (k == "--jitter") o.faults.jitterSeconds = std::stod(v);
    else if (k == "--seed") o.faults.seed = std::stoull(v);
    else {
      std::cerr << "duet_hostile: unknown option " << k << "\n";
      return 2;
    }
  }
  auto find = [&](const std::string& name) -> const Attack* {
    for (const auto& a : all)
      if (name == a.name) return &a;
    std::cerr << "duet_hostile: no attack '" << name << "' (--list shows them)\n";
    std::exit(2);
  };
  std::vector<const Attack*> plan;
  if (o.attack == "all") for (const auto& a : all) plan.push_back(&a);
  else if (!o.attack.empty()) plan.push_back(find(o.attack));
  const Attack* last = o.last.empty() ? nullptr : find(o.last);
  if (o.forward.empty()) {
    std::cerr << "duet_hostile: --forward HOST:PORT required\n";
    return 2;
  }

  namespace ip = boost::asio::ip;
  boost::asio::io_context io;
  const auto lc = o.listen.rfind(':'), fc = o.forward.rfind(':');
  const ip::udp::endpoint from(ip::make_address(o.listen.substr(0, lc)), static_cast<unsigned short>(std::stoi(o.listen.substr(lc + 1))));
  const ip::udp::endpoint to(ip::make_address(o.forward.substr(0, fc)), static_cast<unsigned short>(std::stoi(o.forward.substr(fc + 1))));
  ip::udp::socket in(io, from), out(io, ip::udp::endpoint(ip::udp::v4(), 0));
  in.non_blocking(true);
  if (!o.portFile.empty()) std::ofstream(o.portFile) << in.local_endpoint().port() << "\n";

  using Clock = std::chrono::steady_clock;
  auto now = [] { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); };
  duet::tools::FaultPlan faults(o.faults);
  std::multimap<double, std::string> pending;           // send time -> datagram
  std::deque<std::pair<double, std::string>> history;   // real datagrams of the last second, for replays
  std::map<std::string, std::uint64_t> forged;
  std::uint64_t received = 0, forwarded = 0, undecodable = 0, forgedTotal = 0;
  std::array<char, 65536> buf{};
  double first = -1, lastReal = 0, nextAttack = 0;
  std::size_t cursor = 0;
  bool lastSent = false;
  auto send = [&](const std::string& d) {
    boost::system::error_code ec;
    out.send_to(boost::asio::buffer(d), to, 0, ec);
    return !ec;
  };
  for (;;) {
    pollfd p{in.native_handle(), POLLIN, 0};
    const int waitMs = pending.empty() ? 5 : std::clamp(static_cast<int>((pending.begin()->first - now()) * 1000), 0, 5);
    ::poll(&p, 1, waitMs);
    for (;;) {
      boost::system::error_code ec;
      ip::udp::endpoint sender;
      const std::size_t n = in.receive_from(boost::asio::buffer(buf), sender, 0, ec);
      if (ec) break;
      const double t = now();
      ++received;
      lastReal = t;
      if (first < 0) {
        first = t;
        nextAttack = first + o.start;
      }
      const std::string datagram(buf.data(), n);
      history.emplace_back(t, datagram);
      while (!history.empty() && history.front().first < t - 1.0) history.pop_front();
      // The forgery first: it leaves now, the real packet after its fault plan's delay.
      const auto d = protocol::v1::decode(datagram);
      if (!d.ok()) ++undecodable;
      if (d.ok() && !plan.empty() && t >= nextAttack && (o.count < 0 || forgedTotal < static_cast<std::uint64_t>(o.count))) {
        const Attack* a = plan[cursor++ % plan.size()];
        std::string f;
        if (a->forge) {
          Position x = d.position;
          ++x.seq;
          a->forge(x);
          f = protocol::v1::encode(x);
        } else {
          f = history.front().second;
        }
        if (send(f)) {
          ++forged[a->name];
          ++forgedTotal;
        }
        nextAttack += o.every;
      }
      for (double at : faults.fate(t)) pending.emplace(at + 0.0005, datagram);
    }
    const double t = now();
    while (!pending.empty() && pending.begin()->first <= t) {
      if (send(pending.begin()->second)) ++forwarded;
      pending.erase(pending.begin());
    }
    if (last && !lastSent && first >= 0 && pending.empty() && t - lastReal > 0.3) {
      // The tracker went quiet: one forged packet is the last the animator ever receives.
      const auto d = protocol::v1::decode(history.empty() ? std::string() : history.back().second);
      if (d.ok() && last->forge) {
        Position x = d.position;
        ++x.seq;
        last->forge(x);
        if (send(protocol::v1::encode(x))) {
          ++forged[std::string("last_") + last->name];
          ++forgedTotal;
        }
      }
      lastSent = true;
    }
    if (first >= 0 && pending.empty() && t - lastReal > o.idleExit) break;
  }
  nlohmann::json j = {{"received", received}, {"forwarded", forwarded}, {"dropped", faults.dropped()},
                      {"duplicated", faults.duplicated()}, {"undecodable", undecodable},
                      {"forged_total", forgedTotal}, {"forged", forged}};
  std::cout << j.dump() << std::endl;
  return 0;
}
