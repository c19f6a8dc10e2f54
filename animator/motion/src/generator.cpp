#include "animator/motion/generator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>

#include "common/error.hpp"

namespace animator::motion {
using duet::midi::EventKind;

int stringForPitch(int key) { return key < 62 ? 0 : key < 69 ? 1 : key < 76 ? 2 : 3; }

std::vector<BowNote> bowNotes(const duet::midi::File& f, int track) {
  std::vector<BowNote> out;
  if (track < 0 || track >= static_cast<int>(f.tracks.size())) return out;
  std::map<int, std::size_t> open;  // key -> index in out
  // A slur (CC 68, the legato switch, held) joins each note to the one before it under the same
  // slur: the first note under it still begins a stroke.
  bool legato = false, previousUnderLegato = false;
  for (const auto& e : f.tracks[static_cast<std::size_t>(track)].events) {
    if (e.kind == EventKind::kControlChange && e.a == 68) {
      legato = e.b >= 64;
      if (!legato) previousUnderLegato = false;
    }
    const bool on = e.kind == EventKind::kNoteOn && e.b > 0;
    const bool off = e.kind == EventKind::kNoteOff || (e.kind == EventKind::kNoteOn && e.b == 0);
    if (on) {
      out.push_back({e.seconds, e.seconds, e.a, e.b, legato && previousUnderLegato});
      previousUnderLegato = legato;
      open[e.a] = out.size() - 1;
    } else if (off) {
      if (auto it = open.find(e.a); it != open.end()) {
        out[it->second].end = e.seconds;
        open.erase(it);
      }
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const BowNote& a, const BowNote& b) { return a.start < b.start; });
  std::vector<BowNote> merged;
  for (const auto& n : out) {
    if (!merged.empty() && n.start - merged.back().start < 0.01) {
      auto& m = merged.back();
      m.end = std::max(m.end, n.end);
      m.key = std::max(m.key, n.key);
      m.velocity = std::max(m.velocity, n.velocity);
    } else {
      merged.push_back(n);
    }
  }
  return merged;
}

BeatGrid BeatGrid::of(const duet::midi::File& f) {
  BeatGrid g;
  const double end = f.durationSeconds + 2;
  for (double b = 0;; b += 1) {
    const double s = f.tempo.beatsToSeconds(b);
    if (s > end) break;
    g.beats.push_back(s);
  }
  for (double bar = 1;; bar += 1) {
    const double s = f.tempo.beatsToSeconds(f.beatsAtBar(bar));
    if (s > end || (!g.bars.empty() && s <= g.bars.back())) break;
    g.bars.push_back(s);
  }
  return g;
}

BeatGrid BeatGrid::regular(double beatSeconds, int beatsPerBar, double untilS) {
  BeatGrid g;
  for (int k = 0; k * beatSeconds <= untilS; ++k) {
    g.beats.push_back(k * beatSeconds);
    if (k % beatsPerBar == 0) g.bars.push_back(k * beatSeconds);
  }
  return g;
}

void fields(duet::config::Visitor& r, GeneratorConfig& c) {
  r.number("fps", c.fps, {1, 240}, "frames per second of the pose sequence (`--fps` on `duet motion`)");
  r.number("slurMaxGapSeconds", c.slurMaxGapSeconds, {0, 1}, "short notes this close (or overlapping) share a stroke (a slur group)");
  r.number("slurMaxNoteSeconds", c.slurMaxNoteSeconds, {0, 10}, "... if each is at most this long");
  r.integer("slurMaxNotes", c.slurMaxNotes, 1, 64, "... and at most this many in a group");
  r.number("slurMaxSeconds", c.slurMaxSeconds, {0, 30}, "... lasting at most this long together (notes marked slurred by CC 68 join regardless, up "
          "to 4× this)");
  r.number("bowSpeed", c.bowSpeed, {0.01, 20}, "bow travel per second of sound at mezzo-forte, in bow units (the whole bow is 2: frog −1 "
          "to tip +1)");
  r.number("dynamicsRange", c.dynamicsRange, {0, 1.5}, "the speed scales by `1 − range/2 + range · velocity/127`: louder, more bow");
  r.number("minStroke", c.minStroke, {0.01, 2}, "the shortest stroke (bow units)");
  r.number("restLiftSeconds", c.restLiftSeconds, {0, 10}, "rests at least this long lift the bow off the string");
  r.number("liftMetres", c.liftMetres, {0, 0.3}, "how far the bow hand rises in a lift");
  r.number("neckShiftMetres", c.neckShiftMetres, {0, 0.3}, "the left hand's travel along the neck from first position to the highest");
  r.number("swayMetres", c.swayMetres, {0, 0.2}, "the upper body's lean with the phrase");
  r.number("phraseBars", c.phraseBars, {0.25, 64}, "one lean to each side per this many bars");
  r.number("nodMetres", c.nodMetres, {0, 0.1}, "the head's nod on each beat");
  r.number("breathSeconds", c.breathSeconds, {1, 20}, "a breath every this long (the chest and shoulders rise and fall)");
  r.number("breathMetres", c.breathMetres, {0, 0.05}, "the chest's rise with a breath in a rest (half of it while playing)");
  r.number("headTiltMetres", c.headTiltMetres, {0, 0.1}, "the head down and toward the violin (onto the chin rest) while playing");
  r.number("restIdleSeconds", c.restIdleSeconds, {0.2, 60}, "a rest this long lifts the head off the chin rest and shifts the weight ...");
  r.number("restRampSeconds", c.restRampSeconds, {0.05, 5}, "... eased in and out over this");
  r.number("weightShiftMetres", c.weightShiftMetres, {0, 0.1}, "the hips' sway from foot to foot in a long rest");
  r.number("weightShiftSeconds", c.weightShiftSeconds, {1, 60}, "one weight shift to each side takes this long");
  r.number("crossingSeconds", c.crossingSeconds, {0.001, 1}, "time constant of a string crossing (the bow arm's height per string)");
  r.number("shiftSeconds", c.shiftSeconds, {0.001, 1}, "time constant of a left-hand shift");
}

void readConfig(duet::config::Reader& r, GeneratorConfig& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const GeneratorConfig& c) { return duet::config::write(c); }

std::vector<Stroke> planStrokes(const std::vector<BowNote>& notes, const GeneratorConfig& cfg) {
  std::vector<Stroke> strokes;
  double pos = -0.9;  // the first stroke is a down-bow from near the frog
  bool down = true;
  std::size_t i = 0;
  while (i < notes.size()) {
    // The group: this note and the ones slurred to it.
    std::size_t j = i;
    double velocity = notes[i].velocity;
    while (j + 1 < notes.size()) {
      const auto& prev = notes[j];
      const auto& next = notes[j + 1];
      const bool marked = next.slurred;
      const bool legatoShort = next.start - prev.end <= cfg.slurMaxGapSeconds &&
                               prev.end - prev.start <= cfg.slurMaxNoteSeconds &&
                               next.end - next.start <= cfg.slurMaxNoteSeconds &&
                               static_cast<int>(j + 2 - i) <= cfg.slurMaxNotes &&
                               next.end - notes[i].start <= cfg.slurMaxSeconds;
      if (!marked && !legatoShort) break;
      if (marked && next.end - notes[i].start > 4 * std::max(cfg.slurMaxSeconds, 1.0)) break;  // no bow lasts that long
      ++j;
      velocity = std::max(velocity, double(next.velocity));
    }
    Stroke s;
    s.firstNote = i;
    s.lastNote = j;
    s.start = notes[i].start;
    s.end = std::max(notes[j].end, s.start + 1e-3);
    double sounding = 0;
    for (std::size_t k = i; k <= j; ++k) sounding += std::max(0.0, notes[k].end - notes[k].start);
    const double dynamics = 1 - cfg.dynamicsRange / 2 + cfg.dynamicsRange * std::clamp(velocity, 0.0, 127.0) / 127;
    double length = std::clamp(sounding * cfg.bowSpeed * dynamics, cfg.minStroke, 2.0);
    const double room = down ? 1 - pos : pos + 1;
    length = std::min(length, room);  // bow distribution: never past the frog or the tip
    s.from = pos;
    s.to = down ? pos + length : pos - length;
    strokes.push_back(s);
    pos = s.to;
    down = !down;
    i = j + 1;
  }
  return strokes;
}

namespace {
double ease(double a) {
  a = std::clamp(a, 0.0, 1.0);
  return a * a * (3 - 2 * a);
}
// Where in a sorted grid t lies: index of the last line <= t and the fraction to the next.
double gridPhase(const std::vector<double>& lines, double t, double fallbackPeriod) {
  if (lines.empty()) return t / fallbackPeriod;
  const auto it = std::upper_bound(lines.begin(), lines.end(), t);
  if (it == lines.begin()) return (t - lines.front()) / fallbackPeriod;
  const auto k = static_cast<std::size_t>(it - lines.begin() - 1);
  const double span = k + 1 < lines.size() ? lines[k + 1] - lines[k] : (k > 0 ? lines[k] - lines[k - 1] : fallbackPeriod);
  return double(k) + (t - lines[k]) / std::max(span, 1e-6);
}
}  // namespace

GeneratedMotion generateMotion(const std::vector<BowNote>& notes, const BeatGrid& grid, const GeneratorConfig& cfg) {
  if (!(cfg.fps > 0)) throw duet::Error("motion generator: fps must be > 0");
  GeneratedMotion out;
  out.strokes = planStrokes(notes, cfg);
  const double last = notes.empty() ? 0.0 : std::max_element(notes.begin(), notes.end(), [](const BowNote& a, const BowNote& b) {
                                              return a.end < b.end;
                                            })->end;
  const auto frames = static_cast<std::size_t>(std::ceil((last + 1.0) * cfg.fps)) + 1;
  static constexpr std::array<double, 4> kWristTilt{0.06, 0.03, 0.0, -0.03};  // G D A E: the arm higher on lower strings
  static constexpr std::array<int, 4> kOpenString{55, 62, 69, 76};
  const Eigen::Vector3d scroll = playingPose(0)[kLWrist];
  const Eigen::Vector3d alongNeck = (Eigen::Vector3d(0.10, 1.42, 0.08) - scroll).normalized();

  double tilt = notes.empty() ? 0.0 : kWristTilt[static_cast<std::size_t>(stringForPitch(notes.front().key))];
  double shift = 0;
  std::size_t stroke = 0, note = 0;
  const double dt = 1.0 / cfg.fps;
  // A long rest's share at t: 1 inside a rest of restIdleSeconds or more (before the first note
  // and after the last too), eased over restRampSeconds from its ends; 0 while playing.
  std::vector<std::pair<double, double>> rests;  // long rests: [start, end)
  {
    double lastEnd = -1e9;
    for (const auto& n : notes) {
      if (n.start - lastEnd >= cfg.restIdleSeconds) rests.emplace_back(lastEnd, n.start);
      lastEnd = std::max(lastEnd, n.end);
    }
    rests.emplace_back(notes.empty() ? -1e9 : lastEnd, 1e18);
  }
  std::size_t restIndex = 0;
  auto restAt = [&](double t) {
    while (restIndex + 1 < rests.size() && rests[restIndex].second <= t) ++restIndex;
    const auto [a, b] = rests[restIndex];
    if (t < a || t >= b) return 0.0;
    return std::min(ease((t - a) / cfg.restRampSeconds), ease((b - t) / cfg.restRampSeconds));
  };
  // One-pole smoothing per frame of string crossings and left-hand shifts.
  const double crossing = 1 - std::exp(-dt / cfg.crossingSeconds), shifting = 1 - std::exp(-dt / cfg.shiftSeconds);
  for (std::size_t k = 0; k < frames; ++k) {
    const double t = static_cast<double>(k) * dt;
    // The bow: inside a stroke, eased from its start to its end; between strokes, held.
    while (stroke + 1 < out.strokes.size() && out.strokes[stroke + 1].start <= t) ++stroke;
    double bow = out.strokes.empty() ? -0.9 : out.strokes.front().from;
    double lift = 0;
    if (!out.strokes.empty() && t >= out.strokes.front().start) {
      const auto& s = out.strokes[stroke];
      bow = s.from + (s.to - s.from) * ease((t - s.start) / (s.end - s.start));
      // A rest after this stroke: the bow lifts off the string and comes back for the next.
      const double nextStart = stroke + 1 < out.strokes.size() ? out.strokes[stroke + 1].start : s.end + 1e9;
      const double gap = nextStart - s.end;
      if (t > s.end && gap >= cfg.restLiftSeconds) {
        const double ramp = std::min(0.12, gap / 3);
        lift = cfg.liftMetres * std::min(ease((t - s.end) / ramp), ease((nextStart - t) / ramp));
      }
    } else if (!out.strokes.empty()) {
      // Before the first note: the bow comes down onto the string.
      const double ramp = std::min(0.12, out.strokes.front().start / 3 + 1e-9);
      lift = cfg.liftMetres * ease((out.strokes.front().start - t) / ramp);
    }
    // The note being played (or the last begun; before the first, the first).
    while (note + 1 < notes.size() && notes[note + 1].start <= t) ++note;
    const int string = notes.empty() ? 2 : stringForPitch(notes[note].key);
    const double velocity = notes.empty() ? 64 : notes[note].velocity;
    tilt += crossing * (kWristTilt[static_cast<std::size_t>(string)] - tilt);
    const int semis = notes.empty() ? 0 : notes[note].key - kOpenString[static_cast<std::size_t>(string)];
    const double shiftTarget = std::clamp((semis - 5) / 12.0, 0.0, 1.0) * cfg.neckShiftMetres;
    shift += shifting * (shiftTarget - shift);

    PoseFrame f = playingPose(bow);
    f[kRWrist].y() += tilt + lift;
    f[kRElbow].y() += 1.5 * tilt + 0.5 * lift;
    f[kLWrist] += shift * alongNeck;
    f[kLElbow] += 0.5 * shift * alongNeck;
    // The body: a lean with the phrase, a nod on each beat, both larger when louder. Not the
    // bow hand: it moves with the bow alone.
    const double loud = 0.7 + 0.6 * std::clamp(velocity, 0.0, 127.0) / 127;
    const double phrase = gridPhase(grid.bars, t, 2.0) / cfg.phraseBars;
    const double beat = gridPhase(grid.beats, t, 0.5);
    const double lean = cfg.swayMetres * loud * std::sin(2 * std::numbers::pi * phrase);
    const double nod = cfg.nodMetres * loud * 0.5 * (1 + std::cos(2 * std::numbers::pi * beat));
    for (int j : {kSpine, kThorax, kNeck, kHead, kLShoulder, kRShoulder, kLElbow, kLWrist}) {
      const double w = j == kSpine ? 0.4 : j == kThorax ? 0.7 : 1.0;
      f[static_cast<std::size_t>(j)].x() += w * lean;
    }
    f[kHead].y() -= nod;
    f[kNeck].y() -= 0.6 * nod;
    f[kHead].z() += 0.5 * nod;
    // Idle: how far into a long rest this frame is (0 playing, 1 resting), the breath, the
    // head on or off the chin rest, the weight from foot to foot.
    const double rest = restAt(t);
    const double breath = cfg.breathMetres * (0.5 + 0.5 * rest) * 0.5 * (1 - std::cos(2 * std::numbers::pi * t / cfg.breathSeconds));
    for (int j : {kThorax, kNeck, kHead, kLShoulder, kRShoulder}) f[static_cast<std::size_t>(j)].y() += breath;
    f[kThorax].z() += 0.4 * breath;
    const double headTilt = cfg.headTiltMetres * (1 - rest);
    f[kHead] += headTilt * Eigen::Vector3d(0.85, -0.5, 0.0);  // toward the performer's left (the violin) and down
    const double weight = cfg.weightShiftMetres * rest * std::sin(2 * std::numbers::pi * t / cfg.weightShiftSeconds);
    for (int j : {kHips, kRHip, kLHip, kSpine}) f[static_cast<std::size_t>(j)].x() += weight;
    for (int j : {kThorax, kNeck, kHead, kLShoulder, kRShoulder}) f[static_cast<std::size_t>(j)].x() += 0.5 * weight;
    out.poses.times.push_back(t);
    out.poses.frames.push_back(f);
    out.strings.push_back(string);
    out.bow.push_back(bow);
  }
  return out;
}

GeneratedMotion generateMotion(const duet::midi::File& f, int violinTrack, const GeneratorConfig& cfg) {
  return generateMotion(bowNotes(f, violinTrack), BeatGrid::of(f), cfg);
}

}  // namespace animator::motion
