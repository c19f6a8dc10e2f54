#include "common/midi.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

#include "common/error.hpp"

namespace duet::midi {
namespace {

class Reader {
 public:
  Reader(std::span<const std::uint8_t> bytes, std::string source)
      : m_bytes(bytes), m_source(std::move(source)) {}

  [[noreturn]] void fail(const std::string& what) const {
    std::ostringstream os;
    os << m_source << ": corrupt MIDI file";
    if (m_track >= 0) os << ", track " << m_track;
    os << ", byte " << m_pos << ": " << what;
    throw Error(os.str());
  }
  std::size_t pos() const { return m_pos; }
  std::size_t size() const { return m_bytes.size(); }
  bool atEnd(std::size_t limit) const { return m_pos >= limit; }
  void setTrack(int t) { m_track = t; }
  void need(std::size_t n, std::size_t limit, const char* what) const {
    if (m_pos + n > limit) fail(std::string("unexpected end of data in ") + what);
  }
  std::uint8_t u8(std::size_t limit, const char* what) {
    need(1, limit, what);
    return m_bytes[m_pos++];
  }
  std::uint32_t be(int n, std::size_t limit, const char* what) {
    need(static_cast<std::size_t>(n), limit, what);
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 8) | m_bytes[m_pos++];
    return v;
  }
  std::uint32_t varlen(std::size_t limit, const char* what) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) {
      const std::uint8_t b = u8(limit, what);
      v = (v << 7) | (b & 0x7F);
      if ((b & 0x80) == 0) return v;
    }
    fail(std::string("variable-length quantity longer than 4 bytes in ") + what);
  }
  std::string tag(std::size_t limit) {
    need(4, limit, "chunk header");
    std::string t(reinterpret_cast<const char*>(&m_bytes[m_pos]), 4);
    m_pos += 4;
    return t;
  }
  void skip(std::size_t n) { m_pos += n; }
  std::span<const std::uint8_t> take(std::size_t n, std::size_t limit, const char* what) {
    need(n, limit, what);
    auto s = m_bytes.subspan(m_pos, n);
    m_pos += n;
    return s;
  }

 private:
  std::span<const std::uint8_t> m_bytes;
  std::string m_source;
  std::size_t m_pos = 0;
  int m_track = -1;
};

int dataBytesFor(std::uint8_t status) {
  switch (status & 0xF0) {
    case 0xC0:
    case 0xD0:
      return 1;
    default:
      return 2;
  }
}

Track parseTrack(Reader& r, std::size_t end) {
  Track track;
  std::uint32_t tick = 0;
  std::uint8_t running = 0;
  bool ended = false;
  while (!r.atEnd(end)) {
    if (ended) r.fail("data after the end-of-track event");
    const std::uint32_t delta = r.varlen(end, "delta time");
    tick += delta;
    std::uint8_t status = r.u8(end, "event status");
    Event ev;
    ev.tick = tick;
    if (status == 0xFF) {
      const std::uint8_t type = r.u8(end, "meta event type");
      const std::uint32_t len = r.varlen(end, "meta event length");
      auto payload = r.take(len, end, "meta event data");
      ev.metaType = type;
      ev.data.assign(payload.begin(), payload.end());
      switch (type) {
        case 0x2F:
          ev.kind = EventKind::kEndOfTrack;
          ended = true;
          break;
        case 0x51:
          if (len != 3) r.fail("tempo meta event has length " + std::to_string(len) + ", not 3");
          ev.kind = EventKind::kTempo;
          ev.value = (payload[0] << 16) | (payload[1] << 8) | payload[2];
          if (ev.value == 0) r.fail("tempo of 0 microseconds per quarter note");
          break;
        case 0x58:
          if (len < 2) r.fail("time signature meta event shorter than 2 bytes");
          if (payload[0] == 0 || payload[1] > 6) r.fail("time signature out of range");
          ev.kind = EventKind::kTimeSignature;
          ev.a = payload[0];
          ev.b = payload[1];
          break;
        case 0x03:
          ev.kind = EventKind::kTrackName;
          if (track.name.empty()) track.name.assign(payload.begin(), payload.end());
          break;
        case 0x04:
          ev.kind = EventKind::kInstrumentName;
          if (track.instrumentName.empty()) track.instrumentName.assign(payload.begin(), payload.end());
          break;
        default:
          ev.kind = EventKind::kOtherMeta;
      }
      // Meta events cancel running status (SMF 1.0 recommends it; most writers rely on it).
      running = 0;
    } else if (status == 0xF0 || status == 0xF7) {
      const std::uint32_t len = r.varlen(end, "sysex length");
      auto payload = r.take(len, end, "sysex data");
      ev.kind = EventKind::kSysEx;
      ev.data.assign(payload.begin(), payload.end());
      running = 0;
    } else if (status >= 0xF1) {
      r.fail("status byte 0x" + [&] {
        std::ostringstream os;
        os << std::hex << int(status);
        return os.str();
      }() + " is not allowed in a MIDI file");
    } else {
      std::uint8_t first;
      if (status < 0x80) {
        if (running == 0) r.fail("data byte without a status byte (running status not set)");
        first = status;
        status = running;
      } else {
        running = status;
        first = r.u8(end, "channel message");
      }
      if (first & 0x80) r.fail("data byte with the high bit set in a channel message");
      std::uint8_t second = 0;
      if (dataBytesFor(status) == 2) {
        second = r.u8(end, "channel message");
        if (second & 0x80) r.fail("data byte with the high bit set in a channel message");
      }
      ev.channel = status & 0x0F;
      ev.a = first;
      ev.b = second;
      switch (status & 0xF0) {
        case 0x80: ev.kind = EventKind::kNoteOff; break;
        case 0x90: ev.kind = second == 0 ? EventKind::kNoteOff : EventKind::kNoteOn; break;
        case 0xA0: ev.kind = EventKind::kPolyPressure; break;
        case 0xB0: ev.kind = EventKind::kControlChange; break;
        case 0xC0:
          ev.kind = EventKind::kProgramChange;
          if (track.program < 0 && ev.channel != 9) track.program = first;
          break;
        case 0xD0: ev.kind = EventKind::kChannelPressure; break;
        case 0xE0:
          ev.kind = EventKind::kPitchBend;
          ev.value = ((second << 7) | first) - 8192;
          break;
      }
    }
    track.events.push_back(std::move(ev));
  }
  return track;
}


}  // namespace

bool Track::hasChannel(int channel) const {
  return std::any_of(events.begin(), events.end(), [&](const Event& e) {
    return e.kind <= EventKind::kPitchBend && e.channel == channel;
  });
}

bool Track::playsDrums() const {
  if (notes.empty()) return false;
  const auto drums = std::count_if(notes.begin(), notes.end(), [](const Note& n) { return n.channel == 9; });
  return 2 * static_cast<std::size_t>(drums) > notes.size();
}

TempoMap::TempoMap(int ticksPerQuarter, std::vector<TempoPoint> points)
    : m_tpq(ticksPerQuarter), m_points(std::move(points)) {
  if (m_points.empty() || m_points.front().tick != 0)
    m_points.insert(m_points.begin(), TempoPoint{0, 0.0, 500000});
  m_points.front().seconds = 0.0;
  for (std::size_t i = 1; i < m_points.size(); ++i) {
    const auto& p = m_points[i - 1];
    m_points[i].seconds =
        p.seconds + (m_points[i].tick - p.tick) * (p.usPerQuarter * 1e-6 / m_tpq);
  }
}

TempoMap TempoMap::smpte(double ticksPerSecond) {
  // 120 bpm: one beat = 0.5 s; choose tpq so that one tick keeps its SMPTE length.
  const int tpq = std::max(1, static_cast<int>(std::lround(ticksPerSecond * 0.5)));
  return TempoMap(tpq, {TempoPoint{0, 0.0, static_cast<std::uint32_t>(std::lround(tpq / ticksPerSecond * 1e6))}});
}

double TempoMap::tickToSeconds(double tick) const {
  auto it = std::upper_bound(m_points.begin(), m_points.end(), tick,
                             [](double t, const TempoPoint& p) { return t < p.tick; });
  const TempoPoint& p = *std::prev(it);
  return p.seconds + (tick - p.tick) * (p.usPerQuarter * 1e-6 / m_tpq);
}

double TempoMap::secondsToTick(double seconds) const {
  auto it = std::upper_bound(m_points.begin(), m_points.end(), seconds,
                             [](double s, const TempoPoint& p) { return s < p.seconds; });
  const TempoPoint& p = it == m_points.begin() ? m_points.front() : *std::prev(it);
  return p.tick + (seconds - p.seconds) / (p.usPerQuarter * 1e-6 / m_tpq);
}

double TempoMap::bpmAtSeconds(double seconds) const {
  auto it = std::upper_bound(m_points.begin(), m_points.end(), seconds,
                             [](double s, const TempoPoint& p) { return s < p.seconds; });
  const TempoPoint& p = it == m_points.begin() ? m_points.front() : *std::prev(it);
  return 60e6 / p.usPerQuarter;
}

double File::barAtBeats(double beats) const {
  double bar = 1.0;
  for (std::size_t i = 0; i < timeSignatures.size(); ++i) {
    const auto& ts = timeSignatures[i];
    const double beatsPerBar = ts.numerator * 4.0 / ts.denominator;
    const double segEnd = i + 1 < timeSignatures.size() ? timeSignatures[i + 1].beats : 1e300;
    if (beats < segEnd) return bar + (beats - ts.beats) / beatsPerBar;
    // A time signature change starts a new bar: an incomplete bar before it counts as a bar.
    bar += std::ceil((segEnd - ts.beats) / beatsPerBar - 1e-6);
  }
  return bar;
}

std::pair<int, double> File::barBeatAtSeconds(double seconds) const {
  const double beats = tempo.secondsToBeats(std::max(0.0, seconds));
  const int bar = static_cast<int>(std::floor(barAtBeats(beats) + 1e-9));
  const double start = beatsAtBar(bar);
  int denominator = 4;
  for (const auto& ts : timeSignatures)
    if (ts.beats <= beats + 1e-9) denominator = ts.denominator;
  return {bar, 1.0 + std::max(0.0, beats - start) * denominator / 4.0};
}

double File::beatsAtBar(double barNumber) const {
  double bar = 1.0;
  for (std::size_t i = 0; i < timeSignatures.size(); ++i) {
    const auto& ts = timeSignatures[i];
    const double beatsPerBar = ts.numerator * 4.0 / ts.denominator;
    const double segEnd = i + 1 < timeSignatures.size() ? timeSignatures[i + 1].beats : 1e300;
    const double barsInSeg = std::ceil((segEnd - ts.beats) / beatsPerBar - 1e-6);
    if (barNumber < bar + barsInSeg) return ts.beats + (barNumber - bar) * beatsPerBar;
    bar += barsInSeg;
  }
  return 0.0;
}

void finalize(File& f) {
  std::vector<TempoPoint> tempo;
  std::vector<std::pair<std::uint32_t, std::pair<int, int>>> sigs;
  for (const auto& t : f.tracks)
    for (const auto& e : t.events) {
      if (e.kind == EventKind::kTempo)
        tempo.push_back({e.tick, 0.0, static_cast<std::uint32_t>(e.value)});
      if (e.kind == EventKind::kTimeSignature) sigs.push_back({e.tick, {e.a, 1 << e.b}});
    }
  std::stable_sort(tempo.begin(), tempo.end(),
                   [](const TempoPoint& a, const TempoPoint& b) { return a.tick < b.tick; });
  // Several tempo events at one tick: the last one wins.
  std::vector<TempoPoint> unique;
  for (const auto& p : tempo) {
    if (!unique.empty() && unique.back().tick == p.tick) unique.back() = p;
    else unique.push_back(p);
  }
  if (f.format != -1) f.tempo = TempoMap(f.ticksPerQuarter, unique);

  std::stable_sort(sigs.begin(), sigs.end(), [](auto& a, auto& b) { return a.first < b.first; });
  f.timeSignatures.clear();
  for (const auto& [tick, ts] : sigs) {
    TimeSignature s{tick, double(tick) / f.ticksPerQuarter, ts.first, ts.second};
    if (!f.timeSignatures.empty() && f.timeSignatures.back().tick == tick) f.timeSignatures.back() = s;
    else f.timeSignatures.push_back(s);
  }
  if (f.timeSignatures.empty() || f.timeSignatures.front().tick != 0)
    f.timeSignatures.insert(f.timeSignatures.begin(), TimeSignature{});

  f.durationSeconds = 0.0;
  for (std::size_t ti = 0; ti < f.tracks.size(); ++ti) {
    Track& t = f.tracks[ti];
    t.notes.clear();
    std::map<int, std::deque<std::size_t>> open;  // (channel << 8 | pitch) -> note indices
    bool pedal[16] = {};
    std::vector<std::size_t> held[16];             // notes released while the pedal was down
    for (auto& e : t.events) {
      e.seconds = f.tempo.tickToSeconds(e.tick);
      e.beats = double(e.tick) / f.ticksPerQuarter;
      f.durationSeconds = std::max(f.durationSeconds, e.seconds);
      const int key = (e.channel << 8) | e.a;
      if (e.kind == EventKind::kNoteOn) {
        Note n;
        n.track = static_cast<int>(ti);
        n.channel = e.channel;
        n.pitch = e.a;
        n.velocity = e.b;
        n.onTick = e.tick;
        n.onSeconds = e.seconds;
        n.onBeats = e.beats;
        open[key].push_back(t.notes.size());
        t.notes.push_back(n);
      } else if (e.kind == EventKind::kNoteOff) {
        auto it = open.find(key);
        if (it == open.end() || it->second.empty()) continue;  // stray note-off: ignored
        Note& n = t.notes[it->second.front()];
        it->second.pop_front();
        n.offTick = e.tick;
        n.offSeconds = e.seconds;
        n.offBeats = e.beats;
        n.soundingOffSeconds = e.seconds;
        if (pedal[e.channel]) held[e.channel].push_back(&n - t.notes.data());
      } else if (e.kind == EventKind::kControlChange && e.a == 64) {
        const bool down = e.b >= 64;
        if (pedal[e.channel] && !down) {
          for (auto idx : held[e.channel]) t.notes[idx].soundingOffSeconds = e.seconds;
          held[e.channel].clear();
        }
        pedal[e.channel] = down;
      }
    }
    // Notes never released end with the track.
    const std::uint32_t endTick = t.events.empty() ? 0 : t.events.back().tick;
    for (auto& [key, q] : open)
      for (auto idx : q) {
        Note& n = t.notes[idx];
        n.offTick = endTick;
        n.offSeconds = f.tempo.tickToSeconds(endTick);
        n.offBeats = double(endTick) / f.ticksPerQuarter;
        n.soundingOffSeconds = n.offSeconds;
      }
    std::stable_sort(t.notes.begin(), t.notes.end(),
                     [](const Note& a, const Note& b) { return a.onTick < b.onTick; });
    for (const auto& n : t.notes) f.durationSeconds = std::max(f.durationSeconds, n.soundingOffSeconds);
  }
}

File parse(std::span<const std::uint8_t> bytes, const std::string& source) {
  Reader r(bytes, source);
  const std::size_t n = bytes.size();
  if (n < 14 || r.tag(n) != "MThd") {
    throw Error(source + ": not a Standard MIDI File (no 'MThd' header)");
  }
  const std::uint32_t hlen = r.be(4, n, "header length");
  if (hlen < 6) r.fail("header chunk length " + std::to_string(hlen) + " is shorter than 6");
  const std::size_t hend = r.pos() + hlen;
  if (hend > n) r.fail("header chunk runs past the end of the file");
  File f;
  f.format = static_cast<int>(r.be(2, hend, "header"));
  const std::uint32_t ntracks = r.be(2, hend, "header");
  const std::uint32_t division = r.be(2, hend, "header");
  r.skip(hend - r.pos());
  if (f.format == 2) throw Error(source + ": MIDI format 2 (independent sequences) is not supported");
  if (f.format != 0 && f.format != 1)
    r.fail("unknown MIDI format " + std::to_string(f.format));
  if (ntracks == 0) r.fail("header declares no tracks");
  if (f.format == 0 && ntracks != 1)
    r.fail("format 0 file declares " + std::to_string(ntracks) + " tracks (must be 1)");
  double smpteTicksPerSecond = 0.0;
  if (division & 0x8000) {
    const int fps = -static_cast<std::int8_t>(division >> 8);
    const int tpf = division & 0xFF;
    if ((fps != 24 && fps != 25 && fps != 29 && fps != 30) || tpf == 0)
      r.fail("invalid SMPTE division");
    smpteTicksPerSecond = (fps == 29 ? 29.97 : fps) * tpf;
  } else {
    if (division == 0) r.fail("division of 0 ticks per quarter note");
    f.ticksPerQuarter = static_cast<int>(division);
  }

  while (r.pos() + 8 <= n && f.tracks.size() < ntracks) {
    const std::string tag = r.tag(n);
    const std::uint32_t len = r.be(4, n, "chunk length");
    const std::size_t end = r.pos() + len;
    if (end > n)
      r.fail("chunk '" + tag + "' declares " + std::to_string(len) + " bytes but only " +
             std::to_string(n - r.pos()) + " remain");
    if (tag != "MTrk") {  // unknown chunks are skipped, as the standard asks
      r.skip(len);
      continue;
    }
    r.setTrack(static_cast<int>(f.tracks.size()));
    f.tracks.push_back(parseTrack(r, end));
    r.setTrack(-1);
  }
  if (f.tracks.size() != ntracks)
    r.fail("header declares " + std::to_string(ntracks) + " tracks but the file holds " +
           std::to_string(f.tracks.size()));

  if (smpteTicksPerSecond > 0) {
    f.tempo = TempoMap::smpte(smpteTicksPerSecond);
    f.ticksPerQuarter = f.tempo.ticksPerQuarter();
    // Tempo events do not apply to SMPTE time; drop them from the map.
    f.format = -1;
    finalize(f);
    f.format = f.tracks.size() == 1 ? 0 : 1;
  } else {
    finalize(f);
  }
  return f;
}

File read(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open MIDI file");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse(bytes, path.string());
}

namespace {
void putBe(std::vector<std::uint8_t>& out, std::uint32_t v, int n) {
  for (int i = n - 1; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void putVarlen(std::vector<std::uint8_t>& out, std::uint32_t v) {
  std::uint8_t buf[5];
  int n = 0;
  buf[n++] = v & 0x7F;
  while ((v >>= 7) != 0) buf[n++] = 0x80 | (v & 0x7F);
  while (n > 0) out.push_back(buf[--n]);
}
}  // namespace

std::vector<std::uint8_t> serialize(const File& f) {
  std::vector<std::uint8_t> out = {'M', 'T', 'h', 'd'};
  putBe(out, 6, 4);
  putBe(out, f.tracks.size() == 1 ? 0 : 1, 2);
  putBe(out, static_cast<std::uint32_t>(f.tracks.size()), 2);
  putBe(out, static_cast<std::uint32_t>(f.ticksPerQuarter), 2);
  for (const auto& t : f.tracks) {
    std::vector<std::uint8_t> body;
    std::uint32_t last = 0;
    bool ended = false;
    for (const auto& e : t.events) {
      putVarlen(body, e.tick - last);
      last = e.tick;
      const std::uint8_t ch = e.channel & 0x0F;
      switch (e.kind) {
        case EventKind::kNoteOff: body.insert(body.end(), {std::uint8_t(0x80 | ch), e.a, e.b}); break;
        case EventKind::kNoteOn: body.insert(body.end(), {std::uint8_t(0x90 | ch), e.a, e.b}); break;
        case EventKind::kPolyPressure: body.insert(body.end(), {std::uint8_t(0xA0 | ch), e.a, e.b}); break;
        case EventKind::kControlChange: body.insert(body.end(), {std::uint8_t(0xB0 | ch), e.a, e.b}); break;
        case EventKind::kProgramChange: body.insert(body.end(), {std::uint8_t(0xC0 | ch), e.a}); break;
        case EventKind::kChannelPressure: body.insert(body.end(), {std::uint8_t(0xD0 | ch), e.a}); break;
        case EventKind::kPitchBend: {
          const int v = std::clamp(e.value + 8192, 0, 16383);
          body.insert(body.end(), {std::uint8_t(0xE0 | ch), std::uint8_t(v & 0x7F), std::uint8_t(v >> 7)});
          break;
        }
        case EventKind::kSysEx:
          body.push_back(0xF0);
          putVarlen(body, static_cast<std::uint32_t>(e.data.size()));
          body.insert(body.end(), e.data.begin(), e.data.end());
          break;
        default: {  // meta
          std::uint8_t type = e.metaType;
          std::vector<std::uint8_t> data = e.data;
          if (e.kind == EventKind::kTempo) {
            type = 0x51;
            data = {std::uint8_t(e.value >> 16), std::uint8_t(e.value >> 8), std::uint8_t(e.value)};
          } else if (e.kind == EventKind::kTimeSignature) {
            type = 0x58;
            if (data.size() < 4) data = {e.a, e.b, 24, 8};
          } else if (e.kind == EventKind::kTrackName) {
            type = 0x03;
          } else if (e.kind == EventKind::kEndOfTrack) {
            type = 0x2F;
            data.clear();
            ended = true;
          }
          body.insert(body.end(), {0xFF, type});
          putVarlen(body, static_cast<std::uint32_t>(data.size()));
          body.insert(body.end(), data.begin(), data.end());
        }
      }
      if (ended) break;
    }
    if (!ended) body.insert(body.end(), {0x00, 0xFF, 0x2F, 0x00});
    out.insert(out.end(), {'M', 'T', 'r', 'k'});
    putBe(out, static_cast<std::uint32_t>(body.size()), 4);
    out.insert(out.end(), body.begin(), body.end());
  }
  return out;
}

void write(const std::filesystem::path& path, const File& f) {
  const auto bytes = serialize(f);
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string() + ": cannot write MIDI file");
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw Error(path.string() + ": write failed");
}

File excerpt(const File& src, double startBeats, double endBeats) {
  if (!(endBeats > startBeats) || startBeats < 0)
    throw Error("excerpt: invalid beat range [" + std::to_string(startBeats) + ", " +
                std::to_string(endBeats) + ")");
  const auto tpq = src.ticksPerQuarter;
  const auto t0 = static_cast<std::uint32_t>(std::lround(startBeats * tpq));
  const auto t1 = static_cast<std::uint32_t>(std::lround(endBeats * tpq));
  File out;
  out.format = 1;
  out.ticksPerQuarter = tpq;
  for (const auto& t : src.tracks) {
    Track nt;
    nt.name = t.name;
    std::vector<Event> prelude;       // state in force at t0
    std::map<int, Event> lastState;   // (kind, channel, controller) -> event
    std::map<int, int> sounding;      // (channel << 8 | pitch) -> count
    std::vector<Event> body;
    for (const auto& e : t.events) {
      if (e.kind == EventKind::kEndOfTrack) continue;
      if (e.tick < t0) {
        int key = -1;
        switch (e.kind) {
          case EventKind::kTempo: key = 1 << 20; break;
          case EventKind::kTimeSignature: key = 2 << 20; break;
          case EventKind::kProgramChange: key = (3 << 20) | e.channel; break;
          case EventKind::kPitchBend: key = (4 << 20) | e.channel; break;
          case EventKind::kControlChange: key = (5 << 20) | (e.channel << 8) | e.a; break;
          case EventKind::kTrackName: case EventKind::kInstrumentName: key = (6 << 20) | e.metaType; break;
          default: break;
        }
        if (key >= 0) lastState[key] = e;
        continue;
      }
      if (e.tick >= t1) break;
      Event c = e;
      c.tick = e.tick - t0;
      const int key = (e.channel << 8) | e.a;
      if (e.kind == EventKind::kNoteOn) ++sounding[key];
      if (e.kind == EventKind::kNoteOff) {
        auto it = sounding.find(key);
        if (it == sounding.end() || it->second == 0) continue;  // its note-on was before t0
        --it->second;
      }
      body.push_back(std::move(c));
    }
    for (auto& [key, e] : lastState) {
      Event c = e;
      c.tick = 0;
      prelude.push_back(c);
    }
    nt.events = prelude;
    nt.events.insert(nt.events.end(), body.begin(), body.end());
    for (const auto& [key, count] : sounding)
      for (int i = 0; i < count; ++i) {
        Event off;
        off.tick = t1 - t0;
        off.kind = EventKind::kNoteOff;
        off.channel = static_cast<std::uint8_t>(key >> 8);
        off.a = static_cast<std::uint8_t>(key & 0xFF);
        nt.events.push_back(off);
      }
    Event eot;
    eot.kind = EventKind::kEndOfTrack;
    eot.metaType = 0x2F;
    eot.tick = t1 - t0;
    nt.events.push_back(eot);
    std::stable_sort(nt.events.begin(), nt.events.end(),
                     [](const Event& a, const Event& b) { return a.tick < b.tick; });
    for (const auto& e : nt.events)
      if (e.kind == EventKind::kProgramChange && nt.program < 0 && e.channel != 9) nt.program = e.a;
    out.tracks.push_back(std::move(nt));
  }
  finalize(out);
  return out;
}

File repeat(const File& src, int times) {
  if (times < 1 || times > 1000) throw Error("repeat: times must be in [1, 1000], got " + std::to_string(times));
  std::uint32_t length = 0;
  for (const auto& t : src.tracks)
    for (const auto& e : t.events) length = std::max(length, e.tick);
  if (length == 0) throw Error("repeat: the file has no length");
  if (std::uint64_t(length) * std::uint64_t(times) > 0xFFFFFFF) throw Error("repeat: the result would be too long");
  File out = src;
  for (std::size_t ti = 0; ti < src.tracks.size(); ++ti) {
    auto& events = out.tracks[ti].events;
    events.clear();
    for (int k = 0; k < times; ++k)
      for (const auto& e : src.tracks[ti].events) {
        if (e.kind == EventKind::kEndOfTrack) continue;
        Event c = e;
        c.tick = e.tick + static_cast<std::uint32_t>(k) * length;
        events.push_back(c);
      }
    Event eot;
    eot.kind = EventKind::kEndOfTrack;
    eot.metaType = 0x2F;
    eot.tick = length * static_cast<std::uint32_t>(times);
    events.push_back(eot);
  }
  finalize(out);
  return out;
}

const char* gmProgramName(int p) {
  static constexpr const char* kNames[128] = {
      "Acoustic Grand Piano", "Bright Acoustic Piano", "Electric Grand Piano", "Honky-tonk Piano",
      "Electric Piano 1", "Electric Piano 2", "Harpsichord", "Clavinet", "Celesta", "Glockenspiel",
      "Music Box", "Vibraphone", "Marimba", "Xylophone", "Tubular Bells", "Dulcimer",
      "Drawbar Organ", "Percussive Organ", "Rock Organ", "Church Organ", "Reed Organ", "Accordion",
      "Harmonica", "Tango Accordion", "Acoustic Guitar (nylon)", "Acoustic Guitar (steel)",
      "Electric Guitar (jazz)", "Electric Guitar (clean)", "Electric Guitar (muted)",
      "Overdriven Guitar", "Distortion Guitar", "Guitar Harmonics", "Acoustic Bass",
      "Electric Bass (finger)", "Electric Bass (pick)", "Fretless Bass", "Slap Bass 1",
      "Slap Bass 2", "Synth Bass 1", "Synth Bass 2", "Violin", "Viola", "Cello", "Contrabass",
      "Tremolo Strings", "Pizzicato Strings", "Orchestral Harp", "Timpani", "String Ensemble 1",
      "String Ensemble 2", "Synth Strings 1", "Synth Strings 2", "Choir Aahs", "Voice Oohs",
      "Synth Voice", "Orchestra Hit", "Trumpet", "Trombone", "Tuba", "Muted Trumpet",
      "French Horn", "Brass Section", "Synth Brass 1", "Synth Brass 2", "Soprano Sax", "Alto Sax",
      "Tenor Sax", "Baritone Sax", "Oboe", "English Horn", "Bassoon", "Clarinet", "Piccolo",
      "Flute", "Recorder", "Pan Flute", "Blown Bottle", "Shakuhachi", "Whistle", "Ocarina",
      "Lead 1 (square)", "Lead 2 (sawtooth)", "Lead 3 (calliope)", "Lead 4 (chiff)",
      "Lead 5 (charang)", "Lead 6 (voice)", "Lead 7 (fifths)", "Lead 8 (bass + lead)",
      "Pad 1 (new age)", "Pad 2 (warm)", "Pad 3 (polysynth)", "Pad 4 (choir)", "Pad 5 (bowed)",
      "Pad 6 (metallic)", "Pad 7 (halo)", "Pad 8 (sweep)", "FX 1 (rain)", "FX 2 (soundtrack)",
      "FX 3 (crystal)", "FX 4 (atmosphere)", "FX 5 (brightness)", "FX 6 (goblins)",
      "FX 7 (echoes)", "FX 8 (sci-fi)", "Sitar", "Banjo", "Shamisen", "Koto", "Kalimba",
      "Bagpipe", "Fiddle", "Shanai", "Tinkle Bell", "Agogo", "Steel Drums", "Woodblock",
      "Taiko Drum", "Melodic Tom", "Synth Drum", "Reverse Cymbal", "Guitar Fret Noise",
      "Breath Noise", "Seashore", "Bird Tweet", "Telephone Ring", "Helicopter", "Applause",
      "Gunshot"};
  return p >= 0 && p < 128 ? kNames[p] : "(none)";
}

int channelBytes(const Event& e, std::uint8_t out[3]) noexcept {
  static const std::uint8_t status[] = {0x80, 0x90, 0xA0, 0xB0, 0xC0, 0xD0, 0xE0};
  if (e.kind > EventKind::kPitchBend) return 0;
  out[0] = static_cast<std::uint8_t>(status[static_cast<int>(e.kind)] | (e.channel & 0x0F));
  if (e.kind == EventKind::kPitchBend) {
    const int v = std::clamp(e.value + 8192, 0, 16383);
    out[1] = static_cast<std::uint8_t>(v & 0x7F);
    out[2] = static_cast<std::uint8_t>(v >> 7);
    return 3;
  }
  out[1] = e.a & 0x7F;
  out[2] = e.b & 0x7F;
  return e.kind == EventKind::kProgramChange || e.kind == EventKind::kChannelPressure ? 2 : 3;
}

}  // namespace duet::midi
