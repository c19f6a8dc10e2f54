#pragma once
// Standard MIDI File reader and writer.
//
// Reads format 0 and 1 files (format 2 is rejected): tempo maps, running status, note-on with
// velocity 0 as note-off, sustain pedal (CC 64), SMPTE or metrical division. Every note and event
// carries its time in ticks, seconds and beats (quarter notes). A corrupt file raises duet::Error
// naming the file, track and byte offset; nothing is guessed.
//
// Example: a 480-tpq file with tempo 500000 us/quarter (120 bpm) then 1000000 (60 bpm) at tick
// 960: tick 1440 is beat 3.0 and 1.0 s + 1.0 s = 2.0 s.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace duet::midi {

enum class EventKind : std::uint8_t {
  kNoteOff,
  kNoteOn,            // velocity > 0 (velocity 0 is stored as kNoteOff)
  kPolyPressure,
  kControlChange,
  kProgramChange,
  kChannelPressure,
  kPitchBend,         // value: -8192 .. 8191
  kTempo,             // value: microseconds per quarter note
  kTimeSignature,     // a = numerator, b = denominator (as a power of two exponent)
  kTrackName,
  kInstrumentName,
  kOtherMeta,
  kSysEx,
  kEndOfTrack,
};

struct Event {
  std::uint32_t tick = 0;
  double seconds = 0.0;
  double beats = 0.0;
  EventKind kind = EventKind::kOtherMeta;
  std::uint8_t channel = 0;  // 0..15 for channel messages
  std::uint8_t a = 0;        // note / controller / program / numerator
  std::uint8_t b = 0;        // velocity / controller value / denominator exponent
  std::int32_t value = 0;    // pitch bend or tempo
  std::uint8_t metaType = 0; // for meta events
  std::vector<std::uint8_t> data;  // meta text / sysex payload (raw)
};

struct Note {
  int track = 0;
  std::uint8_t channel = 0;
  std::uint8_t pitch = 0;
  std::uint8_t velocity = 0;
  std::uint32_t onTick = 0, offTick = 0;
  double onSeconds = 0, offSeconds = 0;
  double onBeats = 0, offBeats = 0;
  double soundingOffSeconds = 0;  // offSeconds extended by a held sustain pedal
};

struct Track {
  std::string name;            // from the first track-name meta event, or ""
  std::string instrumentName;  // from the first instrument-name meta event, or ""
  int program = -1;            // first program change on the track (GM 0..127), -1 if none
  std::vector<Event> events;   // in file order (sorted by tick)
  std::vector<Note> notes;     // paired on/off, sorted by onset
  bool hasChannel(int channel) const;  // any channel message (setup messages too) on it
  // A drum track by its notes: most of them on GM channel 10 (index 9). Setup messages do not
  // count: performance files reset all 16 channels, channel 10 included, on every track.
  bool playsDrums() const;
};

struct TempoPoint {
  std::uint32_t tick = 0;
  double seconds = 0.0;
  std::uint32_t usPerQuarter = 500000;
};

// Maps ticks <-> seconds <-> beats for one file. Piecewise linear in seconds per segment.
class TempoMap {
 public:
  TempoMap() = default;
  TempoMap(int ticksPerQuarter, std::vector<TempoPoint> points);  // points sorted by tick
  // For SMPTE division: a fixed rate, beats counted at 120 bpm.
  static TempoMap smpte(double ticksPerSecond);

  double tickToSeconds(double tick) const;
  double secondsToTick(double seconds) const;
  double secondsToBeats(double seconds) const { return secondsToTick(seconds) / m_tpq; }
  double beatsToSeconds(double beats) const { return tickToSeconds(beats * m_tpq); }
  double bpmAtSeconds(double seconds) const;
  int ticksPerQuarter() const { return m_tpq; }
  const std::vector<TempoPoint>& points() const { return m_points; }

 private:
  int m_tpq = 480;
  std::vector<TempoPoint> m_points{TempoPoint{}};
};

struct TimeSignature {
  std::uint32_t tick = 0;
  double beats = 0;
  int numerator = 4;
  int denominator = 4;
};

struct File {
  int format = 1;
  int ticksPerQuarter = 480;  // metrical division; for SMPTE files the derived equivalent
  std::vector<Track> tracks;
  TempoMap tempo;
  std::vector<TimeSignature> timeSignatures;  // at least one (4/4 at 0 if none in the file)
  double durationSeconds = 0.0;               // last event or note end

  // Bar (1-based) and beat within the bar for a beat position, from the time signatures.
  double barAtBeats(double beats) const;
  double beatsAtBar(double bar) const;  // inverse of barAtBeats (bar 1 = beat 0)
  // Bar (1-based) and beat within it (1-based, fractional, in the time signature's unit) at a
  // time in seconds: 2.5 s into a 4/4 piece at 120 bpm is bar 2, beat 2.0.
  std::pair<int, double> barBeatAtSeconds(double seconds) const;
};

// Throws duet::Error with file name, track and offset on any malformed content.
File read(const std::filesystem::path& path);
File parse(std::span<const std::uint8_t> bytes, const std::string& sourceName = "<memory>");

// Writes a format-1 file (one chunk per track, tempo and time signatures in track 0's events
// as they are). Ticks are taken from the events; seconds and beats are ignored.
std::vector<std::uint8_t> serialize(const File& file);
void write(const std::filesystem::path& path, const File& file);

// A self-contained excerpt [startBeats, endBeats): the tempo, time signature, programs and
// controller values in force at the start are restated at tick 0, notes sounding at the end are
// cut there, and every track keeps its name.
File excerpt(const File& file, double startBeats, double endBeats);
// The file played `times` times in a row (each repeat restates its tempo and programs). Its
// length is the latest end-of-track, as excerpt() writes it.
File repeat(const File& file, int times);

// Re-derives seconds, beats, notes and the tempo map from the events' ticks.
void finalize(File& file);

const char* gmProgramName(int program);

// A channel event as MIDI bytes (status with channel, then data): returns 2 or 3, or 0 for
// anything else (meta events, sysex). Pitch bend takes `value` (-8192 .. 8191).
int channelBytes(const Event& e, std::uint8_t out[3]) noexcept;  // "Violin" for 40, "Acoustic Grand Piano" for 0

}  // namespace duet::midi
