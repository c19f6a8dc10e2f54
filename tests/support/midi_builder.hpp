#pragma once
// Builds Standard MIDI Files byte by byte for tests, so fixtures are made, not downloaded.
#include <cstdint>
#include <string>
#include <vector>

namespace duet::test {

class TrackBuilder {
 public:
  TrackBuilder& delta(std::uint32_t ticks) {
    std::uint8_t buf[5];
    int n = 0;
    buf[n++] = ticks & 0x7F;
    while ((ticks >>= 7) != 0) buf[n++] = 0x80 | (ticks & 0x7F);
    while (n > 0) bytes.push_back(buf[--n]);
    return *this;
  }
  TrackBuilder& raw(std::initializer_list<int> b) {
    for (int v : b) bytes.push_back(static_cast<std::uint8_t>(v));
    return *this;
  }
  TrackBuilder& tempo(std::uint32_t dt, std::uint32_t usPerQuarter) {
    delta(dt);
    return raw({0xFF, 0x51, 0x03, int(usPerQuarter >> 16) & 0xFF, int(usPerQuarter >> 8) & 0xFF, int(usPerQuarter) & 0xFF});
  }
  TrackBuilder& name(const std::string& s) {
    delta(0);
    raw({0xFF, 0x03, int(s.size())});
    for (char c : s) bytes.push_back(static_cast<std::uint8_t>(c));
    return *this;
  }
  TrackBuilder& timeSig(std::uint32_t dt, int num, int denPow) {
    delta(dt);
    return raw({0xFF, 0x58, 0x04, num, denPow, 24, 8});
  }
  TrackBuilder& program(std::uint32_t dt, int ch, int prog) { delta(dt); return raw({0xC0 | ch, prog}); }
  TrackBuilder& on(std::uint32_t dt, int ch, int pitch, int vel) { delta(dt); return raw({0x90 | ch, pitch, vel}); }
  TrackBuilder& off(std::uint32_t dt, int ch, int pitch) { delta(dt); return raw({0x80 | ch, pitch, 0}); }
  TrackBuilder& cc(std::uint32_t dt, int ch, int num, int val) { delta(dt); return raw({0xB0 | ch, num, val}); }
  TrackBuilder& end(std::uint32_t dt = 0) { delta(dt); return raw({0xFF, 0x2F, 0x00}); }
  std::vector<std::uint8_t> bytes;
};

inline void putBe(std::vector<std::uint8_t>& out, std::uint32_t v, int n) {
  for (int i = n - 1; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

inline std::vector<std::uint8_t> buildSmf(int format, int division, const std::vector<TrackBuilder>& tracks) {
  std::vector<std::uint8_t> out = {'M', 'T', 'h', 'd'};
  putBe(out, 6, 4);
  putBe(out, static_cast<std::uint32_t>(format), 2);
  putBe(out, static_cast<std::uint32_t>(tracks.size()), 2);
  putBe(out, static_cast<std::uint32_t>(division), 2);
  for (const auto& t : tracks) {
    out.insert(out.end(), {'M', 'T', 'r', 'k'});
    putBe(out, static_cast<std::uint32_t>(t.bytes.size()), 4);
    out.insert(out.end(), t.bytes.begin(), t.bytes.end());
  }
  return out;
}

// A small violin + piano duet: piano (track 2, program 0) plays quarter-note chords,
// violin (track 1, program 40) plays half notes; `bars` bars of 4/4 at `bpm`.
std::vector<std::uint8_t> smallDuet(int bars, int bpm);

}  // namespace duet::test
