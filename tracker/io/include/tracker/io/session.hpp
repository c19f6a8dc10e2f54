#pragma once
// The tracker's run as a library (the twin of animator/io's Session): a Session checks the
// options and opens the bundle, the sockets and the trace; run() follows the input (a file,
// offline or at the live pace, or a device) and returns the summary the program prints.
//
// Session files: the shared "bundle" and "key", and the "tracker" section of a session file
// (animator/io/session_file.hpp has the whole format); paths relative to the file's folder.
#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "tracker/tracker.hpp"

namespace tracker::io {

struct SessionOptions {
  std::filesystem::path bundle;
  TrackerConfig config;
  // The input: a file (played at the live pace, or as fast as the CPU allows) or a device.
  std::optional<std::filesystem::path> input;
  std::optional<std::string> device;  // PortAudio: "default" or part of a name
  // MIDI input, followed by the symbolic tracker (tracker/symbolic.hpp): a performance MIDI
  // file (offline or at the live pace, as `input`), or a JACK MIDI port of our own
  // (duet-tracker:midi_in) connected from `midiIn` ("" : connected by hand, e.g. jack_connect).
  std::optional<std::filesystem::path> midiFile;
  std::optional<std::string> midiIn;
  int midiChannel = -1;  // 0..15: follow one channel only (-1: all)
  // Audio from a native JACK client: port duet-tracker:piano_in, connected from `connect` (one
  // capture port: the input channel chosen; none: by hand).
  bool jack = false;
  std::optional<std::string> connect;
  bool offline = false;
  double durationSeconds = 0;  // with a device: stop after this much audio (0: until stopped)
  double leadInSeconds = 0;    // silence before the file
  std::optional<std::filesystem::path> trace;
  std::vector<std::string> send, osc;  // HOST:PORT each
  std::optional<std::filesystem::path> key;
  std::optional<std::string> multicastIf;
  bool allowNetwork = false;
  int threads = 1;
  // HOST:PORT to listen on for an operator's cues (duet/1.2, from duet-animator
  // --tracker-control); signed with `key` when one is set.
  std::optional<std::string> control;
};

// What a status line shows, every quarter second of audio.
struct Status {
  double liveS = 0;
  int bar = 1;
  double beat = 1;
  double bpm = 0;
  State state = State::kWaiting;
  double confidence = 0;
  double levelDb = -120;
};

struct RunStats;

class Session {
 public:
  // Throws duet::UsageError (a bad option) or duet::Error (a file, an address) naming it.
  explicit Session(const SessionOptions& options);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  // Follows the input until its end, `stop`, or the duration; the summary (frames, speed,
  // packets, final state). `onStatus` runs on the tracking thread.
  nlohmann::json run(const std::atomic<bool>& stop, const std::function<void(const Status&)>& onStatus = {});

 private:
  nlohmann::json runSymbolic(const std::atomic<bool>& stop, const std::function<void(const Status&)>& onStatus);
  nlohmann::json summarise(const RunStats& stats, const Estimate& last, std::uint64_t cuesApplied) const;
  struct Impl;
  std::unique_ptr<Impl> m;
};

void readSessionFile(const std::filesystem::path& file, SessionOptions& o);
nlohmann::json sessionJson(const SessionOptions& o);

}  // namespace tracker::io
