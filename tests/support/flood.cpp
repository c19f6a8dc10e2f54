// duet_flood: hostile traffic for the process-level tests. Sends datagrams at a fixed rate to a
// running animator, cycling through what a stranger or a broken device might send: random
// bytes, foreign JSON, another protocol version, oversized, truncated and non-finite packets,
// and replays of real packets (captured on --capture, sent again a second later: old sequence
// numbers of the current session), and, while the real stream is live (a real packet was
// captured within the last 0.1 s), well-formed, in-range packets of a stranger's session at the
// real stream's live time but elsewhere in the piece, from 2 s to 8 s into it, 5 a second (single packets between real
// ones: what the gate promises to stop without a key; a steady stream of them is stopped only
// by --key, protocol/README.md): the forgery that would take the violin elsewhere if the
// receiver followed it. Prints one JSON line of what it
// sent, by kind.
// Usage: duet_flood --to HOST:PORT --rate N --seconds S [--capture-port-file FILE] [--ready-file FILE]
// (--ready-file is written once the first 100 000 datagrams are out: the flood is on.)
#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <thread>

namespace asio = boost::asio;
using asio::ip::udp;

int main(int argc, char** argv) {
  std::string to, captureFile, readyFile;
  double rate = 100000, seconds = 10;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--to") to = v;
    else if (k == "--rate") rate = std::stod(v);
    else if (k == "--seconds") seconds = std::stod(v);
    else if (k == "--capture-port-file") captureFile = v;
    else if (k == "--ready-file") readyFile = v;
    else {
      std::cerr << "duet_flood: unknown option " << k << "\n";
      return 2;
    }
  }
  const auto colon = to.rfind(':');
  if (colon == std::string::npos) {
    std::cerr << "duet_flood: --to HOST:PORT required\n";
    return 2;
  }
  asio::io_context io;
  const udp::endpoint target(asio::ip::make_address(to.substr(0, colon)),
                             static_cast<unsigned short>(std::stoi(to.substr(colon + 1))));
  udp::socket out(io, udp::endpoint(udp::v4(), 0));
  out.non_blocking(true);
  udp::socket capture(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  capture.non_blocking(true);
  if (!captureFile.empty()) std::ofstream(captureFile) << capture.local_endpoint().port() << "\n";

  const std::string valid =
      R"({"v":"duet/1","type":"position","seq":7,"session":"0123456789abcdef","sent_ns":1,"live_s":1.0,)"
      R"("rehearsal_s":1.0,"ref_s":1.0,"ref_beats":2.0,"tempo_ratio":1.0,"tempo_bpm":120,"state":"tracking","confidence":0.9})";
  const std::array<std::string, 6> fixed = {
      R"({"v":"osc/1","address":"/duet/position"})",
      R"({"v":"duet/2","type":"position","seq":1})",
      "{\"v\":\"duet/1\",\"type\":\"position\",\"pad\":\"" + std::string(1400, 'x') + "\"}",
      valid.substr(0, valid.size() / 2),
      R"({"v":"duet/1","type":"position","seq":8,"session":"0123456789abcdef","sent_ns":1,"live_s":1e999,)"
      R"("rehearsal_s":1.0,"ref_s":1.0,"ref_beats":2.0,"tempo_ratio":1.0,"tempo_bpm":120,"state":"tracking","confidence":0.9})",
      R"({"v":"duet/1","type":"position","seq":9,"session":"0123456789abcdef","sent_ns":1,"live_s":1.0,)"
      R"("rehearsal_s":1.0,"ref_s":-5,"ref_beats":2.0,"tempo_ratio":1.0,"tempo_bpm":120,"state":"tracking","confidence":0.9})"};
  const char* kinds[] = {"random", "foreign", "other_version", "oversized", "truncated", "infinite", "out_of_range", "replay",
                         "stranger"};
  std::array<std::uint64_t, 9> sent{};
  // The real stream as last captured: its live time and when it came.
  double realLive = -1, realAt = -1e9, firstReal = -1;
  std::uint64_t strangerSeq = 0;
  auto stranger = [&](double t) {
    const double live = realLive + (t - realAt);
    char json[512];
    std::snprintf(json, sizeof json,
                  R"({"v":"duet/1","type":"position","seq":%llu,"session":"feedfacefeedface","sent_ns":1,"live_s":%.4f,)"
                  R"("rehearsal_s":30.0,"ref_s":30.0,"ref_beats":60.0,"tempo_ratio":1.0,"tempo_bpm":120,"state":"tracking","confidence":0.99})",
                  static_cast<unsigned long long>(++strangerSeq), live);
    return std::string(json);
  };
  std::uint64_t failed = 0;
  std::mt19937 rng(1);
  std::array<char, 256> random{};
  std::deque<std::pair<double, std::string>> captured;  // (capture time, datagram)
  std::array<char, 2048> buf{};

  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  std::uint64_t total = 0;
  for (double t = elapsed(); t < seconds; t = elapsed()) {
    // Real packets seen on the capture port, kept for a second, then replayed.
    boost::system::error_code ec;
    udp::endpoint from;
    for (std::size_t n; (n = capture.receive_from(asio::buffer(buf), from, 0, ec)), !ec;) {
      captured.emplace_back(t, std::string(buf.data(), n));
      const auto& d = captured.back().second;
      const auto at = d.find("\"live_s\":");
      if (at != std::string::npos) {
        realLive = std::strtod(d.c_str() + at + 9, nullptr);
        realAt = t;
        if (firstReal < 0) firstReal = t;
      }
    }
    while (!captured.empty() && captured.front().first < t - 1.0) {
      out.send_to(asio::buffer(captured.front().second), target, 0, ec);
      ++sent[7];
      captured.pop_front();
    }
    const auto due = static_cast<std::uint64_t>(t * rate);
    for (; total < due; ++total) {
      const std::size_t kind = total % 7;
      const auto strangerDue = static_cast<std::uint64_t>(t * 5);
      // 5 a second, from 2 s to 8 s after the first real packet: inside the music, never near
      // its end (a stream that has ended is followed by the next session, by design).
      if (strangerDue > strangerSeq && t - realAt < 0.1 && firstReal >= 0 && t > firstReal + 2 && t < firstReal + 8) {
        const std::string forged = stranger(t);
        out.send_to(asio::buffer(forged), target, 0, ec);
        if (ec) ++failed;
        else ++sent[8];
        continue;
      }
      if (kind == 0) {
        const std::size_t len = 1 + rng() % random.size();
        for (std::size_t i = 0; i < len; ++i) random[i] = static_cast<char>(rng());
        out.send_to(asio::buffer(random.data(), len), target, 0, ec);
      } else {
        out.send_to(asio::buffer(fixed[kind - 1]), target, 0, ec);
      }
      if (ec) ++failed;  // the socket buffer is full: the kernel drops, as a network would
      else ++sent[kind];
    }
    if (!readyFile.empty() && total >= 100000) {
      std::ofstream(readyFile) << total << "\n";
      readyFile.clear();
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  std::cout << "{";
  std::uint64_t all = 0;
  for (std::size_t k = 0; k < sent.size(); ++k) {
    std::cout << "\"" << kinds[k] << "\":" << sent[k] << ",";
    all += sent[k];
  }
  std::cout << "\"sent\":" << all << ",\"send_failed\":" << failed << ",\"seconds\":" << elapsed()
            << ",\"rate\":" << all / elapsed() << "}\n";
  return 0;
}
