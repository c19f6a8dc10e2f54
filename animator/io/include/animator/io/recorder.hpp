#pragma once
// The animator's recordings, off the audio thread: drains the audio engine's lock-free rings
// into the violin file (--audio-out), the duet recording (--record: live piano left, violin
// right) and the note log (--notes).
//
// Chunks are placed at their live time: silence fills a gap before one (the lead-in, a device
// that stalled); a chunk that starts early (the clock moved back) is appended and the file's
// timeline shifts by that much. Bounded by construction: the files never run ahead of the wall
// time since the recorder started (plus aheadSlackSeconds), whatever live times arrive. A gap
// that would (a live time of 1e12 s, a tracker that ran for an hour before the animator) is cut
// to what the wall clock allows and the rest becomes a timeline shift, counted.
//
// Worked example (44.1 kHz, slack 1 s): 3 s after the start the files hold 2.5 s; a chunk
// claims live time 1e12 s -> the gap written is 3 + 1 - 2.5 = 1.5 s of silence (66150 frames),
// not 4.4e16 frames; `gaps_cut` = 1, the shift is ~1e12 s.
//
// A failing write (disk full, quota, file size limit, a vanished mount) stops that output only:
// the error is logged once, naming the file and the reason, and kept in failures(); the other
// outputs and the performance go on.
//
// Single-threaded: one thread calls drain(); failures() and the counters are read after it
// stopped (or from the same thread). requestAbort() may be called from any thread.
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "animator/synth/engine.hpp"
#include "common/audio_file.hpp"
#include "common/spsc_ring.hpp"

namespace animator::io {

struct RecorderConfig {
  int sampleRate = 44100;
  double toleranceSeconds = 0.02;  // a chunk this far from where the stream is re-places it (the engine's clock resync)
  double aheadSlackSeconds = 1.0;  // the files may run this far ahead of the wall clock (buffers in flight)
};

class Recorder {
 public:
  Recorder(const RecorderConfig& cfg, duet::SpscRing<synth::OutputChunk>& chunks,
           duet::SpscRing<synth::SoundedNote>& notes);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Setup (throws duet::Error naming the file when it cannot be created).
  void openViolin(const std::filesystem::path& path);
  // `piano`: mono, at the output rate, live time 0 = sample 0.
  void openDuet(const std::filesystem::path& path, std::vector<float> piano);
  void openNotes(const std::filesystem::path& path);
  // Every note drained is also shown to this (on the recorder's thread; the console's list).
  void setNoteObserver(std::function<void(const synth::SoundedNote&)> observer) { m_observer = std::move(observer); }

  // Drains both rings into the open outputs; `wallS` is seconds since the recording started on
  // a monotonic clock (it bounds the files). Never throws.
  void drain(double wallS) noexcept;
  // Closes every output (flushing it); a failure to close is a failure like any other.
  void close() noexcept;
  // Any thread: a long silence being written stops at once (the program is stopping).
  void requestAbort() noexcept { m_abort.store(true, std::memory_order_relaxed); }

  struct Failure {
    std::string output;  // "audio-out", "record", "notes"
    std::string path;
    std::string reason;
  };
  const std::vector<Failure>& failures() const { return m_failures; }
  std::uint64_t slips() const { return m_slips; }
  std::uint64_t gapsCut() const { return m_gapsCut; }
  double shiftS() const { return double(m_shift) / m_cfg.sampleRate; }
  std::uint64_t written() const { return m_written; }  // frames on the live timeline
  std::uint64_t notesLogged() const { return m_notesLogged; }

 private:
  void place(const synth::OutputChunk& c, double wallS);
  void write(const float* stereo, std::size_t frames);
  void fail(const char* output, const std::filesystem::path& path, const std::string& reason) noexcept;

  RecorderConfig m_cfg;
  std::int64_t m_tolerance;
  duet::SpscRing<synth::OutputChunk>& m_chunks;
  duet::SpscRing<synth::SoundedNote>& m_notes;
  std::unique_ptr<duet::audio::StreamWriter> m_violin, m_duet;
  std::filesystem::path m_violinPath, m_duetPath, m_notesPath;
  std::vector<float> m_piano;
  std::FILE* m_noteLog = nullptr;
  std::vector<float> m_pair, m_zeros;
  std::int64_t m_shift = 0;
  std::uint64_t m_written = 0, m_slips = 0, m_gapsCut = 0, m_notesLogged = 0;
  std::atomic<bool> m_abort{false};
  std::vector<Failure> m_failures;
  std::function<void(const synth::SoundedNote&)> m_observer;
};

}  // namespace animator::io
