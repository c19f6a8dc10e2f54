#pragma once
// The live animator as a library: one Session owns everything a performance runs on.
//
//   SessionOptions o;  o.bundle = "bundle";  o.audioOut = "violin.wav";
//   Session s(o);             // opens everything that can fail: nothing runs yet
//   s.start();                // network, audio and recorder threads
//   s.run(stopRequested);     // this thread: the window and VMC, the device watch, idle exit
//   s.stop(tailSeconds);      // every note off, the tails ring, every thread joined
//   std::cout << s.counters().dump();
//
// Threads (all started by start(), joined by stop()):
//  - network: decodes packets (protocol/udp Receiver) and publishes the newest, with its
//    arrival time, through a triple buffer to the audio engine;
//  - audio: the device's callback (PortAudio), or a paced thread standing in for one when there
//    is no device or after the device stopped calling back (it vanished); it runs the
//    AudioEngine. A try-lock hand-off keeps the two from ever rendering at once;
//  - recorder: drains the engine's lock-free rings into the WAV files and the note log.
// The window and VMC run on the thread that calls run() (GLFW wants its creator's thread).
// Whatever any thread throws is caught, logged and kept in faults(): a thread's failure never
// takes the process down, and the final counters say what was lost.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "animator/avatar/avatar.hpp"
#include "animator/io/config.hpp"

namespace animator::io {

struct SessionOptions {
  std::filesystem::path bundle;
  Config config;  // its soundfont: a file, or fluid / timgm / musescore / csound
  // Network.
  std::string listen = "127.0.0.1:9870";  // HOST:PORT or a multicast group; port 0: any
  std::optional<std::string> multicastIf;  // default 127.0.0.1
  bool allowNetwork = false;               // addresses beyond this machine
  std::optional<std::filesystem::path> key;  // accept only packets signed with it
  std::optional<std::filesystem::path> portFile;  // the bound port is written here
  double idleExitSeconds = 0;  // > 0: run() returns this long after the last packet
  // Sound.
  std::optional<std::string> device;  // PortAudio output ("default" or part of a name)
  std::optional<std::filesystem::path> audioOut, record, recordPiano, notes;
  // The stage window and VMC.
  bool window = false;
  int windowWidth = 1280, windowHeight = 720;
  std::optional<std::string> vmc;  // HOST:PORT
  double vmcFps = 60;
  std::optional<std::filesystem::path> avatar;
  std::optional<std::filesystem::path> boneMap;  // JSON {"hips": "NodeName", ...} (avatar::readBoneMap)
  // The operator's console (animator/console): HTTP + WebSocket at HOST:PORT (port 0: any),
  // commands with the token (a random one unless given; printed with the URL); the same
  // commands as OSC; an operator's jump also cues the tracker at trackerControl.
  std::optional<std::string> console;
  std::optional<std::string> consoleToken;
  std::optional<std::filesystem::path> consoleUrlFile;  // the console's URL is written here
  std::optional<std::string> oscControl;
  std::optional<std::string> trackerControl;
  // The violin part also as MIDI, through JACK port duet-animator:violin_midi, connected to this
  // port ("-": connected by hand); sent output.midiLatencyMs ahead (animator/io/midi_output.hpp).
  std::optional<std::string> midiOut;
  // Audio out through a native JACK client: ports duet-animator:violin_out_L/R, connected to
  // connect[0] and connect[1] (one port: both to it; none: by hand). Excludes `device`.
  bool jack = false;
  std::vector<std::string> connect;
};

// What went wrong on a thread: logged as it happens, listed at the end. Thread-safe.
class Faults {
 public:
  void add(const std::string& thread, const std::string& what) noexcept;
  // Runs body, catching whatever it throws into this list.
  template <class F>
  void guard(const std::string& thread, F&& body) noexcept {
    try {
      body();
    } catch (const std::exception& e) {
      add(thread, e.what());
    } catch (...) {
      add(thread, "unknown exception");
    }
  }
  std::vector<std::string> list() const;

 private:
  mutable std::mutex m_mutex;
  std::vector<std::string> m_list;
};

class Session {
 public:
  // Checks every option and opens the bundle, the soundfont, the device, the output files, the
  // window and the sockets. Throws duet::UsageError (a bad option) or duet::Error (a file, a
  // device, an address) naming the problem; nothing is running then.
  explicit Session(const SessionOptions& options);
  ~Session();  // stop(0) if still running
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  unsigned short port() const;  // the bound UDP port
  std::string consoleUrl() const;  // with the token; "" without --console
  int sampleRate() const;       // the device's when there is one
  void start();
  // Live figures for a status line.
  struct Status {
    double wallS = 0;                  // since start()
    std::uint64_t received = 0, accepted = 0, rejected = 0;
    std::uint64_t notes = 0;           // violin notes begun
    double refS = 0, tempo = 0;        // where the violin sounds (reference time), its tempo ratio
    int bar = 1;                       // ... as bar and beat of the score (1-based)
    double beat = 1;
    bool playing = false;
    double leadMs = 0;                 // how far ahead of the live time the engine renders
    double sinceLastPacketS = -1;      // < 0: none yet
  };
  // The front loop on this thread until `stopRequested()` or the idle limit: the window, VMC
  // (at their frame rates), and the device watch (a device silent for 0.5 s is lost: a paced
  // thread takes over). Without a window or VMC it only watches (10 ms sleeps). `onStatus`, if
  // given, is called from this thread every `statusPeriodS`.
  void run(const std::function<bool()>& stopRequested, const std::function<void(const Status&)>& onStatus = {},
           double statusPeriodS = 0.25);
  // Releases every note, lets the tails ring for `tailSeconds` (while `interrupt()` is false),
  // then stops and joins every thread and closes the files. Idempotent.
  void stop(double tailSeconds, const std::function<bool()>& interrupt = {});

  // The final report (receiver's counters, the player's, the engine's, the recordings', the
  // device's, faults). Call after stop().
  nlohmann::json counters() const;
  // Nothing was lost: no recording failed, no thread faulted, the device did not vanish.
  bool ok() const;
  const Faults& faults() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> m;
};

}  // namespace animator::io
