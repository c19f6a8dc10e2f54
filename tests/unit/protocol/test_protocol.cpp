#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <thread>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "protocol/v1/codec.hpp"

using namespace protocol::v1;

namespace {
Position sample() {
  Position p;
  p.seq = 42;
  const char* id = "0123456789abcdef";
  std::copy(id, id + 16, p.session.begin());
  p.sentNs = 1765432100123456789LL;
  p.liveS = 12.34;
  p.rehearsalS = 11.5;
  p.refS = 10.25;
  p.refBeats = 20.5;
  p.tempoRatio = 1.05;
  p.tempoBpm = 126.0;
  p.state = TrackerState::kTracking;
  p.confidence = 0.9;
  return p;
}
std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}
}  // namespace

TEST(Protocol, EncodeDecodeRoundTrip) {
  const Position p = sample();
  const std::string bytes = encode(p);
  EXPECT_LE(bytes.size(), kMaxMessageSize);
  const auto d = decode(bytes);
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_EQ(d.position.seq, 42u);
  EXPECT_STREQ(d.position.session.data(), "0123456789abcdef");
  EXPECT_EQ(d.position.sentNs, p.sentNs);
  EXPECT_NEAR(d.position.liveS, 12.34, 1e-6);
  EXPECT_NEAR(d.position.refBeats, 20.5, 1e-6);
  EXPECT_NEAR(d.position.tempoRatio, 1.05, 1e-6);
  EXPECT_EQ(d.position.state, TrackerState::kTracking);
  EXPECT_EQ(encode(d.position), bytes);  // stable encoding
}

TEST(Protocol, UnknownFieldsAreIgnoredAndMinorVersionAccepted) {
  auto j = nlohmann::json::parse(encode(sample()));
  j["future_field"] = {1, 2, 3};
  j["v"] = "duet/1.3";
  const auto d = decode(j.dump());
  EXPECT_TRUE(d.ok()) << d.message;
}

TEST(Protocol, RejectionsNameTheProblem) {
  auto base = nlohmann::json::parse(encode(sample()));
  struct Case {
    std::function<void(nlohmann::json&)> mutate;
    Reject reason;
    const char* text;
  };
  const std::vector<Case> cases = {
      {[](auto& j) { j["v"] = "duet/2"; }, Reject::kBadVersion, "duet/2"},
      {[](auto& j) { j.erase("v"); }, Reject::kForeign, "\"v\""},
      {[](auto& j) { j["v"] = "osc/1"; }, Reject::kForeign, "osc/1"},
      {[](auto& j) { j["type"] = "hello"; }, Reject::kUnknownType, "hello"},
      {[](auto& j) { j.erase("ref_s"); }, Reject::kMissingField, "ref_s"},
      {[](auto& j) { j["seq"] = "7"; }, Reject::kBadType, "seq"},
      {[](auto& j) { j["seq"] = -1; }, Reject::kOutOfRange, "seq"},
      {[](auto& j) { j["confidence"] = 1.5; }, Reject::kOutOfRange, "confidence"},
      {[](auto& j) { j["tempo_ratio"] = -0.1; }, Reject::kOutOfRange, "tempo_ratio"},
      {[](auto& j) { j["state"] = "dancing"; }, Reject::kOutOfRange, "dancing"},
      {[](auto& j) { j["session"] = "XYZ"; }, Reject::kOutOfRange, "session"},
      {[](auto& j) { j["live_s"] = nullptr; }, Reject::kBadType, "live_s"},
  };
  for (const auto& c : cases) {
    auto j = base;
    c.mutate(j);
    const auto d = decode(j.dump());
    EXPECT_EQ(d.reject, c.reason) << j.dump() << " -> " << d.message;
    EXPECT_NE(d.message.find(c.text), std::string::npos) << d.message;
  }
  EXPECT_EQ(decode("not json at all").reject, Reject::kNotJson);
  EXPECT_EQ(decode("[1,2,3]").reject, Reject::kNotObject);
  EXPECT_EQ(decode(std::string(kMaxMessageSize + 1, ' ')).reject, Reject::kOversized);
  // JSON has no NaN: a sender writing one produces invalid JSON.
  EXPECT_EQ(decode(R"({"v":"duet/1","type":"position","live_s":NaN})").reject, Reject::kNotJson);
}

TEST(Protocol, EncodeRefusesInvalidPackets) {
  Position p = sample();
  p.confidence = std::nan("");
  EXPECT_THROW(encode(p), std::invalid_argument);
}

TEST(Protocol, DecoderSurvivesRandomBytes) {
  std::mt19937 rng(7);
  const std::string valid = encode(sample());
  int accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    std::string s;
    if (i % 2 == 0) {
      s.resize(rng() % 300);
      for (auto& c : s) c = static_cast<char>(rng());
    } else {
      s = valid;
      for (int k = 0; k < 3; ++k) s[rng() % s.size()] = static_cast<char>(rng());
    }
    const auto d = decode(s);
    if (d.ok()) {
      ++accepted;
      EXPECT_TRUE(validate(d.position).empty());  // anything accepted is valid
    } else {
      EXPECT_FALSE(d.message.empty());
    }
  }
  SUCCEED() << accepted << " mutated packets were still valid";
}

// Golden packets are kept forever: each file must decode (or be rejected) as its name says.
TEST(Protocol, GoldenPackets) {
  const std::filesystem::path dir = DUET_TEST_DATA "/protocol/v1";
  int count = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".json") continue;
    ++count;
    const std::string name = e.path().stem().string();
    const auto d = decode(readFile(e.path()));
    if (name.rfind("accept_", 0) == 0) {
      EXPECT_TRUE(d.ok()) << name << ": " << d.message;
    } else {
      const std::string reason = name.substr(name.find('_') + 1, name.rfind("__") - name.find('_') - 1);
      EXPECT_EQ(std::string(toString(d.reject)), reason) << name << ": " << d.message;
    }
  }
  EXPECT_GE(count, 10);
  // The canonical packet's bytes never change.
  EXPECT_EQ(encode(sample()), readFile(dir / "accept_canonical.json"));
  // The optional latency_s is written after the required fields, only when set, and read back.
  Position withLatency = sample();
  withLatency.latencyS = 0.0125;
  EXPECT_EQ(encode(withLatency), readFile(dir / "accept_latency.json"));
  EXPECT_DOUBLE_EQ(decode(readFile(dir / "accept_latency.json")).position.latencyS, 0.0125);
  EXPECT_DOUBLE_EQ(decode(readFile(dir / "accept_canonical.json")).position.latencyS, 0.0);
}

#include "protocol/osc.hpp"

TEST(Osc, MessagesAreOsc10Bytes) {
  // "/duet/confidence" (16 chars + NUL -> 20 bytes), ",f" (-> 4), 0.5f big-endian 3f000000.
  const auto m = protocol::osc::message("/duet/confidence", {{'f', 0.5f, {}}});
  ASSERT_EQ(m.size(), 28u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(m.data())), "/duet/confidence");
  EXPECT_EQ(m[16], 0);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(&m[20])), ",f");
  EXPECT_EQ(m[24], 0x3f);
  EXPECT_EQ(m[25], 0x00);
  const auto s = protocol::osc::message("/duet/state", {{'s', 0, "lost"}});
  // "/duet/state" 11+1 -> 12, ",s" -> 4, "lost" 4+1 -> 8.
  ASSERT_EQ(s.size(), 24u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(&s[16])), "lost");
  Position p = sample();
  const auto all = protocol::osc::positionMessages(p);
  ASSERT_EQ(all.size(), 5u);
  for (const auto& msg : all) EXPECT_EQ(msg.size() % 4, 0u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(all[0].data())), "/duet/position");
}

#include "protocol/udp/udp.hpp"
#include "protocol/v1/auth.hpp"

TEST(Auth, SignedPacketsVerifyAndEveryTamperingIsCaught) {
  protocol::v1::Key key{std::vector<unsigned char>(32, 7)}, other{std::vector<unsigned char>(32, 8)};
  const std::string packet = encode(sample());
  const std::string signedPacket = protocol::v1::sign(packet, key);
  EXPECT_EQ(signedPacket.size(), packet.size() + 9 + 64 + 1);
  std::string body;
  EXPECT_EQ(protocol::v1::verify(signedPacket, key, &body), protocol::v1::AuthVerdict::kOk);
  EXPECT_EQ(body, packet);
  EXPECT_TRUE(decode(signedPacket).ok());  // a receiver without a key ignores the field
  EXPECT_EQ(protocol::v1::verify(packet, key, &body), protocol::v1::AuthVerdict::kMissing);
  EXPECT_EQ(protocol::v1::verify(signedPacket, other, &body), protocol::v1::AuthVerdict::kBad);
  std::string tampered = signedPacket;
  tampered[tampered.find("10.25")] = '9';  // the position moved
  EXPECT_EQ(protocol::v1::verify(tampered, key, &body), protocol::v1::AuthVerdict::kBad);
  std::string truncated = signedPacket.substr(0, signedPacket.size() - 3) + "\"}";
  EXPECT_EQ(protocol::v1::verify(truncated, key, &body), protocol::v1::AuthVerdict::kBad);
}

TEST(Auth, AReceiverWithAKeyIgnoresUnsignedPacketsAndCountsThem) {
  boost::asio::io_context io;
  std::vector<Position> got;
  protocol::udp::Receiver r(io, protocol::udp::resolve(io, "127.0.0.1", 0), [&](const Position& p, const protocol::udp::Delivery&) { got.push_back(p); });
  protocol::v1::Key key{std::vector<unsigned char>(20, 1)};
  r.setKey(key);
  Position p = sample();
  const std::string plain = encode(p);
  r.handleDatagram(plain.data(), plain.size());
  p.seq += 1;
  const std::string forged = protocol::v1::sign(encode(p), protocol::v1::Key{std::vector<unsigned char>(20, 2)});
  r.handleDatagram(forged.data(), forged.size());
  EXPECT_TRUE(got.empty());
  p.seq += 1;
  const std::string good = protocol::v1::sign(encode(p), key);
  r.handleDatagram(good.data(), good.size());
  r.handleDatagram(good.data(), good.size());  // a replay: a duplicate
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].seq, p.seq);
  const auto c = r.counters();
  EXPECT_EQ(c.rejected[static_cast<std::size_t>(protocol::v1::Reject::kUnauthenticated)], 2u);
  EXPECT_EQ(c.duplicates, 1u);
}

TEST(Protocol, TheInputLevelIsOptionalAndRangeChecked) {
  Position p = sample();
  EXPECT_EQ(encode(p).find("input_db"), std::string::npos);  // not sent: the bytes of duet/1.1
  EXPECT_TRUE(std::isnan(decode(encode(p)).position.inputDb));
  p.inputDb = -31.25;
  const auto d = decode(encode(p));
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_DOUBLE_EQ(d.position.inputDb, -31.25);
  std::string bad = encode(sample());
  bad.insert(bad.size() - 1, ",\"input_db\":400");
  EXPECT_EQ(decode(bad).reject, Reject::kOutOfRange);
  bad = encode(sample());
  bad.insert(bad.size() - 1, ",\"input_db\":\"loud\"");
  EXPECT_EQ(decode(bad).reject, Reject::kBadType);
}

#include "protocol/udp/cue.hpp"

namespace {
Cue sampleCue() {
  Cue c;
  c.seq = 3;
  const char* id = "89abcdef01234567";
  std::copy(id, id + 16, c.session.begin());
  c.sentNs = 1765432100123456789LL;
  c.refS = 62.4;
  c.bar = 57;
  return c;
}
}  // namespace

TEST(Cue, EncodesAsDocumentedAndRoundTrips) {
  const std::string bytes = encode(sampleCue());
  EXPECT_EQ(bytes, R"({"v":"duet/1.2","type":"cue","seq":3,"session":"89abcdef01234567","sent_ns":1765432100123456789,"ref_s":62.400000,"bar":57})");
  const auto d = decodeCue(bytes);
  ASSERT_TRUE(d.ok()) << d.message;
  EXPECT_EQ(d.cue.seq, 3u);
  EXPECT_DOUBLE_EQ(d.cue.refS, 62.4);
  EXPECT_EQ(d.cue.bar, 57);
  EXPECT_EQ(encode(d.cue), bytes);
  // A position decoder refuses a cue by its type, and a cue decoder a position.
  EXPECT_EQ(decode(bytes).reject, Reject::kUnknownType);
  EXPECT_EQ(decodeCue(encode(sample())).reject, Reject::kUnknownType);
}

TEST(Cue, RejectionsNameTheProblem) {
  const std::vector<std::pair<std::string, Reject>> bad = {
      {"nonsense", Reject::kNotJson},
      {R"({"v":"duet/2","type":"cue"})", Reject::kBadVersion},
      {R"({"v":"duet/1.2","type":"cue","session":"89abcdef01234567","sent_ns":1,"ref_s":1})", Reject::kMissingField},
      {R"({"v":"duet/1.2","type":"cue","seq":-1,"session":"89abcdef01234567","sent_ns":1,"ref_s":1})", Reject::kOutOfRange},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"89abcdef01234567","sent_ns":1})", Reject::kMissingField},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"89abcdef01234567","sent_ns":1,"ref_s":"62"})", Reject::kBadType},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"89abcdef01234567","sent_ns":1,"ref_s":-3})", Reject::kOutOfRange},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"89abcdef01234567","sent_ns":1,"ref_s":3,"bar":-2})", Reject::kOutOfRange},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"XYZ","sent_ns":1,"ref_s":3})", Reject::kOutOfRange},
      {R"({"v":"duet/1.2","type":"cue","seq":1,"session":"89ABCDEF01234567","sent_ns":1,"ref_s":3})", Reject::kOutOfRange},
  };
  for (const auto& [text, reason] : bad) {
    const auto d = decodeCue(text);
    EXPECT_EQ(d.reject, reason) << text << ": " << d.message;
    EXPECT_FALSE(d.message.empty());
  }
}

TEST(Cue, TheReceiverTakesEachCueOnceAndOnlySignedOnesWithAKey) {
  boost::asio::io_context io;
  std::vector<Cue> got;
  protocol::udp::CueReceiver r(io, protocol::udp::resolve(io, "127.0.0.1", 0), [&](const Cue& c) { got.push_back(c); });
  Cue c = sampleCue();
  const std::string first = encode(c);
  r.handleDatagram(first.data(), first.size());
  r.handleDatagram(first.data(), first.size());  // the resent copy
  c.seq = 2;                                      // older than the last one taken: a replay
  const std::string old = encode(c);
  r.handleDatagram(old.data(), old.size());
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(r.counters()["duplicates"], 2);
  // With a key: unsigned and badly signed cues are refused, a signed one is taken.
  Key key{std::vector<unsigned char>(20, 7)};
  r.setKey(key);
  c.seq = 10;
  const std::string unsigned_ = encode(c);
  r.handleDatagram(unsigned_.data(), unsigned_.size());
  const std::string forged = sign(encode(c), Key{std::vector<unsigned char>(20, 8)});
  r.handleDatagram(forged.data(), forged.size());
  EXPECT_EQ(got.size(), 1u);
  const std::string good = sign(encode(c), key);
  r.handleDatagram(good.data(), good.size());
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[1].seq, 10u);
  EXPECT_EQ(r.counters()["rejected"]["unauthenticated"], 2);
  // Over a real socket, from the animator's sender.
  r.start();
  std::thread t([&] { io.run_for(std::chrono::milliseconds(500)); });
  protocol::udp::CueSender s(io, r.localEndpoint());
  s.setKey(key);
  EXPECT_TRUE(s.send(8.5, 5));
  t.join();
  ASSERT_EQ(got.size(), 3u);
  EXPECT_DOUBLE_EQ(got[2].refS, 8.5);
  EXPECT_EQ(got[2].bar, 5);
  EXPECT_EQ(r.counters()["duplicates"], 3);  // its second copy
}
