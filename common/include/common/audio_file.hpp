#pragma once
// Audio files through libsndfile (WAV, FLAC, OGG/Vorbis and whatever else libsndfile reads),
// any sample rate and channel count; conversion to the analysis format (mono, a fixed rate)
// through libsamplerate.
#include <filesystem>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace duet::audio {

struct Buffer {
  int sampleRate = 0;
  int channels = 0;
  std::vector<float> samples;  // interleaved
  std::size_t frames() const { return channels > 0 ? samples.size() / channels : 0; }
  double seconds() const { return sampleRate > 0 ? double(frames()) / sampleRate : 0.0; }
};

// Throws duet::Error naming the file and libsndfile's reason.
Buffer read(const std::filesystem::path& path);
// The same from bytes in memory (a file received or embedded); `sourceName` names it in errors.
Buffer decode(std::span<const std::uint8_t> bytes, const std::string& sourceName = "<memory>");

enum class SampleFormat { kPcm16, kPcm24, kFloat };
void write(const std::filesystem::path& path, const Buffer& buffer,
           SampleFormat format = SampleFormat::kPcm16);

// Averages the channels.
std::vector<float> mixToMono(const Buffer& buffer);

// High-quality sample-rate conversion (libsamplerate, SRC_SINC_MEDIUM_QUALITY).
std::vector<float> resample(const std::vector<float>& mono, int fromRate, int toRate);

// Reads any file and returns mono samples at `rate`.
std::vector<float> readMono(const std::filesystem::path& path, int rate);

// The same, as a stream: decodes, mixes and resamples one block at a time, so a long file is
// never in memory whole and a consumer can start on its first seconds (the tracker's offline
// run decodes on one core while it tracks on the other). The samples equal readMono's exactly.
// Not thread-safe; errors throw duet::Error naming the file.
class MonoReader {
 public:
  MonoReader(const std::filesystem::path& path, int rate);
  ~MonoReader();
  MonoReader(const MonoReader&) = delete;
  MonoReader& operator=(const MonoReader&) = delete;
  // Up to `max` next samples into out; 0 at the end.
  std::size_t read(float* out, std::size_t max);
  // The file's length at `rate` as its header states it (0 if unknown): for messages only.
  double headerSeconds() const { return m_headerSeconds; }

 private:
  struct Impl;
  std::unique_ptr<Impl> m_impl;
  double m_headerSeconds = 0;
};

// Streams frames to a WAV file as they come (for recordings made live). Not realtime-safe:
// call it from a non-audio thread. Closing happens in the destructor or in close().
class StreamWriter {
 public:
  StreamWriter(const std::filesystem::path& path, int sampleRate, int channels,
               SampleFormat format = SampleFormat::kPcm16);
  ~StreamWriter();
  StreamWriter(const StreamWriter&) = delete;
  StreamWriter& operator=(const StreamWriter&) = delete;
  void writeFrames(const float* interleaved, std::size_t frames);
  void writeSilence(std::size_t frames);
  std::size_t framesWritten() const { return m_frames; }
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> m_impl;
  std::filesystem::path m_path;
  int m_channels;
  std::size_t m_frames = 0;
};

}  // namespace duet::audio
