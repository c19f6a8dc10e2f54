#include "duet/sampled_piano.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>

#include "common/audio_file.hpp"
#include "common/error.hpp"

namespace fs = std::filesystem;

namespace duet::tools {

namespace {

// "C4", "Cs4", "C#4", "Db4", "F#2v8" -> MIDI pitch; -1 if the name is not a note.
int pitchOfName(const std::string& stem) {
  static const std::map<char, int> steps = {{'C', 0}, {'D', 2}, {'E', 4}, {'F', 5}, {'G', 7}, {'A', 9}, {'B', 11}};
  if (stem.empty()) return -1;
  const auto step = steps.find(static_cast<char>(std::toupper(static_cast<unsigned char>(stem[0]))));
  if (step == steps.end()) return -1;
  std::size_t i = 1;
  int alter = 0;
  if (i < stem.size() && (stem[i] == '#' || stem[i] == 's')) alter = 1, ++i;
  else if (i < stem.size() && stem[i] == 'b') alter = -1, ++i;
  if (i >= stem.size() || !std::isdigit(static_cast<unsigned char>(stem[i]))) return -1;
  int octave = 0;
  while (i < stem.size() && std::isdigit(static_cast<unsigned char>(stem[i]))) octave = octave * 10 + (stem[i++] - '0');
  const int pitch = (octave + 1) * 12 + step->second + alter;
  return pitch >= 0 && pitch <= 127 ? pitch : -1;
}

struct Sample {
  int pitch = 0;
  std::vector<std::int16_t> data;
};

// Mono, from 2 ms before the attack to the point 80 dB under the peak, with a 20 ms fade there.
std::vector<float> trimmed(const audio::Buffer& b) {
  std::vector<float> mono = audio::mixToMono(b);
  float peak = 0;
  for (float x : mono) peak = std::max(peak, std::fabs(x));
  if (peak <= 0) return {};
  const float attack = peak * 0.01f;    // -40 dB
  const float floor = peak * 1e-4f;     // -80 dB
  std::size_t first = 0;
  while (first < mono.size() && std::fabs(mono[first]) < attack) ++first;
  first -= std::min<std::size_t>(first, static_cast<std::size_t>(0.002 * b.sampleRate));
  std::size_t last = mono.size();
  while (last > first && std::fabs(mono[last - 1]) < floor) --last;
  std::vector<float> out(mono.begin() + static_cast<std::ptrdiff_t>(first), mono.begin() + static_cast<std::ptrdiff_t>(last));
  const std::size_t fade = std::min(out.size(), static_cast<std::size_t>(0.02 * b.sampleRate));
  for (std::size_t k = 0; k < fade; ++k) out[out.size() - 1 - k] *= static_cast<float>(k) / static_cast<float>(fade);
  return out;
}

class Writer {
 public:
  void u8(std::uint8_t v) { m_b.push_back(v); }
  void u16(std::uint32_t v) { u8(v & 0xff), u8((v >> 8) & 0xff); }
  void u32(std::uint32_t v) { u16(v & 0xffff), u16(v >> 16); }
  void tag(const char* t) { m_b.insert(m_b.end(), t, t + 4); }
  void name20(const std::string& s) {
    char n[20] = {};
    std::memcpy(n, s.data(), std::min<std::size_t>(s.size(), 19));
    m_b.insert(m_b.end(), n, n + 20);
  }
  // A chunk: tag, size, body (padded to an even length).
  void chunk(const char* t, const std::vector<std::uint8_t>& body) {
    tag(t);
    u32(static_cast<std::uint32_t>(body.size()));
    m_b.insert(m_b.end(), body.begin(), body.end());
    if (body.size() % 2) u8(0);
  }
  void list(const char* type, const std::vector<std::uint8_t>& body) {
    std::vector<std::uint8_t> withType(type, type + 4);
    withType.insert(withType.end(), body.begin(), body.end());
    chunk("LIST", withType);
  }
  std::vector<std::uint8_t>& bytes() { return m_b; }

 private:
  std::vector<std::uint8_t> m_b;
};

std::vector<std::uint8_t> zstring(const std::string& s) {
  std::vector<std::uint8_t> v(s.begin(), s.end());
  v.push_back(0);
  if (v.size() % 2) v.push_back(0);
  return v;
}

}  // namespace

std::vector<RecordedNote> recordedNotes(const fs::path& folder) {
  if (!fs::is_directory(folder)) throw duet::Error(folder.string() + ": not a folder of recorded notes");
  std::vector<RecordedNote> notes;
  for (const auto& e : fs::directory_iterator(folder)) {
    const auto ext = e.path().extension().string();
    if (!e.is_regular_file() || (ext != ".mp3" && ext != ".wav" && ext != ".flac" && ext != ".ogg")) continue;
    const int pitch = pitchOfName(e.path().stem().string());
    if (pitch < 0) throw duet::Error(e.path().string() + ": the file name does not name a note (C4, Cs4, F#2v8, ...)");
    for (const auto& n : notes)
      if (n.pitch == pitch) throw duet::Error(e.path().string() + ": the same note as " + n.file.string());
    notes.push_back({pitch, e.path()});
  }
  if (notes.empty()) throw duet::Error(folder.string() + ": no recorded notes (.mp3, .wav, .flac, .ogg)");
  std::sort(notes.begin(), notes.end(), [](const auto& a, const auto& b) { return a.pitch < b.pitch; });
  return notes;
}

fs::path writeSampledSoundfont(const fs::path& folder, const fs::path& out, const std::string& name) {
  const auto notes = recordedNotes(folder);
  int rate = 0;
  std::vector<std::vector<float>> cut;
  float peak = 0;
  for (const auto& n : notes) {
    const auto b = audio::read(n.file);
    if (rate == 0) rate = b.sampleRate;
    if (b.sampleRate != rate)
      throw duet::Error(n.file.string() + ": sampled at " + std::to_string(b.sampleRate) + " Hz, the others at " + std::to_string(rate));
    cut.push_back(trimmed(b));
    if (cut.back().size() < 64) throw duet::Error(n.file.string() + ": silent or too short");
    for (float x : cut.back()) peak = std::max(peak, std::fabs(x));
  }
  // One gain for the whole set keeps the recorded balance between notes.
  const float gain = 0.9f * 32767.0f / peak;

  // sdta: every sample followed by 46 zero points (SoundFont 2.04, 7.10).
  Writer smpl;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> spans;
  std::uint32_t at = 0;
  for (const auto& s : cut) {
    spans.emplace_back(at, at + static_cast<std::uint32_t>(s.size()));
    for (float x : s) smpl.u16(static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(std::clamp(x * gain, -32767.0f, 32767.0f)))));
    for (int k = 0; k < 46; ++k) smpl.u16(0);
    at += static_cast<std::uint32_t>(s.size()) + 46;
  }

  const std::size_t zones = notes.size();
  Writer phdr, pbag, pmod, pgen, inst, ibag, imod, igen, shdr;
  // The same instrument on the eight GM piano programs (0-7) of bank 0, so any piano track plays it.
  constexpr int kPresets = 8;
  for (int k = 0; k < kPresets; ++k) {
    phdr.name20(name), phdr.u16(static_cast<std::uint32_t>(k)), phdr.u16(0), phdr.u16(static_cast<std::uint32_t>(k));
    phdr.u32(0), phdr.u32(0), phdr.u32(0);
    pbag.u16(static_cast<std::uint32_t>(k)), pbag.u16(0);
    pgen.u16(41), pgen.u16(0);  // instrument 0
  }
  phdr.name20("EOP"), phdr.u16(0), phdr.u16(0), phdr.u16(kPresets), phdr.u32(0), phdr.u32(0), phdr.u32(0);
  pbag.u16(kPresets), pbag.u16(0);
  for (int k = 0; k < 10; ++k) pmod.u8(0);
  pgen.u32(0);
  inst.name20(name), inst.u16(0);
  inst.name20("EOI"), inst.u16(static_cast<std::uint32_t>(zones));
  for (int k = 0; k < 10; ++k) imod.u8(0);
  constexpr int kGens = 5;
  const int releaseTimecents = static_cast<int>(std::lround(1200.0 * std::log2(0.3)));
  for (std::size_t i = 0; i < zones; ++i) {
    ibag.u16(static_cast<std::uint32_t>(i * kGens)), ibag.u16(0);
    const int lo = i == 0 ? 0 : (notes[i - 1].pitch + notes[i].pitch) / 2 + 1;
    const int hi = i + 1 == zones ? 127 : (notes[i].pitch + notes[i + 1].pitch) / 2;
    igen.u16(43), igen.u8(static_cast<std::uint8_t>(lo)), igen.u8(static_cast<std::uint8_t>(hi));  // keyRange, first
    igen.u16(38), igen.u16(static_cast<std::uint16_t>(static_cast<std::int16_t>(releaseTimecents)));  // releaseVolEnv
    igen.u16(58), igen.u16(static_cast<std::uint32_t>(notes[i].pitch));  // overridingRootKey
    igen.u16(54), igen.u16(0);                                          // sampleModes: no loop
    igen.u16(53), igen.u16(static_cast<std::uint32_t>(i));              // sampleID, last
    const auto [start, end] = spans[i];
    shdr.name20(notes[i].file.stem().string());
    shdr.u32(start), shdr.u32(end), shdr.u32(start + 8), shdr.u32(end - 8), shdr.u32(static_cast<std::uint32_t>(rate));
    shdr.u8(static_cast<std::uint8_t>(notes[i].pitch)), shdr.u8(0), shdr.u16(0), shdr.u16(1);  // mono
  }
  ibag.u16(static_cast<std::uint32_t>(zones * kGens)), ibag.u16(0);
  igen.u32(0);
  shdr.name20("EOS");
  for (int k = 0; k < 26; ++k) shdr.u8(0);

  Writer info, sdta, pdta, riff;
  info.chunk("ifil", {2, 0, 1, 0});
  info.chunk("isng", zstring("EMU8000"));
  info.chunk("INAM", zstring(name));
  sdta.chunk("smpl", smpl.bytes());
  pdta.chunk("phdr", phdr.bytes());
  pdta.chunk("pbag", pbag.bytes());
  pdta.chunk("pmod", pmod.bytes());
  pdta.chunk("pgen", pgen.bytes());
  pdta.chunk("inst", inst.bytes());
  pdta.chunk("ibag", ibag.bytes());
  pdta.chunk("imod", imod.bytes());
  pdta.chunk("igen", igen.bytes());
  pdta.chunk("shdr", shdr.bytes());
  Writer body;
  body.tag("sfbk");
  body.list("INFO", info.bytes());
  body.list("sdta", sdta.bytes());
  body.list("pdta", pdta.bytes());
  riff.chunk("RIFF", body.bytes());

  fs::create_directories(out.parent_path().empty() ? fs::path(".") : out.parent_path());
  const fs::path tmp = out.string() + ".part";
  {
    std::ofstream f(tmp, std::ios::binary);
    f.write(reinterpret_cast<const char*>(riff.bytes().data()), static_cast<std::streamsize>(riff.bytes().size()));
    if (!f) throw duet::Error(tmp.string() + ": cannot write the soundfont");
  }
  fs::rename(tmp, out);
  return out;
}

}  // namespace duet::tools
