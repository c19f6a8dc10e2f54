#include "animator/io/recorder.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "common/error.hpp"
#include "common/log.hpp"

namespace animator::io {
namespace {
constexpr std::size_t kSilenceBlock = 4096;  // frames of silence written at a time
constexpr double kMaxLiveS = 1e12;           // live times beyond this are clamped before any arithmetic
}  // namespace

Recorder::Recorder(const RecorderConfig& cfg, duet::SpscRing<synth::OutputChunk>& chunks,
                   duet::SpscRing<synth::SoundedNote>& notes)
    : m_cfg(cfg),
      m_tolerance(std::llround(cfg.toleranceSeconds * cfg.sampleRate)),
      m_chunks(chunks),
      m_notes(notes),
      m_zeros(2 * kSilenceBlock, 0.0f) {
  if (cfg.sampleRate <= 0) throw duet::Error("recorder: sample rate must be > 0");
}

Recorder::~Recorder() { close(); }

void Recorder::openViolin(const std::filesystem::path& path) {
  m_violin = std::make_unique<duet::audio::StreamWriter>(path, m_cfg.sampleRate, 2);
  m_violinPath = path;
}

void Recorder::openDuet(const std::filesystem::path& path, std::vector<float> piano) {
  m_duet = std::make_unique<duet::audio::StreamWriter>(path, m_cfg.sampleRate, 2);
  m_duetPath = path;
  m_piano = std::move(piano);
}

void Recorder::openNotes(const std::filesystem::path& path) {
  m_noteLog = std::fopen(path.c_str(), "w");
  if (!m_noteLog) throw duet::Error(path.string() + ": cannot write the note log: " + std::strerror(errno));
  m_notesPath = path;
  if (std::fputs("live_s,ref_s,channel,key,velocity\n", m_noteLog) < 0)
    throw duet::Error(path.string() + ": cannot write the note log: " + std::strerror(errno));
}

void Recorder::fail(const char* output, const std::filesystem::path& path, const std::string& why) noexcept {
  try {
    // The writer's own message names the file already: keep the reason alone.
    const std::string prefix = path.string() + ": ";
    const std::string reason = why.rfind(prefix, 0) == 0 ? why.substr(prefix.size()) : why;
    duet::log::error("--" + std::string(output) + " " + path.string() + ": " + reason +
                     ": this recording stops here, the performance goes on");
    m_failures.push_back(Failure{output, path.string(), reason});
  } catch (...) {  // out of memory while reporting: the recording has stopped all the same
  }
}

void Recorder::drain(double wallS) noexcept {
  try {
    synth::OutputChunk c;
    while (m_chunks.pop(&c, 1) == 1) place(c, wallS);
    synth::SoundedNote n;
    while (m_notes.pop(&n, 1) == 1) {
      ++m_notesLogged;
      if (m_observer) m_observer(n);
      if (!m_noteLog) continue;
      errno = 0;
      if (std::fprintf(m_noteLog, "%.6f,%.6f,%d,%d,%d\n", std::clamp(n.liveS, -kMaxLiveS, kMaxLiveS), n.refS,
                       n.channel, n.key, n.velocity) < 0) {
        const int err = errno;
        std::fclose(m_noteLog);
        m_noteLog = nullptr;
        fail("notes", m_notesPath, std::string("write failed: ") + (err ? std::strerror(err) : "unknown error"));
      }
    }
  } catch (const std::exception& e) {
    fail("audio-out", m_violinPath, std::string("recorder: ") + e.what());
  }
}

void Recorder::place(const synth::OutputChunk& c, double wallS) {
  // All in double: a live time of 1e308 s stays a comparison, not an overflow.
  const double rate = m_cfg.sampleRate;
  const double liveFrames = std::clamp(std::isfinite(c.liveS) ? c.liveS : kMaxLiveS, -kMaxLiveS, kMaxLiveS) * rate;
  const double at = liveFrames - double(m_shift);
  const double written = double(m_written);
  const double limit = (std::max(0.0, wallS) + m_cfg.aheadSlackSeconds) * rate;  // frames the files may hold
  const auto frames = static_cast<std::size_t>(std::clamp(c.frames, 0, synth::OutputChunk::kMaxFrames));
  if (written + double(frames) > limit) {  // faster than the wall clock: not audio that was played
    ++m_gapsCut;
    return;
  }
  if (m_written == 0 || at - written > double(m_tolerance)) {
    // Late: silence fills the gap, as the device played it; never past the wall clock.
    if (m_written > 0) ++m_slips;  // a gap inside the stream (the first one is the lead-in)
    double gap = std::max(0.0, at - written);
    const double room = std::max(0.0, limit - written - double(frames));
    if (gap > room) {
      ++m_gapsCut;
      gap = std::floor(room);
      m_shift = static_cast<std::int64_t>(std::llround(liveFrames - (written + gap)));
    }
    for (auto left = static_cast<std::size_t>(gap); left > 0 && !m_abort.load(std::memory_order_relaxed);) {
      const std::size_t k = std::min(left, kSilenceBlock);
      write(m_zeros.data(), k);
      left -= k;
    }
  } else if (written - at > double(m_tolerance)) {
    // Early (the clock moved back): what was heard stays contiguous; the timeline shifts.
    ++m_slips;
    m_shift = static_cast<std::int64_t>(std::llround(liveFrames - written));
  }
  write(c.stereo, frames);
}

void Recorder::write(const float* stereo, std::size_t frames) {
  if (m_violin) {
    try {
      m_violin->writeFrames(stereo, frames);
    } catch (const std::exception& e) {
      m_violin.reset();
      fail("audio-out", m_violinPath, e.what());
    }
  }
  if (m_duet) {
    m_pair.resize(2 * frames);
    for (std::size_t i = 0; i < frames; ++i) {
      const std::size_t t = m_written + i;
      m_pair[2 * i] = t < m_piano.size() ? m_piano[t] : 0.0f;
      m_pair[2 * i + 1] = 0.5f * (stereo[2 * i] + stereo[2 * i + 1]);
    }
    try {
      m_duet->writeFrames(m_pair.data(), frames);
    } catch (const std::exception& e) {
      m_duet.reset();
      fail("record", m_duetPath, e.what());
    }
  }
  m_written += frames;
}

void Recorder::close() noexcept {
  auto closeOne = [&](std::unique_ptr<duet::audio::StreamWriter>& w, const char* name, const std::filesystem::path& p) {
    if (!w) return;
    try {
      w->close();
    } catch (const std::exception& e) {
      fail(name, p, e.what());
    }
    w.reset();
  };
  closeOne(m_violin, "audio-out", m_violinPath);
  closeOne(m_duet, "record", m_duetPath);
  if (m_noteLog) {
    errno = 0;
    const bool bad = std::fflush(m_noteLog) != 0 || std::ferror(m_noteLog);
    const int err = errno;
    std::fclose(m_noteLog);
    m_noteLog = nullptr;
    if (bad) fail("notes", m_notesPath, std::string("write failed: ") + (err ? std::strerror(err) : "unknown error"));
  }
}

}  // namespace animator::io
