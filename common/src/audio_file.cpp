#include "common/audio_file.hpp"

#include <sndfile.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "common/error.hpp"
#include "common/resampler.hpp"

namespace duet::audio {

namespace {
// Reads every frame of an open file in blocks, so a header that claims more frames than the
// data holds cannot make us allocate them. Closes the file.
// Refuses (and closes) a file whose header is out of range.
void checkInfo(SNDFILE* f, const SF_INFO& info, const std::string& name) {
  if (info.channels <= 0 || info.channels > 256 || info.samplerate <= 0 || info.samplerate > 1'000'000) {
    sf_close(f);
    throw Error(name + ": audio file has " + std::to_string(info.channels) + " channels at " +
                std::to_string(info.samplerate) + " Hz (need 1-256 channels, 1 Hz-1 MHz)");
  }
}

Buffer readAll(SNDFILE* f, const SF_INFO& info, const std::string& name) {
  checkInfo(f, info, name);
  Buffer b;
  b.sampleRate = info.samplerate;
  b.channels = info.channels;
  constexpr sf_count_t kBlock = 1 << 15;
  if (info.frames > 0) b.samples.reserve(static_cast<std::size_t>(std::min<sf_count_t>(info.frames, kBlock * 64)) * info.channels);
  std::vector<float> block(static_cast<std::size_t>(kBlock) * info.channels);
  for (;;) {
    const sf_count_t got = sf_readf_float(f, block.data(), kBlock);
    if (got <= 0) break;
    b.samples.insert(b.samples.end(), block.begin(), block.begin() + got * info.channels);
  }
  const int err = sf_error(f);
  std::string msg = err ? sf_strerror(f) : "";
  sf_close(f);
  if (err) throw Error(name + ": error while decoding audio: " + msg);
  return b;
}

// libsndfile (1.2.0, Debian 12) loops for ever on a WAV whose LIST chunk runs past the end of
// the file or holds a subchunk longer than the chunk (found by the audio fuzzer: 135- and
// 197-byte files). So the RIFF chunks are walked first, before and after the data chunk, and
// such a file is refused by name. `readAt(offset, buf, n)` reads n bytes at offset, returning
// false past the end.
template <class ReadAt>
void checkRiff(ReadAt&& readAt, std::uint64_t size, const std::string& name) {
  auto le32 = [](const unsigned char* p) {
    return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24;
  };
  unsigned char head[12];
  if (size < 12 || !readAt(0, head, 12)) return;
  if (std::memcmp(head, "RIFF", 4) != 0 || std::memcmp(head + 8, "WAVE", 4) != 0) return;
  std::uint64_t off = 12;
  constexpr std::uint32_t kMaxList = 16u << 20;
  std::vector<unsigned char> list;
  for (int chunks = 0; off + 8 <= size && chunks < 4096; ++chunks) {
    unsigned char ch[8];
    if (!readAt(off, ch, 8)) return;
    const std::uint32_t len = le32(ch + 4);
    const std::uint64_t remain = size - off - 8;
    if (std::memcmp(ch, "LIST", 4) == 0) {
      if (len > remain)
        throw Error(name + ": malformed WAV: a LIST chunk of " + std::to_string(len) + " bytes where " +
                    std::to_string(remain) + " remain");
      if (len >= 4 && len <= kMaxList) {
        list.resize(len);
        if (!readAt(off + 8, list.data(), len)) return;
        for (std::uint64_t sub = 4; sub + 8 <= len;) {
          const std::uint32_t subLen = le32(&list[sub + 4]);
          if (subLen > len - sub - 8)
            throw Error(name + ": malformed WAV: a LIST chunk holds a subchunk of " + std::to_string(subLen) +
                        " bytes where " + std::to_string(len - sub - 8) + " remain");
          sub += 8 + subLen + (subLen & 1u);
        }
      }
    }
    if (len > remain) return;  // a data chunk cut short (a recording stopped): libsndfile's to read
    off += 8 + std::uint64_t(len) + (len & 1u);
  }
}

void checkRiffFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!in || ec) return;  // libsndfile names the problem
  checkRiff(
      [&](std::uint64_t at, unsigned char* buf, std::size_t n) {
        in.clear();
        in.seekg(static_cast<std::streamoff>(at));
        return static_cast<bool>(in.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(n)));
      },
      size, path.string());
}

struct MemoryFile {
  std::span<const std::uint8_t> bytes;
  sf_count_t pos = 0;
};
sf_count_t memLength(void* user) { return static_cast<sf_count_t>(static_cast<MemoryFile*>(user)->bytes.size()); }
sf_count_t memSeek(sf_count_t offset, int whence, void* user) {
  auto* m = static_cast<MemoryFile*>(user);
  const sf_count_t size = static_cast<sf_count_t>(m->bytes.size());
  sf_count_t to = whence == SEEK_SET ? offset : whence == SEEK_CUR ? m->pos + offset : size + offset;
  m->pos = std::clamp<sf_count_t>(to, 0, size);
  return m->pos;
}
sf_count_t memRead(void* out, sf_count_t count, void* user) {
  auto* m = static_cast<MemoryFile*>(user);
  const sf_count_t n = std::clamp<sf_count_t>(static_cast<sf_count_t>(m->bytes.size()) - m->pos, 0, std::max<sf_count_t>(count, 0));
  if (n > 0) std::memcpy(out, m->bytes.data() + m->pos, static_cast<std::size_t>(n));
  m->pos += n;
  return n;
}
sf_count_t memWrite(const void*, sf_count_t, void*) { return 0; }
sf_count_t memTell(void* user) { return static_cast<MemoryFile*>(user)->pos; }
}  // namespace

Buffer read(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw Error(path.string() + ": audio file not found");
  checkRiffFile(path);
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (!f) throw Error(path.string() + ": cannot read audio: " + sf_strerror(nullptr));
  return readAll(f, info, path.string());
}

Buffer decode(std::span<const std::uint8_t> bytes, const std::string& sourceName) {
  checkRiff(
      [&](std::uint64_t at, unsigned char* buf, std::size_t n) {
        if (at > bytes.size() || n > bytes.size() - at) return false;
        std::memcpy(buf, bytes.data() + at, n);
        return true;
      },
      bytes.size(), sourceName);
  MemoryFile mem{bytes};
  SF_VIRTUAL_IO io{memLength, memSeek, memRead, memWrite, memTell};
  SF_INFO info{};
  SNDFILE* f = sf_open_virtual(&io, SFM_READ, &info, &mem);
  if (!f) throw Error(sourceName + ": cannot read audio: " + sf_strerror(nullptr));
  return readAll(f, info, sourceName);
}

namespace {
int sndFormat(const std::filesystem::path& path, SampleFormat format) {
  const int sub = format == SampleFormat::kFloat   ? SF_FORMAT_FLOAT
                  : format == SampleFormat::kPcm24 ? SF_FORMAT_PCM_24
                                                   : SF_FORMAT_PCM_16;
  auto ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".ogg" || ext == ".oga") return SF_FORMAT_OGG | SF_FORMAT_VORBIS;
  if (ext == ".flac") return SF_FORMAT_FLAC | (format == SampleFormat::kFloat ? SF_FORMAT_PCM_24 : sub);
  return SF_FORMAT_WAV | sub;
}
}  // namespace

void write(const std::filesystem::path& path, const Buffer& b, SampleFormat format) {
  StreamWriter w(path, b.sampleRate, b.channels, format);
  w.writeFrames(b.samples.data(), b.frames());
  w.close();
}

namespace {
// The mean of each frame's channels; one channel is copied as it is.
void mixFrames(const float* interleaved, std::size_t frames, std::size_t channels, float* mono) {
  if (channels == 1) {
    std::copy_n(interleaved, frames, mono);
    return;
  }
  for (std::size_t i = 0; i < frames; ++i) {
    float s = 0;
    for (std::size_t c = 0; c < channels; ++c) s += interleaved[i * channels + c];
    mono[i] = s / static_cast<float>(channels);
  }
}
}  // namespace

std::vector<float> mixToMono(const Buffer& b) {
  if (b.channels == 1) return b.samples;
  std::vector<float> mono(b.frames());
  mixFrames(b.samples.data(), mono.size(), static_cast<std::size_t>(b.channels), mono.data());
  return mono;
}

std::vector<float> resample(const std::vector<float>& mono, int fromRate, int toRate) {
  return resampleAligned(mono, fromRate, toRate);
}

// The streamed path: decode a block, mix it, resample it, hand it out. For a rate the
// polyphase resampler does not take (or no conversion), the whole file goes the usual way at
// the first read and is handed out from memory.
struct MonoReader::Impl {
  std::string name;
  SNDFILE* file = nullptr;
  std::size_t channels = 1;
  int fromRate = 0, toRate = 0;
  std::unique_ptr<Resampler> resampler;
  std::vector<float> block, mono, part;  // decoded, mixed, resampled (part[partPos, partEnd) unread)
  std::size_t partPos = 0, partEnd = 0;
  std::size_t skip = 0, produced = 0;  // the filter's delay in outputs; outputs so far
  std::uint64_t framesIn = 0, handedOut = 0, want = 0;
  bool decoded = false, flushed = false;
  std::vector<float> whole;  // the fallback path
  bool fallback = false;

  ~Impl() {
    if (file) sf_close(file);
  }
  // Refills part; false at the end of the resampled stream.
  bool refill() {
    partPos = partEnd = 0;
    while (partEnd == 0) {
      std::size_t n = 0;
      if (!decoded) {
        constexpr sf_count_t kBlock = 1 << 14;
        const sf_count_t got = sf_readf_float(file, block.data(), kBlock);
        if (got <= 0) {
          const int err = sf_error(file);
          const std::string msg = err ? sf_strerror(file) : "";
          sf_close(file);
          file = nullptr;
          if (err) throw Error(name + ": error while decoding audio: " + msg);
          decoded = true;
          want = static_cast<std::uint64_t>(std::llround(double(framesIn) * toRate / fromRate));
          continue;
        }
        framesIn += static_cast<std::uint64_t>(got);
        mixFrames(block.data(), static_cast<std::size_t>(got), channels, mono.data());
        n = resampler->process(mono.data(), static_cast<std::size_t>(got), part.data());
      } else if (!flushed && framesIn > 0) {
        flushed = true;
        std::fill(mono.begin(), mono.begin() + resampler->tapsPerPhase(), 0.f);
        n = resampler->process(mono.data(), static_cast<std::size_t>(resampler->tapsPerPhase()), part.data());
      } else {
        return false;
      }
      // Drop the filter's delay from the front.
      const std::size_t from = produced >= skip ? 0 : std::min(n, skip - produced);
      produced += n;
      partPos = from;
      partEnd = n;
      if (partPos == partEnd) partPos = partEnd = 0;
    }
    return true;
  }
};

MonoReader::MonoReader(const std::filesystem::path& path, int rate) : m_impl(std::make_unique<Impl>()) {
  auto& m = *m_impl;
  m.name = path.string();
  if (!std::filesystem::exists(path)) throw Error(m.name + ": audio file not found");
  checkRiffFile(path);
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (!f) throw Error(m.name + ": cannot read audio: " + sf_strerror(nullptr));
  if (info.samplerate > 0 && info.frames > 0) m_headerSeconds = double(info.frames) / info.samplerate;
  if (info.samplerate == rate || info.samplerate <= 0 || info.channels <= 0 || !Resampler::supports(info.samplerate, rate)) {
    const Buffer b = readAll(f, info, m.name);
    m.whole = resample(mixToMono(b), b.sampleRate, rate);
    m.fallback = true;
    return;
  }
  checkInfo(f, info, m.name);
  m.file = f;
  m.channels = static_cast<std::size_t>(info.channels);
  m.fromRate = info.samplerate;
  m.toRate = rate;
  m.resampler = std::make_unique<Resampler>(info.samplerate, rate);
  m.skip = static_cast<std::size_t>(std::llround(m.resampler->delayOutputSamples()));
  constexpr std::size_t kBlock = 1 << 14;
  m.block.resize(kBlock * m.channels);
  m.mono.resize(std::max<std::size_t>(kBlock, static_cast<std::size_t>(m.resampler->tapsPerPhase())));
  m.part.resize(m.resampler->maxOutput(m.mono.size()));
}

MonoReader::~MonoReader() = default;

std::size_t MonoReader::read(float* out, std::size_t max) {
  auto& m = *m_impl;
  if (m.fallback) {
    const std::size_t n = std::min<std::size_t>(max, m.whole.size() - m.handedOut);
    std::copy_n(m.whole.begin() + static_cast<std::ptrdiff_t>(m.handedOut), n, out);
    m.handedOut += n;
    return n;
  }
  std::size_t written = 0;
  while (written < max) {
    if (m.decoded && m.handedOut >= m.want) break;  // the length readMono gives
    if (m.partPos == m.partEnd && !m.refill()) {
      // The filter's tail ran short of the length: pad with silence, as resize does.
      const std::size_t pad = std::min<std::size_t>(max - written, m.want - m.handedOut);
      std::fill_n(out + written, pad, 0.f);
      written += pad;
      m.handedOut += pad;
      break;
    }
    std::size_t n = std::min(max - written, m.partEnd - m.partPos);
    if (m.decoded) n = std::min<std::size_t>(n, m.want - m.handedOut);
    std::copy_n(m.part.begin() + static_cast<std::ptrdiff_t>(m.partPos), n, out + written);
    m.partPos += n;
    written += n;
    m.handedOut += n;
  }
  return written;
}

std::vector<float> readMono(const std::filesystem::path& path, int rate) {
  MonoReader r(path, rate);
  std::vector<float> out;
  if (r.headerSeconds() > 0) out.reserve(static_cast<std::size_t>(std::min(r.headerSeconds() * rate + 16, double(1 << 23))));
  std::vector<float> buf(1 << 14);
  while (const std::size_t n = r.read(buf.data(), buf.size())) out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  return out;
}

struct StreamWriter::Impl {
  SNDFILE* file = nullptr;
};

StreamWriter::StreamWriter(const std::filesystem::path& path, int sampleRate, int channels,
                           SampleFormat format)
    : m_impl(std::make_unique<Impl>()), m_path(path), m_channels(channels) {
  if (sampleRate <= 0 || channels <= 0)
    throw Error(path.string() + ": invalid sample rate or channel count for writing");
  SF_INFO info{};
  info.samplerate = sampleRate;
  info.channels = channels;
  info.format = sndFormat(path, format);
  m_impl->file = sf_open(path.c_str(), SFM_WRITE, &info);
  if (!m_impl->file) throw Error(path.string() + ": cannot create audio file: " + sf_strerror(nullptr));
  // Clip rather than wrap when float samples exceed [-1, 1].
  sf_command(m_impl->file, SFC_SET_CLIPPING, nullptr, SF_TRUE);
}

StreamWriter::~StreamWriter() { close(); }

void StreamWriter::writeFrames(const float* data, std::size_t frames) {
  if (!m_impl->file) throw Error(m_path.string() + ": write after close");
  errno = 0;
  const sf_count_t n = sf_writef_float(m_impl->file, data, static_cast<sf_count_t>(frames));
  if (n != static_cast<sf_count_t>(frames)) {
    // libsndfile says "System error." for a full disk; errno says which.
    const int err = errno;
    throw Error(m_path.string() + ": write failed: " + (err ? std::strerror(err) : sf_strerror(m_impl->file)));
  }
  m_frames += frames;
}

void StreamWriter::writeSilence(std::size_t frames) {
  std::vector<float> zeros(std::min<std::size_t>(frames, 4096) * m_channels, 0.0f);
  while (frames > 0) {
    const std::size_t n = std::min<std::size_t>(frames, 4096);
    writeFrames(zeros.data(), n);
    frames -= n;
  }
}

void StreamWriter::close() {
  if (m_impl && m_impl->file) {
    sf_close(m_impl->file);
    m_impl->file = nullptr;
  }
}

}  // namespace duet::audio
