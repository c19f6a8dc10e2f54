// animator_io: the live show as a library. A Session on a small generated bundle, fed real UDP
// packets on 127.0.0.1, playing with Debian's FluidR3 soundfont on a paced thread (no device).
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <boost/asio/io_context.hpp>
#include <cmath>
#include <fstream>
#include <thread>

#include "animator/io/session.hpp"
#include "animator/io/session_file.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/error.hpp"
#include "midi_builder.hpp"
#include "packets.hpp"
#include "protocol/udp/udp.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using animator::io::Session;
using animator::io::SessionOptions;

namespace {
// A two-part piece: piano on track 1, violin (a note every half second, 4 s) on track 2.
fs::path makeBundle(const fs::path& dir) {
  using duet::test::TrackBuilder;
  fs::create_directories(dir);
  TrackBuilder meta, piano, violin;
  meta.tempo(0, 500000).timeSig(0, 4, 2);
  piano.name("Piano").program(0, 0, 0);
  violin.name("Violin").program(0, 1, 40);
  for (int i = 0; i < 8; ++i) {
    piano.on(0, 0, 48 + i, 80).off(480, 0, 48 + i);
    violin.on(0, 1, 67 + (i % 5), 90).off(480, 1, 67 + (i % 5));
  }
  meta.end();
  piano.end();
  violin.end();
  const auto smf = duet::test::buildSmf(1, 480, {meta, piano, violin});
  std::ofstream(dir / "reference.mid", std::ios::binary).write(reinterpret_cast<const char*>(smf.data()),
                                                                static_cast<std::streamsize>(smf.size()));
  duet::bundle::Manifest m;
  m.title = "session test";
  m.roles.pianoTracks = {1};
  m.roles.violinTrack = 2;
  m.referenceSeconds = m.rehearsalSeconds = 4.0;
  duet::bundle::Bundle::writeManifest(dir, m);
  duet::bundle::Bundle::writeAlignment(dir / m.alignment, {{0.0, 0.0}, {4.0, 4.0}});
  return dir;
}

SessionOptions options(const fs::path& bundle) {
  SessionOptions o;
  o.bundle = bundle;
  o.listen = "127.0.0.1:0";
  o.config.soundfont = "fluid";
  o.idleExitSeconds = 0.3;
  return o;
}

// Packets of a pianist at the reference's tempo, every 20 ms for `seconds`, paced in real time.
void play(unsigned short port, double seconds) {
  boost::asio::io_context io;
  protocol::udp::Sender sender(io, {protocol::udp::resolve(io, "127.0.0.1", port)});
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k * 0.02 < seconds; ++k) {
    sender.send(duet::test::packet(static_cast<std::uint64_t>(k), k * 0.02, k * 0.02, 1.0));
    std::this_thread::sleep_until(t0 + std::chrono::milliseconds(20 * (k + 1)));
  }
}

double rms(const std::vector<float>& x) {
  double s = 0;
  for (float v : x) s += double(v) * v;
  return x.empty() ? 0 : std::sqrt(s / double(x.size()));
}
}  // namespace

TEST(Session, PlaysTheViolinAtThePacketsPlaceIntoItsFilesAndReportsIt) {
  duet::test::TempDir tmp("duet-session");
  auto o = options(makeBundle(tmp.path / "bundle"));
  o.audioOut = tmp.path / "violin.wav";
  o.notes = tmp.path / "notes.csv";
  Session s(o);
  ASSERT_GT(s.port(), 0);
  s.start();
  std::thread pianist([&] { play(s.port(), 2.0); });
  std::vector<Session::Status> seen;
  s.run([] { return false; }, [&](const Session::Status& st) { seen.push_back(st); }, 0.1);  // returns on idle
  pianist.join();
  s.stop(0.2);
  EXPECT_TRUE(s.ok());
  const auto c = s.counters();
  EXPECT_EQ(c.at("accepted").get<int>(), 100) << c.dump();
  EXPECT_GE(c.at("notes_started").get<int>(), 3) << c.dump();  // notes at 0, 0.5, 1.0, 1.5 s
  EXPECT_LE(c.at("notes_started").get<int>(), 5) << c.dump();
  EXPECT_GT(c.at("audio_out_s").get<double>(), 2.0);
  EXPECT_EQ(c.at("notes_logged"), c.at("notes_started"));
  EXPECT_TRUE(c.at("faults").empty());
  // The status saw the packets arrive and the violin move through the bars.
  ASSERT_GE(seen.size(), 10u);
  EXPECT_GT(seen.back().accepted, seen.front().accepted);
  EXPECT_GE(seen.back().bar, 1);
  EXPECT_GT(seen.back().refS, 1.0);
  EXPECT_GE(seen.back().notes, 3u);
  // The file: the violin sounds after the first note, on the live timeline.
  const auto violin = duet::audio::readMono(*o.audioOut, s.sampleRate());
  const std::size_t sr = static_cast<std::size_t>(s.sampleRate());
  ASSERT_GT(violin.size(), 2 * sr);
  EXPECT_GT(rms({violin.begin() + sr / 10, violin.begin() + 2 * sr}), 1e-3);
}

TEST(Session, BadOptionsAreErrorsNamingTheProblemBeforeAnythingRuns) {
  duet::test::TempDir tmp("duet-session-bad");
  const auto bundle = makeBundle(tmp.path / "bundle");
  auto o = options(bundle);
  o.record = tmp.path / "duet.wav";
  try {
    Session s(o);
    FAIL() << "--record without --record-piano was accepted";
  } catch (const duet::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--record needs --record-piano"), std::string::npos) << e.what();
  }
  o = options(tmp.path / "nope");
  EXPECT_THROW({ Session s(o); }, duet::Error);
  o = options(bundle);
  o.listen = "0.0.0.0:0";
  try {
    Session s(o);
    FAIL() << "a listen address beyond loopback was accepted without allowNetwork";
  } catch (const duet::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--allow-network"), std::string::npos) << e.what();
  }
  o = options(bundle);
  o.vmcFps = 1000;
  EXPECT_THROW({ Session s(o); }, duet::UsageError);
  o = options(bundle);
  o.config.soundfont = "/nope.sf2";
  EXPECT_THROW({ Session s(o); }, duet::Error);
}

TEST(Session, AFullDiskLosesTheRecordingNotTheShow) {
  duet::test::TempDir tmp("duet-session-full");
  auto o = options(makeBundle(tmp.path / "bundle"));
  o.audioOut = tmp.path / "violin.wav";
  o.notes = tmp.path / "notes.csv";
  Session s(o);
  // A file size limit, as a quota or a full disk would: the violin's file fails within 0.2 s.
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit small = saved;
  small.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  s.start();
  std::thread pianist([&] { play(s.port(), 1.2); });
  s.run([] { return false; });
  pianist.join();
  s.stop(0.1);
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto c = s.counters();
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(c.at("recording_failed").get<bool>()) << c.dump();
  EXPECT_NE(c.at("recording_errors")[0].get<std::string>().find("violin.wav"), std::string::npos) << c.dump();
  EXPECT_EQ(c.at("accepted").get<int>(), 60);  // the show went on
  EXPECT_GE(c.at("notes_started").get<int>(), 2);
  EXPECT_EQ(c.at("notes_logged"), c.at("notes_started"));  // and so did the other output
}

TEST(Session, StopWithoutAnyPacketEndsAtOnceAndTwiceIsHarmless) {
  duet::test::TempDir tmp("duet-session-idle");
  Session s(options(makeBundle(tmp.path / "bundle")));
  s.start();
  int calls = 0;
  s.run([&] { return ++calls > 5; });
  const auto t0 = std::chrono::steady_clock::now();
  s.stop(5.0);  // nothing started playing: no tail to wait for
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
  s.stop(5.0);
  EXPECT_TRUE(s.ok());
  EXPECT_EQ(s.counters().at("accepted").get<int>(), 0);
  EXPECT_EQ(s.counters().at("notes_started").get<int>(), 0);
}

TEST(Faults, AThrowingBodyIsListedAndTheCallerGoesOn) {
  animator::io::Faults f;
  f.guard("network", [] { throw std::runtime_error("socket closed"); });
  f.guard("audio", [] { throw 42; });
  f.guard("recorder", [] {});
  const auto list = f.list();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0], "network: socket closed");
  EXPECT_EQ(list[1], "audio: unknown exception");
}

TEST(SessionFile, ReadsTheSharedKeysAndItsSectionWithPathsFromTheFilesFolder) {
  duet::test::TempDir tmp("duet-session-file");
  const fs::path file = tmp.path / "concert.json";
  std::ofstream(file) << R"({"session": 1, "bundle": "b", "key": "/etc/duet.key",
    "tracker": {"anything": "is the tracker's to check"},
    "animator": {"listen": "127.0.0.1:9999", "audioOut": "out/violin.wav", "window": true,
                 "vmcFps": 30, "config": {"animator": {"synth": {"gain": 0.5}}}}})";
  SessionOptions o;
  animator::io::readSessionFile(file, o);
  EXPECT_EQ(o.bundle, tmp.path / "b");
  EXPECT_EQ(o.key, fs::path("/etc/duet.key"));
  EXPECT_EQ(o.listen, "127.0.0.1:9999");
  EXPECT_EQ(o.audioOut, tmp.path / "out/violin.wav");
  EXPECT_TRUE(o.window);
  EXPECT_EQ(o.vmcFps, 30);
  EXPECT_EQ(o.config.synth.gain, 0.5);
  // What it writes reads back to the same session.
  const fs::path again = tmp.path / "again.json";
  std::ofstream(again) << animator::io::sessionJson(o).dump(2);
  SessionOptions o2;
  animator::io::readSessionFile(again, o2);
  EXPECT_EQ(animator::io::sessionJson(o2), animator::io::sessionJson(o));
}

TEST(SessionFile, EveryProblemIsNamedByItsDottedPath) {
  duet::test::TempDir tmp("duet-session-file-bad");
  const fs::path file = tmp.path / "concert.json";
  std::ofstream(file) << R"({"session": 1, "bundel": "b",
    "animator": {"vmcFps": 500, "window": "yes", "audioOut": 3,
                 "config": {"animator": {"synth": {"gian": 1}}}}})";
  SessionOptions o;
  try {
    animator::io::readSessionFile(file, o);
    FAIL() << "a bad session file was accepted";
  } catch (const duet::Error& e) {
    const std::string w = e.what();
    for (const char* needle : {"bundel: unknown key", "animator.vmcFps = 500: must be in [1, 240]",
                               "animator.window: expected true or false", "animator.audioOut: expected a string",
                               "animator.config: animator.synth.gian: unknown key"})
      EXPECT_NE(w.find(needle), std::string::npos) << needle << "\n" << w;
  }
  std::ofstream(file) << R"({"session": 2})";
  EXPECT_THROW(animator::io::readSessionFile(file, o), duet::Error);
}
