#pragma once
// Drives a Tracker from a sample source and delivers its estimates: a trace CSV (DESIGN.md's
// `live_s,rehearsal_s,reference_s,tempo,state` then extra columns) and duet/1 packets over UDP.
//
// Offline: the whole file is fed as fast as the CPU allows (or decoded on another thread as it
// is tracked). Real time: a player thread releases
// the file in hop-sized blocks at the live pace into a lock-free SPSC ring, exactly as a device
// callback would, and the worker thread drains the ring. Both modes run Tracker::process on the
// same samples in the same order, so they produce the same estimates.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocol/udp/udp.hpp"
#include "common/audio_file.hpp"
#include "common/device/device.hpp"
#include "common/triple_buffer.hpp"
#include "common/jack/audio.hpp"
#include "common/jack/midi.hpp"
#include "common/midi.hpp"
#include "tracker/symbolic.hpp"
#include "tracker/tracker.hpp"

namespace tracker::io {

class TraceWriter {
 public:
  explicit TraceWriter(const std::filesystem::path& path);
  ~TraceWriter();
  void write(const Estimate& e);

 private:
  std::FILE* m_file = nullptr;
  std::filesystem::path m_path;
};

protocol::v1::Position toPacket(const Estimate& e, const std::array<char, 17>& session, std::uint64_t seq);

struct RunStats {
  std::uint64_t frames = 0;
  std::uint64_t packetsSent = 0;
  std::uint64_t sendFailures = 0;
  std::uint64_t overruns = 0;    // samples the ring could not take (real-time mode)
  double wallSeconds = 0;
  double audioSeconds = 0;
  std::uint64_t notes = 0;        // MIDI input: note-ons given to the tracker
  bool inputLost = false;         // the input went away (a JACK server that shut down)
  std::vector<double> computeMicros;  // per frame
};

// Where every estimate goes, for both kinds of tracker: the trace, the packets, the observer;
// and the operator's cues, handed to the tracker before its next frame.
class Outlet {
 public:
  Outlet(TraceWriter* trace, protocol::udp::Sender* sender);
  // Operators' cues (duet-tracker --control): a newer one is given to the tracker before the next
  // frame (Tracker::cue, SymbolicTracker::cue).
  void setCues(duet::TripleBuffer<protocol::v1::Cue>* cues) { m_cues = cues; }
  // Called with every `everyFrames`-th estimate, on the tracking thread (a status line).
  void setObserver(std::function<void(const Estimate&)> observer, int everyFrames) {
    m_observer = std::move(observer);
    m_observeEvery = std::max(1, everyFrames);
  }
  // A cue waiting, applied through `apply` (true: within the piece), and logged.
  void takeCue(const std::function<bool(double)>& apply);
  // ageS: how long ago (wall clock) the frame's live instant was when it was taken; < 0: not a
  // live run (no latency_s in the packets).
  void emit(const Estimate& e, RunStats& stats, double ageS, double computeS);

 private:
  TraceWriter* m_trace;
  protocol::udp::Sender* m_sender;
  std::array<char, 17> m_session;
  std::uint64_t m_seq = 0;
  std::function<void(const Estimate&)> m_observer;
  int m_observeEvery = 1;
  duet::TripleBuffer<protocol::v1::Cue>* m_cues = nullptr;
};

class Runner {
 public:
  Runner(Tracker& tracker, TraceWriter* trace, protocol::udp::Sender* sender);
  void setCues(duet::TripleBuffer<protocol::v1::Cue>* cues) { m_out.setCues(cues); }
  void setObserver(std::function<void(const Estimate&)> observer, int everyFrames) {
    m_out.setObserver(std::move(observer), everyFrames);
  }
  // Offline: as fast as possible.
  RunStats runOffline(const std::vector<float>& samples, const std::atomic<bool>& stop);
  // The same from a file as it decodes: a reader thread decodes and resamples (after
  // `leadInSamples` of silence) into a ring while this thread tracks, so on two cores the
  // decoding costs no time. The same samples in the same order: the same estimates. A decoding
  // error is rethrown here.
  RunStats runOffline(duet::audio::MonoReader& reader, std::size_t leadInSamples, const std::atomic<bool>& stop);
  // Real time: paced by the steady clock; `leadInSeconds` of silence before the file.
  RunStats runRealtime(const std::vector<float>& samples, const std::atomic<bool>& stop);
  // Live: from a started device until `stop` (or `maxSeconds` of audio, if > 0).
  RunStats runDevice(duet::device::DeviceInput& device, const std::atomic<bool>& stop, double maxSeconds);
  // The same from a native JACK port (--jack); ends early when the server shuts down
  // (stats.inputLost).
  RunStats runDevice(duet::jack::JackInput& input, const std::atomic<bool>& stop, double maxSeconds);

 private:
  // ageS: how long ago (wall clock) the hop's last sample sounded when it was taken; < 0: not a
  // live run (no latency_s in the packets).
  void handleHop(const float* hop, RunStats& stats, double ageS);
  template <class Input>
  RunStats runLive(Input& input, const std::atomic<bool>& stop, double maxSeconds);
  Tracker& m_tracker;
  Outlet m_out;
};

// A live note for the symbolic tracker: a note-on at `liveS` seconds of the stream.
struct NoteOn {
  double liveS = 0;
  int pitch = 0, velocity = 0;
};
// Every note-on of a performance MIDI file's tracks that do not play drums, in time order;
// `channel` 0..15 keeps one channel only (-1: all).
std::vector<NoteOn> performanceNotes(const duet::midi::File& f, int channel = -1);

// Drives a SymbolicTracker: a frame every `frameSeconds` (20 ms), the notes up to the frame's
// end given to it first. From a file's notes (offline: as fast as the CPU allows; real time: at
// the live pace) or from a JACK MIDI input port (duet::jack::MidiPorts), live.
class SymbolicRunner {
 public:
  SymbolicRunner(SymbolicTracker& tracker, TraceWriter* trace, protocol::udp::Sender* sender,
                 double frameSeconds = 0.02);
  void setCues(duet::TripleBuffer<protocol::v1::Cue>* cues) { m_out.setCues(cues); }
  void setObserver(std::function<void(const Estimate&)> observer, int everyFrames) {
    m_out.setObserver(std::move(observer), everyFrames);
  }
  // The notes (sorted), after `leadInSeconds` of nothing, until 2 s after the last.
  RunStats runNotes(const std::vector<NoteOn>& notes, double leadInSeconds, bool realtime, const std::atomic<bool>& stop);
  // Live from the ports' input until `stop`, `maxSeconds` (if > 0) or the server's shutdown
  // (stats.inputLost). `channel` 0..15 keeps one channel only (-1: all).
  RunStats runJack(duet::jack::MidiPorts& ports, int channel, const std::atomic<bool>& stop, double maxSeconds);

 private:
  void frame(double liveS, RunStats& stats, double ageS);
  SymbolicTracker& m_tracker;
  Outlet m_out;
  double m_frameSeconds;
};

}  // namespace tracker::io
