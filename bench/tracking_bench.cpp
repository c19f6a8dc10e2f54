// Tracking benchmark: renders its own cases (tempo regimes, soundfont mismatch, room, noise,
// lead-in, restart, skip) from the repository's demo piece and from generated pieces, and, when
// ../shared/data exists, from other Beethoven sonata excerpts and real pianists' performance
// pairs (ASAP). Runs the same Tracker core as duet-tracker, offline, and prints per case:
// mean / median / p95 absolute error in ms of live time, % of frames within 50 and 100 ms,
// bars to lock on, the real-time factor and per-frame compute p50 / p99; for jumps, the seconds
// until the tracker is back and until the features alone name the new place (the ceiling).
//
// Error: how far the reported rehearsal position is from the truth, converted to live time by
// the local slope of the truth (d rehearsal / d live), sampled causally (every frame's report).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/cli.hpp"
#include "common/error.hpp"
#include "duet/prepare.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "duet_midi.hpp"
#include "animator/score_player.hpp"
#include "animator/synth/performer.hpp"
#include "plot/plot.hpp"
#include "tracker/io/runner.hpp"
#include "recorded_piano.hpp"
#include "tracker/alignment.hpp"
#include "tracker/dtw.hpp"
#include "tracker/tracker.hpp"
#include "tracker/transcriber.hpp"

namespace fs = std::filesystem;
using namespace duet;

namespace {

constexpr int kRate = 22050;

// Truth as segments: in [liveStart, liveEnd) the rehearsal position is map(live).
struct Segment {
  double liveStart, liveEnd;
  MonotoneMap map;  // live -> rehearsal seconds
  // |reported - true rehearsal position| at live time t, in ms of live time (the truth's local
  // slope over +-0.5 s converts rehearsal seconds to live seconds).
  double errorMs(double t, double rehearsalS) const {
    const double lo = std::max(liveStart, t - 0.5), hi = std::min(liveEnd, t + 0.5);
    const double slope = std::max(0.2, (map(hi) - map(lo)) / std::max(1e-3, hi - lo));
    return std::abs(rehearsalS - map(t)) / slope * 1000.0;
  }
};
struct Truth {
  std::vector<Segment> segments;
  std::function<double(double)> barAt;  // live -> bar number (fractional), for lock-on in bars
  const Segment* at(double t) const {
    for (const auto& s : segments)
      if (t >= s.liveStart && t < s.liveEnd) return &s;
    return nullptr;
  }
};

// The violin in a closed loop: the animator's performer plays the violin part where the
// tracker's own packets put it, and its sound (dry, `gain` as the open-loop leak's) is added to
// the microphone's next frame, so the leak carries the tracker's errors as it does on stage.
struct LoopViolin {
  std::vector<animator::ScoreEvent> events;
  fs::path soundfont;
  double gain = 0;
};

struct Case {
  std::string name;
  std::string piece;
  std::vector<float> live;  // mono at kRate
  Truth truth;
  std::shared_ptr<LoopViolin> loop;  // null: none
};

struct Result {
  std::string name;
  double mean = 0, median = 0, p95 = 0, w50 = 0, w100 = 0, lockBars = -1, lockBarsMusic = -1, rtf = 0, p50us = 0,
         p99us = 0;
  // Within 100 ms in the score's time: the reported rehearsal position through the bundle's own
  // alignment (duet prepare's) against the exact score time; what the violin plays to. NaN: the
  // rehearsal's exact timing is not known at every frame (ASAP).
  double w100score = std::numeric_limits<double>::quiet_NaN();
  // Jumps (a restart, a skip): seconds from the piano's first note in each later segment until the error
  // stays within 100 ms for 2 s, the worst over segments; -1: never; NaN: the take has no jump.
  double backS = std::numeric_limits<double>::quiet_NaN();
  double backMusicS = std::numeric_limits<double>::quiet_NaN();  // backS counted from the jump, not the piano
  // Seconds until the features name the new place: an offline matcher that knows when the jump
  // came but not where it went (the live features since the jump against the whole rehearsal,
  // live-synchronous DTW, free start and end, the trackers' steps) has its best end within
  // 0.5 s of the truth, and keeps it there for 2 s. While the features cannot tell the new place
  // from its copies elsewhere in the piece, no tracker that listens can: the jump's ceiling.
  // (Within 0.5 s, not 100 ms: a raw path's end lags on a held note, which the tempo model
  // covers; the question here is which place, not how precisely.)
  double ceilBackS = std::numeric_limits<double>::quiet_NaN();
  // Where the violin sounds: the animator's follower (default config) fed this run's packets,
  // against the exact score time, in live ms (> 0: behind the pianist): its signed median and
  // the share within 50 ms. What the violin's notes get, as the position columns are what the
  // packets say. NaN: no exact score time (ASAP).
  double violinLagMs = std::numeric_limits<double>::quiet_NaN();
  double violinW50 = std::numeric_limits<double>::quiet_NaN();
  std::size_t scored = 0;
};

// Seconds from `seg`'s start until the best end of a live-synchronous subsequence DTW of the
// live frames since then against every rehearsal frame stays within 0.5 s for 2 s (-1: not
// within 10 s). Each live frame moves the path 0-3 rehearsal frames and adds one local cost;
// steps other than 1 cost 0.05 (0, 2) and 0.1 (3), as around 1x in OnlineDtw.
double jumpCeiling(const Segment& seg, const std::vector<double>& liveT, const std::vector<float>& live, const tracker::Piece& piece) {
  const auto cols = static_cast<std::size_t>(piece.rehearsal.cols);
  const std::size_t rows = piece.rehearsal.rows;
  const double hop = piece.features.hopSeconds();
  std::size_t i0 = 0;
  while (i0 < liveT.size() && liveT[i0] < seg.liveStart) ++i0;
  std::vector<double> prev(rows), cur(rows);
  double runStart = -1;
  for (std::size_t i = i0; i < liveT.size() && liveT[i] < std::min(seg.liveEnd - 0.5, seg.liveStart + 10.0); ++i) {
    const float* f = &live[i * cols];
    std::size_t best = 0;
    for (std::size_t j = 0; j < rows; ++j) {
      const double c = tracker::frameCost(f, piece.rehearsal.row(j), static_cast<int>(cols));
      double from = 0;  // the first frame: a free start
      if (i > i0) {
        from = prev[j] + 0.05;
        if (j >= 1) from = std::min(from, prev[j - 1]);
        if (j >= 2) from = std::min(from, prev[j - 2] + 0.05);
        if (j >= 3) from = std::min(from, prev[j - 3] + 0.1);
      }
      cur[j] = c + from;
      if (cur[j] < cur[best]) best = j;
    }
    std::swap(prev, cur);
    if (seg.errorMs(liveT[i], double(best + 1) * hop) > 500) {
      runStart = -1;
      continue;
    }
    if (runStart < 0) runStart = liveT[i];
    if (liveT[i] - runStart >= 2.0) return runStart - seg.liveStart;
  }
  return -1;
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

std::vector<float> toMono(const audio::Buffer& b) { return audio::resample(audio::mixToMono(b), b.sampleRate, kRate); }

// ---- pieces ---------------------------------------------------------------------------------

struct Piece {
  std::string name;
  midi::File score;
  std::vector<int> pianoTracks;
  int violinTrack = -1;  // the score's violin part (program 40), -1 if none
  fs::path bundle;
  MonotoneMap rehearsalToRef;  // rehearsal seconds -> reference seconds (exact, from its render)
  bool rehearsalTimingKnown = true;  // ASAP: only when its notes pair with the score's
};

tracker::FeatureConfig g_features;
tracker::AlignmentConfig g_alignment;  // the bundles' (duet prepare's) alignment
fs::path g_work;


// How the bundle is made: from a rehearsal (dry, or in a small room), or from the score alone
// (`duet prepare` without --rehearsal: the reference piano is the rehearsal).
// kRecordedRoom: a piano recorded note by note (bench/pianos' Salamander grand), in a small room:
// the bundle's alignment of the rehearsal to the FluidR3 reference is then a real alignment.
enum class Rehearsal { kDry, kSmallRoom, kRecordedRoom, kNone };

Piece preparePiece(const std::string& name, const midi::File& score, const fs::path& work, const std::string& rehearsalCurve,
                   Rehearsal kind = Rehearsal::kDry) {
  Piece p;
  p.name = name;
  p.score = score;
  for (std::size_t i = 0; i < score.tracks.size(); ++i)
    if (score.tracks[i].program == 40 && !score.tracks[i].notes.empty()) p.violinTrack = static_cast<int>(i);
  std::vector<std::string> warnings;
  p.pianoTracks = [&] {
    for (std::size_t i = 0; i < score.tracks.size(); ++i)
      if (score.tracks[i].program == 40) {
        std::vector<int> t;
        for (std::size_t k = 0; k < score.tracks.size(); ++k)
          if (k != i && !score.tracks[k].notes.empty()) t.push_back(static_cast<int>(k));
        return t;
      }
    std::vector<int> t;
    for (std::size_t k = 0; k < score.tracks.size(); ++k)
      if (!score.tracks[k].notes.empty()) t.push_back(static_cast<int>(k));
    return t;
  }();
  const fs::path dir = work / (name + (kind == Rehearsal::kSmallRoom      ? "-room"
                                       : kind == Rehearsal::kRecordedRoom ? "-recorded"
                                       : kind == Rehearsal::kNone         ? "-score"
                                                                          : ""));
  fs::create_directories(dir);
  midi::write(dir / "score.mid", score);
  tools::RenderOptions ro;
  ro.tracks = p.pianoTracks;
  ro.soundfont = animator::synth::resolveSoundfont("fluid");
  tools::PrepareOptions po;
  if (kind == Rehearsal::kNone) {
    p.rehearsalToRef = MonotoneMap({{0.0, 0.0}, {1e6, 1e6}});
  } else {
    ro.curve = TempoCurve::parse(rehearsalCurve, "rehearsal");
    tools::RenderOptions rro = ro;
    if (kind == Rehearsal::kRecordedRoom) rro.soundfont = bench::pianoSound(work, "recorded:salamander");
    auto reh = tools::renderMidi(score, rro);
    if (kind == Rehearsal::kSmallRoom || kind == Rehearsal::kRecordedRoom) {
      tools::RoomOptions room;
      room.rt60Seconds = 0.4;
      room.noiseDb = -60;
      room.seed = 5;
      tools::applyRoom(reh.audio, room);
    }
    audio::write(dir / "rehearsal.wav", reh.audio);
    p.rehearsalToRef = reh.liveToReference;
    po.rehearsal = dir / "rehearsal.wav";
  }
  po.midi = dir / "score.mid";
  po.out = dir / "bundle";
  po.soundfont = ro.soundfont;
  po.roles.pianoTracks = p.pianoTracks;
  po.roles.violinTrack = p.violinTrack;  // as a user's bundle: the tracker knows the violin part
  po.features = g_features;
  po.alignment = g_alignment;
  tools::prepare(po, {});
  p.bundle = po.out;
  return p;
}

struct LiveSpec {
  std::string curve = "beat,ratio\n0,1\n";
  std::string soundfont = "timgm";
  double rt60 = 0.6, noiseDb = -60, leadIn = 2.0;
  bool tuningLeadIn = false;             // noise and an A4 tuning tone during the lead-in
  // The virtual violin from the loudspeakers into the tracker's microphone: the score's violin
  // part at the live timing (what the animator plays when it follows well), this many dB under
  // the piano's RMS, before the room. NaN: none.
  double violinLeakDb = std::nan("");
  std::vector<std::pair<double, double>> barSegments;  // bar ranges played in order; empty: all
  bool closedLoop = false;  // the leak follows the tracker's own packets (LoopViolin), not the truth
};

// The concert cases' live piano as played (csound's, or MuseScore's when it is missing).
std::string g_concertPiano;

Case renderScoreCase(const std::string& name, const Piece& p, const LiveSpec& s) {
  Case c;
  c.name = name;
  c.piece = p.name;
  tools::RenderOptions ro;
  ro.tracks = p.pianoTracks;
  ro.soundfont = bench::pianoSound(g_work, s.soundfont);
  ro.curve = TempoCurve::parse(s.curve, name);
  ro.tailSeconds = 0.5;
  std::vector<std::pair<double, double>> segs = s.barSegments;
  if (segs.empty()) segs.push_back({1.0, p.score.barAtBeats(p.score.tempo.secondsToBeats(p.score.durationSeconds)) + 1});
  audio::Buffer all{44100, 2, {}};
  all.samples.assign(static_cast<std::size_t>(s.leadIn * 44100) * 2, 0.0f);
  std::vector<float> violin;  // the leak, interleaved like `all`
  std::vector<std::tuple<double, double, MonotoneMap, double>> pieces;  // live0, live1, live->ref, beat0
  for (const auto& [b0, b1] : segs) {
    const double beat0 = p.score.beatsAtBar(b0), beat1 = p.score.beatsAtBar(b1);
    const auto ex = midi::excerpt(p.score, beat0, std::min(beat1, p.score.tempo.secondsToBeats(p.score.durationSeconds) + 1));
    // The curve is in the full piece's beats: shift it by beat0 via a ratio table of the excerpt.
    auto r = tools::renderMidi(ex, ro);
    if (!std::isnan(s.violinLeakDb) && p.violinTrack >= 0) {
      tools::RenderOptions vo = ro;
      vo.tracks = {p.violinTrack};
      vo.soundfont = animator::synth::resolveSoundfont("fluid");
      const auto v = tools::renderMidi(ex, vo);
      violin.resize(all.samples.size(), 0.f);
      violin.insert(violin.end(), v.audio.samples.begin(), v.audio.samples.end());
    }
    const double live0 = double(all.frames()) / 44100;
    const double refOffset = p.score.tempo.beatsToSeconds(beat0);
    std::vector<std::pair<double, double>> pts;
    for (std::size_t i = 0; i < r.liveToReference.xs().size(); ++i) {
      const double refS = p.score.tempo.beatsToSeconds(beat0 + ex.tempo.secondsToBeats(r.liveToReference.ys()[i]));
      pts.emplace_back(live0 + r.liveToReference.xs()[i], refS);
    }
    (void)refOffset;
    const double musicEnd = r.liveToReference.inverse(ex.tempo.beatsToSeconds(ex.tempo.secondsToBeats(ex.durationSeconds)));
    pieces.emplace_back(live0, live0 + musicEnd, MonotoneMap(pts), beat0);
    all.samples.insert(all.samples.end(), r.audio.samples.begin(), r.audio.samples.end());
  }
  if (s.tuningLeadIn) {
    std::mt19937 rng(3);
    std::normal_distribution<float> g(0, 0.01f);
    const std::size_t n = static_cast<std::size_t>(s.leadIn * 44100);
    for (std::size_t i = 0; i < n; ++i) {
      const double t = double(i) / 44100;
      const float a4 = (t > 0.3 && t < s.leadIn - 0.4) ? 0.05f * static_cast<float>(std::sin(2 * M_PI * 440 * t)) : 0.f;
      all.samples[2 * i] += a4 + g(rng);
      all.samples[2 * i + 1] += a4 + g(rng);
    }
  }
  if (!violin.empty()) {
    violin.resize(all.samples.size(), 0.f);
    const double gain = tools::gainUnder(all.samples, violin, s.violinLeakDb);
    if (s.closedLoop) {
      c.loop = std::make_shared<LoopViolin>();
      c.loop->events = animator::ScorePlayer::eventsOf(p.score, {p.violinTrack});
      c.loop->soundfont = animator::synth::resolveSoundfont("fluid");
      c.loop->gain = gain;
    } else {
      tools::mixUnder(all.samples, violin, s.violinLeakDb);
    }
  }
  tools::RoomOptions room;
  room.rt60Seconds = s.rt60;
  room.noiseDb = s.noiseDb;
  tools::applyRoom(all, room);
  c.live = toMono(all);
  for (auto& [l0, l1, liveToRef, beat0] : pieces) {
    std::vector<std::pair<double, double>> pts;
    for (std::size_t i = 0; i < liveToRef.xs().size(); ++i)
      pts.emplace_back(liveToRef.xs()[i], p.rehearsalToRef.inverse(liveToRef.ys()[i]));
    c.truth.segments.push_back({l0, l1, MonotoneMap(pts)});
  }
  const auto segsCopy = c.truth.segments;
  const auto score = p.score;
  const auto r2ref = p.rehearsalToRef;
  c.truth.barAt = [segsCopy, score, r2ref](double t) {
    for (const auto& sg : segsCopy)
      if (t >= sg.liveStart && t < sg.liveEnd) return score.barAtBeats(score.tempo.secondsToBeats(r2ref(sg.map(t))));
    return 0.0;
  };
  return c;
}

// ASAP: two pianists' performances of one piece; beats pair one to one.
std::vector<std::pair<double, std::string>> readAnnotations(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::pair<double, std::string>> out;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    double t1, t2;
    std::string label;
    if (ls >> t1 >> t2 >> label) out.emplace_back(t1, label);
  }
  return out;
}

// Note-level truth for a performance pair. Beat annotations alone are linear between beats
// (0.5-1 s apart), and rubato inside a beat puts them tens of ms off; the notes themselves are
// exact. Each performance's notes are placed on the beat grid by its own annotations; notes of
// one pitch less than `tol` beats apart pair up in order; the pairs, grouped into chords (live
// onsets within 40 ms: the medians) and made strictly increasing in both times (longest
// increasing run), are the truth points. Returns (live, rehearsal) seconds, live without lead-in.
std::vector<std::pair<double, double>> noteTruth(const midi::File& reh, const std::vector<double>& rehBeats,
                                                 const midi::File& live, const std::vector<double>& liveBeats,
                                                 double tol = 0.3) {
  const std::size_t n = std::min(rehBeats.size(), liveBeats.size());
  if (n < 2) return {};
  auto beatMap = [n](const std::vector<double>& b) {
    std::vector<std::pair<double, double>> pts;
    for (std::size_t i = 0; i < n; ++i) pts.emplace_back(b[i], double(i));
    return MonotoneMap(pts);
  };
  const auto rm = beatMap(rehBeats), lm = beatMap(liveBeats);
  struct N { double beat, t; };
  auto byPitch = [](const midi::File& f, const MonotoneMap& m, double t0, double t1) {
    std::map<int, std::vector<N>> out;
    for (const auto& tr : f.tracks)
      for (const auto& x : tr.notes)
        if (x.onSeconds >= t0 && x.onSeconds <= t1) out[x.pitch].push_back({m(x.onSeconds), x.onSeconds});
    for (auto& [p, v] : out) std::sort(v.begin(), v.end(), [](const N& a, const N& b) { return a.beat < b.beat; });
    return out;
  };
  const auto R = byPitch(reh, rm, rehBeats.front(), rehBeats[n - 1]);
  const auto L = byPitch(live, lm, liveBeats.front(), liveBeats[n - 1]);
  std::vector<std::pair<double, double>> pairs;
  for (const auto& [pitch, lv] : L) {
    auto it = R.find(pitch);
    if (it == R.end()) continue;
    const auto& rv = it->second;
    std::size_t i = 0, k = 0;
    while (i < lv.size() && k < rv.size()) {
      const double d = lv[i].beat - rv[k].beat;
      if (std::abs(d) < tol) pairs.emplace_back(lv[i++].t, rv[k++].t);
      else if (d < 0) ++i;
      else ++k;
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<std::pair<double, double>> groups;
  for (std::size_t a = 0; a < pairs.size();) {
    std::size_t b = a;
    while (b < pairs.size() && pairs[b].first - pairs[a].first < 0.04) ++b;
    std::vector<double> lt, rt;
    for (std::size_t k = a; k < b; ++k) { lt.push_back(pairs[k].first); rt.push_back(pairs[k].second); }
    std::sort(lt.begin(), lt.end());
    std::sort(rt.begin(), rt.end());
    groups.emplace_back(lt[lt.size() / 2], rt[rt.size() / 2]);
    a = b;
  }
  // Longest strictly increasing subsequence in the rehearsal time (patience sorting).
  std::vector<std::size_t> tails, prev(groups.size(), SIZE_MAX);
  for (std::size_t i = 0; i < groups.size(); ++i) {
    auto it = std::lower_bound(tails.begin(), tails.end(), groups[i].second,
                               [&](std::size_t t, double v) { return groups[t].second < v; });
    if (it != tails.begin()) prev[i] = *(it - 1);
    if (it == tails.end()) tails.push_back(i);
    else *it = i;
  }
  std::vector<std::pair<double, double>> out;
  for (std::size_t i = tails.empty() ? SIZE_MAX : tails.back(); i != SIZE_MAX; i = prev[i]) out.push_back(groups[i]);
  std::reverse(out.begin(), out.end());
  return out;
}

Case renderAsapCase(const std::string& name, const fs::path& dir, const std::string& rehName, const std::string& liveName,
                    const fs::path& work, Piece* pieceOut) {
  const auto rehMidi = midi::read(dir / (rehName + ".mid"));
  const auto liveMidi = midi::read(dir / (liveName + ".mid"));
  const auto rehBeats = readAnnotations(dir / (rehName + "_annotations.txt"));
  const auto liveBeats = readAnnotations(dir / (liveName + "_annotations.txt"));
  // The rehearsal: performance A rendered; reference: the score MIDI.
  Piece& p = *pieceOut;
  p.name = name;
  p.score = midi::read(dir / "midi_score.mid");
  const fs::path pdir = work / name;
  fs::create_directories(pdir);
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont("fluid");
  const auto reh = tools::renderMidi(rehMidi, ro);
  audio::write(pdir / "rehearsal.wav", reh.audio);
  {
    // The rehearsal's score time, exact at its notes (noteTruth against the score's own beats),
    // linear between them, as the live side's truth is.
    std::vector<double> sb, rb;
    for (const auto& [t, l] : readAnnotations(dir / "midi_score_annotations.txt")) sb.push_back(t);
    for (const auto& [t, l] : rehBeats) rb.push_back(t);
    auto pts = noteTruth(p.score, sb, rehMidi, rb);
    if (pts.size() >= 20) {
      if (pts.front().first > 0 && pts.front().second > 0) pts.insert(pts.begin(), {0.0, 0.0});
      p.rehearsalToRef = MonotoneMap(pts);
      p.rehearsalTimingKnown = true;
    }
  }
  tools::PrepareOptions po;
  po.midi = dir / "midi_score.mid";
  po.rehearsal = pdir / "rehearsal.wav";
  po.out = pdir / "bundle";
  po.soundfont = ro.soundfont;
  po.features = g_features;
  po.alignment = g_alignment;
  tools::prepare(po, {});
  p.bundle = po.out;

  Case c;
  c.name = name;
  c.piece = name;
  tools::RenderOptions lo;
  // DUET_BENCH_ASAP_SOUNDFONT: another live piano for the pairs (a name, a file, recorded:NAME).
  const char* asapSf = std::getenv("DUET_BENCH_ASAP_SOUNDFONT");
  lo.soundfont = bench::pianoSound(g_work, asapSf && *asapSf ? asapSf : "timgm");
  lo.leadInSeconds = 2.0;
  auto live = tools::renderMidi(liveMidi, lo);
  tools::RoomOptions room;
  room.rt60Seconds = 0.7;
  room.noiseDb = -55;
  tools::applyRoom(live.audio, room);
  c.live = toMono(live.audio);
  const std::size_t n = std::min(rehBeats.size(), liveBeats.size());
  std::vector<double> downbeats, rb, lb;
  for (std::size_t i = 0; i < n; ++i) {
    rb.push_back(rehBeats[i].first);
    lb.push_back(liveBeats[i].first);
    if (liveBeats[i].second.rfind("db", 0) == 0) downbeats.push_back(liveBeats[i].first + 2.0);
  }
  std::vector<std::pair<double, double>> pts;
  for (const auto& [l, r] : noteTruth(rehMidi, rb, liveMidi, lb)) pts.emplace_back(l + 2.0, r);
  if (pts.size() < n)  // too few paired notes: fall back to the beats
    for (std::size_t i = 0; i < n; ++i) pts.emplace_back(lb[i] + 2.0, rb[i]);
  c.truth.segments.push_back({pts.front().first, pts.back().first, MonotoneMap(pts)});
  c.truth.barAt = [downbeats](double t) {
    auto it = std::upper_bound(downbeats.begin(), downbeats.end(), t);
    const std::size_t k = static_cast<std::size_t>(it - downbeats.begin());
    if (k == 0) return 0.0;
    if (k >= downbeats.size()) return double(k);
    return double(k) + (t - downbeats[k - 1]) / (downbeats[k] - downbeats[k - 1]);
  };
  return c;
}

// A generated piece: a violin line over piano chords with rests, held chords and repeats, so the
// benchmark does not only measure the demo piece.
midi::File generatedPiece(unsigned seed, int bars, double bpm) {
  std::mt19937 rng(seed);
  bench::DuetTracks d(bpm);
  auto& violin = d.violin;
  auto& piano = d.piano;
  const auto ev = bench::event;
  const int scale[] = {0, 2, 4, 5, 7, 9, 11};
  const int key = 55 + static_cast<int>(rng() % 7);
  std::uniform_int_distribution<int> degree(0, 6), pattern(0, 5);
  for (int bar = 0; bar < bars; ++bar) {
    const std::uint32_t t0 = static_cast<std::uint32_t>(bar * 4 * 480);
    const int root = key - 12 + scale[degree(rng)];
    const int kind = pattern(rng);
    std::vector<std::pair<std::uint32_t, std::uint32_t>> hits;  // (onset, length) in ticks
    if (kind == 0) hits = {{0, 1900}};                           // a held chord
    else if (kind == 1) hits = {{0, 400}, {960, 400}};           // rests between
    else if (kind == 2) for (int k = 0; k < 8; ++k) hits.push_back({std::uint32_t(k * 240), 220});
    else for (int k = 0; k < 4; ++k) hits.push_back({std::uint32_t(k * 480), 440});
    for (const auto& [on, len] : hits) {
      for (int iv : {0, 4, 7, 12}) {
        const int pitch = root + iv + (kind == 2 && iv == 12 ? 12 * (on / 240 % 2) : 0);
        piano.events.push_back(ev(t0 + on, midi::EventKind::kNoteOn, 1, pitch, 70 + static_cast<int>(rng() % 30)));
        piano.events.push_back(ev(t0 + on + len, midi::EventKind::kNoteOff, 1, pitch, 0));
      }
    }
    for (int k = 0; k < 4; ++k) {
      const int pitch = key + 12 + scale[degree(rng)];
      violin.events.push_back(ev(t0 + k * 480, midi::EventKind::kNoteOn, 0, pitch, 80));
      violin.events.push_back(ev(t0 + k * 480 + 460, midi::EventKind::kNoteOff, 0, pitch, 0));
    }
  }
  return d.finish();
}

// ---- running and scoring --------------------------------------------------------------------

Result runCase(const Case& c, const fs::path& bundleDir, const tracker::TrackerConfig& cfg, const fs::path& plotDir,
               const MonotoneMap* exactRehearsalToRef = nullptr) {
  const auto b = bundle::Bundle::open(bundleDir);
  const auto piece = tracker::Piece::load(b);
  tracker::Tracker trk(cfg, piece);
  const auto hop = static_cast<std::size_t>(trk.hopSamples());
  std::vector<double> us, errs, et, ev, scoreErrs;
  const double musicStart = c.truth.segments.front().liveStart;
  std::vector<double> lagAt;
  const auto wall0 = std::chrono::steady_clock::now();
  std::vector<double> tt, est, tru;
  // The live features and times, kept for the jumps' ceilings.
  const bool jumps = c.truth.segments.size() > 1;
  std::vector<float> liveRows;
  std::vector<double> liveT;
  std::unique_ptr<animator::synth::Synth> loopSynth;
  std::unique_ptr<animator::synth::Performer> performer;
  std::vector<float> frame(hop), stereo(2 * hop);
  const std::array<char, 17> session{"00000000000000b1"};
  animator::PositionFollower follower{animator::FollowerConfig{}};
  std::vector<double> violinErrs;
  // DUET_BENCH_FOLLOWERS="Tc:Ti,Tc:Ti,...": more followers (correctionSeconds:integralSeconds) fed
  // the same packets, each case's figures on stderr ("follower Tc:Ti case lag w50").
  std::vector<std::pair<std::string, animator::PositionFollower>> extra;
  std::vector<std::vector<double>> extraErrs;
  if (const char* list = std::getenv("DUET_BENCH_FOLLOWERS")) {
    std::string spec(list);
    for (std::size_t at = 0; at < spec.size();) {
      const auto end = std::min(spec.find(',', at), spec.size());
      const std::string one = spec.substr(at, end - at);
      animator::FollowerConfig fc;
      if (std::sscanf(one.c_str(), "%lf:%lf", &fc.correctionSeconds, &fc.integralSeconds) == 2) {
        extra.emplace_back(one, animator::PositionFollower(fc));
        extraErrs.emplace_back();
      }
      at = end + 1;
    }
  }
  if (c.loop) {
    animator::synth::SynthConfig sc;
    sc.sampleRate = kRate;
    loopSynth = std::make_unique<animator::synth::Synth>(sc, c.loop->soundfont);
    performer = std::make_unique<animator::synth::Performer>(animator::FollowerConfig{}, animator::ScorePlayerConfig{},
                                                             c.loop->events, *loopSynth);
  }
  for (std::size_t pos = 0; pos + hop <= c.live.size(); pos += hop) {
    const float* in = &c.live[pos];
    if (performer) {
      performer->renderBlock(double(pos) / kRate, stereo.data(), static_cast<int>(hop));
      for (std::size_t i = 0; i < hop; ++i)
        frame[i] = c.live[pos + i] + static_cast<float>(c.loop->gain * 0.5 * (stereo[2 * i] + stereo[2 * i + 1]));
      in = frame.data();
    }
    const auto t0 = std::chrono::steady_clock::now();
    const auto& e = trk.process(in);
    if (performer) performer->onPacket(tracker::io::toPacket(e, session, static_cast<std::uint64_t>(e.frame) + 1));
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    if (jumps) {
      liveRows.insert(liveRows.end(), trk.lastFeatures(), trk.lastFeatures() + piece.rehearsal.cols);
      liveT.push_back(e.liveS);
    }
    const Segment* s = c.truth.at(e.liveS);
    if (std::getenv("DUET_BENCH_DEBUG") && e.frame % std::atoi(std::getenv("DUET_BENCH_DEBUG")) == 0) {
      const auto rows = piece.rehearsal.rows;
      auto costAt = [&](double sec) {
        const auto j = static_cast<std::size_t>(std::clamp(sec / 0.02 - 1, 0.0, double(rows - 1)));
        return tracker::frameCost(trk.lastFeatures(), piece.rehearsal.row(j), static_cast<int>(piece.rehearsal.cols));
      };
      std::fprintf(stderr, "t=%.2f truth=%.3f out=%.3f chosen=%d cost=%.3f d(truth)=%.3f d(out)=%.3f det=%.3f mf=%zu/%zu lvl=%.0f tempo=%.3f w=%.2f |",
                   e.liveS, s ? s->map(e.liveS) : -1.0, e.rehearsalS, e.chosen, e.cost, s ? costAt(s->map(e.liveS)) : -1.0,
                   costAt(e.rehearsalS),
                   trk.detector().cost(), trk.detector().matchFrames(), trk.detector().templateLength(), e.levelDb,
                   e.tempoRatio, trk.lastOnsetWeight());
      for (int i = 0; i < trk.trackerCount(); ++i)
        if (trk.odtw(i).started()) std::fprintf(stderr, " [%d] %.2f c=%.3f", i, (trk.odtw(i).position() + 1) * 0.02, trk.odtw(i).recentCost());
      auto candidates = [](const tracker::RoughEstimator& scan) {
        for (const auto& k : scan.candidates()) std::fprintf(stderr, " %.2f/%.3f", (k.rehearsalFrame + 1) * 0.02, k.cost);
      };
      std::fprintf(stderr, " | est");
      candidates(trk.estimator());
      std::fprintf(stderr, " | short");
      candidates(trk.shortEstimator());
      std::fprintf(stderr, " | anchor %.2f", trk.anchorFrame() < 0 ? -1.0 : trk.anchorFrame() * 0.02);
      candidates(trk.anchoredEstimator());
      std::fprintf(stderr, "\n");
    }
    const auto packet = tracker::io::toPacket(e, session, static_cast<std::uint64_t>(e.frame) + 1);
    follower.onPacket(packet);
    const auto heard = follower.at(e.liveS);
    std::vector<animator::PositionFollower::Output> extraHeard;
    for (auto& [name, f] : extra) {
      f.onPacket(packet);
      extraHeard.push_back(f.at(e.liveS));
    }
    if (!s) continue;
    if (e.liveS > s->liveEnd - 0.5) continue;
    const double r = s->map(e.liveS);
    if (exactRehearsalToRef && heard.playing) {
      const double lo = std::max(s->liveStart, e.liveS - 0.5), hi = std::min(s->liveEnd, e.liveS + 0.5);
      const auto& x = *exactRehearsalToRef;
      const double slope = std::max(0.2, (x(s->map(hi)) - x(s->map(lo))) / std::max(1e-3, hi - lo));
      violinErrs.push_back((x(r) - heard.refS) / slope * 1000.0);
      for (std::size_t k = 0; k < extra.size(); ++k)
        if (extraHeard[k].playing) extraErrs[k].push_back((x(r) - extraHeard[k].refS) / slope * 1000.0);
    }
    const double err = e.state == tracker::State::kWaiting ? 1e9 : s->errorMs(e.liveS, e.rehearsalS);
    tt.push_back(e.liveS);
    est.push_back(e.rehearsalS);
    tru.push_back(r);
    lagAt.push_back(err);
    if (e.state == tracker::State::kWaiting) continue;
    errs.push_back(err);
    if (exactRehearsalToRef) {
      const double lo = std::max(s->liveStart, e.liveS - 0.5), hi = std::min(s->liveEnd, e.liveS + 0.5);
      const auto& x = *exactRehearsalToRef;
      const double slope = std::max(0.2, (x(s->map(hi)) - x(s->map(lo))) / std::max(1e-3, hi - lo));
      scoreErrs.push_back(std::abs(piece.rehearsalToReference(e.rehearsalS) - x(r)) / slope * 1000.0);
    }
    et.push_back(e.liveS);
    ev.push_back(std::min(err, 1000.0) * (e.rehearsalS < r ? 1 : -1));
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  // Diagnostics: offline ceilings (full DTW over the whole take) of the features, and of
  // basic-pitch's note / onset activations side by side (DUET_BENCH_BASICPITCH).
  const double hs = piece.features.hopSeconds();
  auto ceiling = [&](const char* what, const std::vector<float>& live, std::size_t n, const float* ref, std::size_t m,
                     int dims) {
    const auto path = tracker::multiscaleDtw(live.data(), n, ref, m, dims);
    std::vector<double> sum(n, 0), cnt(n, 0), oe;
    for (auto [i, j] : path.points) { sum[std::size_t(i)] += j; cnt[std::size_t(i)] += 1; }
    for (std::size_t i = 0; i < n; ++i) {
      const double t = (i + 1) * hs;
      const Segment* s = c.truth.at(t);
      if (!s || cnt[i] == 0 || t > s->liveEnd - 0.5) continue;
      oe.push_back(s->errorMs(t, (sum[i] / cnt[i] + 1) * hs));
    }
    std::fprintf(stderr, "offline DTW ceiling %-10s %s: median %.0f ms, within 100 ms %.1f%%\n", what, c.name.c_str(),
                 pct(oe, 0.5),
                 100.0 * std::count_if(oe.begin(), oe.end(), [](double e) { return e <= 100; }) / std::max<std::size_t>(1, oe.size()));
  };
  if (std::getenv("DUET_BENCH_OFFLINE") || std::getenv("DUET_BENCH_BASICPITCH")) {
    tracker::FeatureExtractor fx(piece.features);
    std::size_t n = 0;
    const auto lf = fx.computeAll(c.live, &n);
    const int cols = static_cast<int>(piece.rehearsal.cols);
    const std::size_t m = piece.rehearsal.rows;
    ceiling("features", lf, n, piece.rehearsal.data.data(), m, cols);
    if (std::getenv("DUET_BENCH_BASICPITCH")) {
      static const auto model = tracker::TranscriberModel::shared(tracker::TranscriberModel::defaultDir());
      tracker::NoteTranscriber tr(model);
      const auto t0 = std::chrono::steady_clock::now();
      // DUET_BENCH_BASICPITCH=L,H: the live side as a streaming front end would see it (L frames
      // of look-ahead, blocks of H frames); the reference (prepared offline) stays whole.
      // DUET_BENCH_BASICPITCH=stream: both sides through the streaming form.
      int look = -1, block = 0;
      const std::string mode = std::getenv("DUET_BENCH_BASICPITCH");
      const bool stream = mode == "stream";
      if (std::sscanf(mode.c_str(), "%d,%d", &look, &block) != 2) look = -1;  // "1": the windowed form
      tracker::StreamingTranscriberConfig stc;
      if (const char* la = std::getenv("DUET_BENCH_BP_LOOKAHEAD")) stc.cqtLookaheadFrames = std::atoi(la);
      tracker::StreamingTranscriber st(model, stc);
      const auto la = stream      ? st.transcribe(c.live.data(), c.live.size())
                      : look >= 0 ? tr.transcribeCausal(c.live.data(), c.live.size(), look, block)
                                  : tr.transcribe(c.live.data(), c.live.size());
      const double liveSeconds = double(c.live.size()) / kRate;
      const double tSec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const auto rehMono = toMono(audio::read(bundleDir / "rehearsal.wav"));
      const auto ra = stream ? st.transcribe(rehMono.data(), rehMono.size()) : tr.transcribe(rehMono.data(), rehMono.size());
      std::fprintf(stderr, "basic-pitch: %.1f s of live audio in %.2f s (%.1fx real time)\n", liveSeconds, tSec, liveSeconds / tSec);
      // Rows on the features' frame grid (frame i: the analysis window ending at (i + 1) hops).
      const double centre = (piece.features.windowSamples / 2.0) / piece.features.sampleRate;
      auto rows = [&](const tracker::NoteActivations& a, std::size_t count, double wNote, double wOnset, double wFeat,
                      const float* feat) {
        const int dims = 2 * 89 + (wFeat > 0 ? cols : 0);
        std::vector<float> out(count * std::size_t(dims), 0.f);
        for (std::size_t i = 0; i < count; ++i) {
          float* r = &out[i * std::size_t(dims)];
          const double t = (double(i) + 1) * hs - centre;
          const double x = std::clamp(t / tracker::NoteActivations::kHopSeconds, 0.0, double(a.frames - 1));
          const auto k0 = static_cast<std::size_t>(x);
          const std::size_t k1 = std::min(k0 + 1, a.frames - 1);
          const float f = static_cast<float>(x - double(k0));
          for (int part = 0; part < 2; ++part) {
            const auto& v = part == 0 ? a.note : a.onset;
            const double w = part == 0 ? wNote : wOnset;
            float* p = r + part * 89;
            double e = 0;
            for (int k = 0; k < 88; ++k) {
              p[k] = v[k0 * 88 + std::size_t(k)] * (1 - f) + v[k1 * 88 + std::size_t(k)] * f;
              e += double(p[k]) * p[k];
            }
            p[88] = 0.05f;  // a floor: silence matches silence
            e += 0.05 * 0.05;
            const float g = static_cast<float>(std::sqrt(w / e));
            for (int k = 0; k < 89; ++k) p[k] *= g;
          }
          if (wFeat > 0)
            for (int k = 0; k < cols; ++k) r[2 * 89 + k] = static_cast<float>(std::sqrt(wFeat)) * feat[i * std::size_t(cols) + std::size_t(k)];
        }
        return std::make_pair(out, dims);
      };
      for (const auto& [what, wn, wo, wf] : std::vector<std::tuple<const char*, double, double, double>>{
               {"bp-note", 1, 0, 0}, {"bp-onset", 0, 1, 0}, {"bp-both", 0.5, 0.5, 0}, {"bp+feat", 0.25, 0.25, 0.5}}) {
        const auto [lr, dims] = rows(la, n, wn, wo, wf, lf.data());
        const auto rr = rows(ra, m, wn, wo, wf, piece.rehearsal.data.data()).first;
        ceiling(what, lr, n, rr.data(), m, dims);
      }
    }
  }
  Result res;
  res.name = c.name;
  res.scored = errs.size();
  if (!errs.empty()) {
    for (double e : errs) res.mean += e;
    res.mean /= errs.size();
    res.median = pct(errs, 0.5);
    res.p95 = pct(errs, 0.95);
    res.w50 = 100.0 * std::count_if(errs.begin(), errs.end(), [](double e) { return e <= 50; }) / errs.size();
    res.w100 = 100.0 * std::count_if(errs.begin(), errs.end(), [](double e) { return e <= 100; }) / errs.size();
    if (!scoreErrs.empty())
      res.w100score = 100.0 * std::count_if(scoreErrs.begin(), scoreErrs.end(), [](double e) { return e <= 100; }) / scoreErrs.size();
  }
  for (std::size_t k = 0; k < extra.size(); ++k) {
    const auto& v = extraErrs[k];
    if (v.empty()) continue;
    std::fprintf(stderr, "follower %s %s %.1f %.1f\n", extra[k].first.c_str(), c.name.c_str(), pct(v, 0.5),
                 100.0 * std::count_if(v.begin(), v.end(), [](double e) { return std::abs(e) <= 50; }) / v.size());
  }
  if (!violinErrs.empty()) {
    res.violinLagMs = pct(violinErrs, 0.5);
    res.violinW50 = 100.0 * std::count_if(violinErrs.begin(), violinErrs.end(), [](double e) { return std::abs(e) <= 50; }) /
                    violinErrs.size();
  }
  // Lock-on: bars from the piano's first note to the first moment after which the error stays
  // within 100 ms for 3 s (in the first segment; -1: never). The tracker hears the piano: before
  // it enters (Kreutzer b200 opens with the violin alone) it has nothing of its own to follow.
  // lockBarsMusic counts from the first note of either part.
  {
    double runStart = -1;
    res.lockBars = res.lockBarsMusic = -1;
    double pianoStart = musicStart;
    if (!piece.piano.empty()) {
      double firstRef = piece.piano.front().onSeconds;
      for (const auto& n : piece.piano) firstRef = std::min(firstRef, n.onSeconds);
      const double reh =
          exactRehearsalToRef ? exactRehearsalToRef->inverse(firstRef) : piece.rehearsalToReference.inverse(firstRef);
      pianoStart = std::max(musicStart, c.truth.segments.front().map.inverse(reh));
    }
    const auto& first = c.truth.segments.front();
    for (std::size_t i = 0; i < tt.size(); ++i) {
      if (tt[i] >= first.liveEnd - 0.5) break;
      const double err = std::abs(lagAt[i]);
      if (err > 100) {
        runStart = -1;
        continue;
      }
      if (runStart < 0) runStart = tt[i];
      if (tt[i] - runStart >= 3.0) {
        res.lockBars = std::max(0.0, c.truth.barAt(runStart) - c.truth.barAt(pianoStart));
        res.lockBarsMusic = std::max(0.0, c.truth.barAt(runStart) - c.truth.barAt(musicStart));
        if (std::getenv("DUET_BENCH_DEBUG"))
          std::fprintf(stderr, "lock: run from %.2f s, music from %.2f s, piano from %.2f s\n", runStart, musicStart,
                       pianoStart);
        break;
      }
    }
  }
  // Jumps: seconds from the piano's first note after the jump (the "first notes there":
  // the adagio's restart lands on two seconds of the piano's rests) until the error stays within
  // 100 ms for 2 s. backMusic counts from the jump itself, as before the twenty-sixth session.
  for (std::size_t k = 1; k < c.truth.segments.size(); ++k) {
    const auto& seg = c.truth.segments[k];
    double pianoFrom = seg.liveStart;
    if (!piece.piano.empty()) {
      const double r0 = seg.map(seg.liveStart) - 0.05;  // a chord on the jump's own beat counts
      double first = std::numeric_limits<double>::infinity();
      for (const auto& n : piece.piano) {
        const double reh = exactRehearsalToRef ? exactRehearsalToRef->inverse(n.onSeconds)
                                               : piece.rehearsalToReference.inverse(n.onSeconds);
        if (reh >= r0) first = std::min(first, reh);
      }
      if (std::isfinite(first)) pianoFrom = std::clamp(seg.map.inverse(first), seg.liveStart, seg.liveEnd);
    }
    double runStart = -1, back = -1, backMusic = -1;
    for (std::size_t i = 0; i < tt.size() && tt[i] < seg.liveEnd - 0.5; ++i) {
      if (tt[i] < seg.liveStart) continue;
      if (std::abs(lagAt[i]) > 100) {
        runStart = -1;
        continue;
      }
      if (runStart < 0) runStart = tt[i];
      if (tt[i] - runStart >= 2.0) {
        back = std::max(0.0, runStart - pianoFrom);
        backMusic = runStart - seg.liveStart;
        break;
      }
    }
    if (std::getenv("DUET_BENCH_DEBUG"))
      std::fprintf(stderr, "jump %zu: music from %.2f s, piano from %.2f s, back %.2f s\n", k, seg.liveStart, pianoFrom, back);
    // The worst over the take's jumps; one never recovered makes the case's figure "never" (-1).
    auto worst = [](double& acc, double v) {
      if (v < 0) acc = -1;
      else if (std::isnan(acc)) acc = v;
      else if (acc >= 0) acc = std::max(acc, v);
    };
    worst(res.backS, back);
    worst(res.backMusicS, backMusic);
    const double ceilingBack = jumpCeiling(seg, liveT, liveRows, piece);
    worst(res.ceilBackS, ceilingBack < 0 ? ceilingBack : std::max(0.0, ceilingBack - (pianoFrom - seg.liveStart)));
  }
  res.rtf = (double(c.live.size()) / kRate) / wall;
  res.p50us = pct(us, 0.5);
  res.p99us = pct(us, 0.99);
  if (!plotDir.empty()) {
    plot::Figure fig(1200, 800, c.name);
    fig.panel("live time (s)", "rehearsal (s)").line(tt, tru, plot::kGray, "truth").points(tt, est, plot::kBlue, "tracker");
    fig.panel("live time (s)", "lag (ms)").hline(100).hline(-100).hline(0, plot::kGray).yRange(-1000, 1000).points(et, ev, plot::kOrange, "lag");
    fig.save(plotDir / (c.name + ".png"));
  }
  return res;
}

// The score-based pieces: the demo excerpt, two generated pieces, and (with ../shared) two
// excerpts of the Kreutzer sonata's first movement; and the rehearsals' rubato.
std::vector<std::pair<std::string, midi::File>> benchPieces(const fs::path& shared) {
  std::vector<std::pair<std::string, midi::File>> scores = {{"demo", midi::read(DUET_SOURCE_DIR "/pieces/kreutzer-presto/score.mid")},
                                                            {"gen1", generatedPiece(1, 40, 100)},
                                                            {"gen2", generatedPiece(2, 32, 72)}};
  if (!shared.empty()) {
    const fs::path k = shared / "duet-scores/mutopia/generated-midi/BeethovenLv_O47_Violinsonata_No9_1.mid";
    if (fs::exists(k)) {
      const auto full = midi::read(k);
      scores.push_back({"kreutzer-b200", midi::excerpt(full, full.beatsAtBar(200), full.beatsAtBar(260))});
      scores.push_back({"kreutzer-adagio", midi::excerpt(full, full.beatsAtBar(5), full.beatsAtBar(19))});
    }
  }
  return scores;
}
constexpr const char* kRehearsalCurve = "beat,ratio\n0,0.95\n32,1.0\n64,0.92\n96,1.0\n";

// ---- offline alignment (--alignment) --------------------------------------------------------
//
// What `duet prepare` puts in a bundle and what `duet eval tracking` measures with: a recording
// of a piece aligned to the piece's synthesized reference (FluidR3, dry, as prepare renders it),
// scored against the exact timing (rendered pieces: every 20 ms of the music; ASAP: each
// performance note paired with the score's, noteTruth). Error = |aligned - true reference time|
// in ms of the reference. The recording's piano is the rehearsal a user records (another piano,
// a room) or a concert's piano channel (a hall, noise, the violin leaking at -6 dB).
// Variants: tracker::AlignmentConfig's transcriptionWeight, straightenSeconds and anchorThreshold,
// as triples in DUET_BENCH_ALIGN (default "0:0:0,0.5:0:0,0.75:0:0,1:0:0"), each from the same
// features and activations.
struct AlignCase {
  std::string name;
  std::vector<float> rec, ref;                   // mono, kRate
  std::vector<std::pair<double, double>> truth;  // (recording s, reference s) checkpoints
};

int runAlignment(const fs::path& work, const fs::path& shared, const std::function<bool(const std::string&)>& want,
                 const fs::path& jsonOut, const fs::path& plotDir) {
  // (transcriptionWeight, straightenSeconds, anchorThreshold), "W:S:A,W:S:A...".
  std::vector<std::array<double, 3>> variants;
  {
    const char* w = std::getenv("DUET_BENCH_ALIGN");
    std::istringstream is(w && *w ? w : "0:0:0,0.5:0:0,0.75:0:0,1:0:0");
    for (std::string x; std::getline(is, x, ',');) {
      std::array<double, 3> v{0, 0, 0};
      std::istringstream vs(x);
      std::string part;
      for (std::size_t k = 0; k < 3 && std::getline(vs, part, ':'); ++k) v[k] = std::stod(part);
      variants.push_back(v);
    }
  }
  const auto fluid = animator::synth::resolveSoundfont("fluid");
  auto render = [&](const midi::File& f, std::vector<int> tracks, const std::string& sound, const std::string& curve,
                    const tools::RoomOptions& room, tools::RenderResult* out) {
    tools::RenderOptions ro;
    ro.tracks = std::move(tracks);
    ro.soundfont = bench::pianoSound(work, sound);
    if (!curve.empty()) ro.curve = TempoCurve::parse(curve, "alignment");
    ro.tailSeconds = 1.0;
    auto r = tools::renderMidi(f, ro);
    if (room.rt60Seconds > 0 || room.noiseDb > -200) tools::applyRoom(r.audio, room);
    if (out) *out = r;
    return toMono(r.audio);
  };
  struct Sound {
    std::string name, piano;
    tools::RoomOptions room;
    double leakDb;  // NaN: no violin
  };
  tools::RoomOptions dry, small, hall;
  small.rt60Seconds = 0.4;
  small.noiseDb = -60;
  small.seed = 5;
  hall.rt60Seconds = 1.8;
  hall.noiseDb = -45;
  hall.seed = 7;
  const double none = std::nan("");
  std::string concertSf = "csound";
  try {
    bench::pianoSound(work, concertSf);
  } catch (const duet::Error&) {
    concertSf = "musescore";
  }
  const std::vector<Sound> sounds = {{"fluid-dry", "fluid", dry, none},
                                     {"salamander-room", "recorded:salamander", small, none},
                                     {"tonejs-hall", "recorded:tonejs", hall, none},
                                     {concertSf + "-hall-leak", concertSf, hall, 6.0},
                                     {"salamander-hall-leak", "recorded:salamander", hall, 6.0}};
  std::vector<AlignCase> cases;
  // Rendered pieces, at the benchmark's rehearsal rubato.
  const auto scores = benchPieces(shared);
  const std::string curve = kRehearsalCurve;
  auto add = [&](AlignCase c) {
    std::cerr << "bench: alignment case " << c.name << " (" << c.rec.size() / kRate << " s)\n";
    cases.push_back(std::move(c));
  };
  for (const auto& [name, score] : scores) {
    std::vector<int> piano, violin;
    for (std::size_t k = 0; k < score.tracks.size(); ++k)
      if (!score.tracks[k].notes.empty()) (score.tracks[k].program == 40 ? violin : piano).push_back(static_cast<int>(k));
    std::vector<float> ref;
    for (const auto& snd : sounds) {
      const std::string full = "align/" + name + "/" + snd.name;
      if (!want(full) || (!std::isnan(snd.leakDb) && violin.empty())) continue;
      if (ref.empty()) ref = render(score, piano, "fluid", "", dry, nullptr);
      AlignCase c;
      c.name = full;
      tools::RenderResult r;
      auto mono = render(score, piano, snd.piano, curve, tools::RoomOptions{}, &r);
      if (!std::isnan(snd.leakDb)) {
        tools::mixUnder(mono, render(score, violin, "fluid", curve, tools::RoomOptions{}, nullptr), snd.leakDb);
      }
      if (snd.room.rt60Seconds > 0 || snd.room.noiseDb > -200) {
        audio::Buffer b{kRate, 1, mono};
        tools::applyRoom(b, snd.room);
        mono = std::move(b.samples);
      }
      c.rec = std::move(mono);
      c.ref = ref;
      // Every 20 ms from the first note to 0.5 s before the last onset's end.
      const double endRec = r.liveToReference.inverse(score.durationSeconds) - 0.5;
      for (double t = r.liveToReference.inverse(0.0); t < endRec; t += 0.02) c.truth.emplace_back(t, r.liveToReference(t));
      add(std::move(c));
    }
  }
  // Real pianists: each ASAP rehearsal performance aligned to its score's reference.
  if (!shared.empty()) {
    const fs::path asap = shared / "piano-performances/asap-dataset";
    const std::vector<std::tuple<std::string, std::string, std::string>> perfs = {
        {"bach-848", "Bach/Prelude/bwv_848", "Denisova06M"},
        {"schubert-d899-3", "Schubert/Impromptu_op.90_D.899/3", "Hou06M"},
        {"chopin-berceuse", "Chopin/Berceuse_op_57", "LeungM07M"},
        {"beethoven-8-1", "Beethoven/Piano_Sonatas/8-1", "ChenS01"},
        {"rachmaninoff-23-4", "Rachmaninoff/Preludes_op_23/4", "ChenGuang12M"},
        {"debussy-reflets", "Debussy/Images_Book_1/1_Reflets_dans_lEau", "Kleisen11M"},
        {"mozart-12-1", "Mozart/Piano_Sonatas/12-1", "ADIG01"},
        {"beethoven-5-1", "Beethoven/Piano_Sonatas/5-1", "Colafelice02M"},
    };
    for (const auto& [name, dir, perf] : perfs) {
      const fs::path d = asap / dir;
      if (!fs::exists(d / (perf + ".mid"))) continue;
      std::vector<float> ref;
      for (const auto& snd : {sounds[0], sounds[1], sounds[2]}) {  // no violin: no leak
        const std::string full = "align/asap-" + name + "/" + snd.name;
        if (!want(full)) continue;
        const auto scoreMidi = midi::read(d / "midi_score.mid");
        const auto perfMidi = midi::read(d / (perf + ".mid"));
        if (ref.empty()) ref = render(scoreMidi, {}, "fluid", "", dry, nullptr);
        std::vector<double> sb, pb;
        for (const auto& [t, l] : readAnnotations(d / "midi_score_annotations.txt")) sb.push_back(t);
        for (const auto& [t, l] : readAnnotations(d / (perf + "_annotations.txt"))) pb.push_back(t);
        AlignCase c;
        c.name = full;
        c.rec = render(perfMidi, {}, snd.piano, "", snd.room, nullptr);
        c.ref = ref;
        c.truth = noteTruth(scoreMidi, sb, perfMidi, pb);  // (performance s, score s)
        if (c.truth.size() < 20) continue;
        add(std::move(c));
      }
    }
  }
  // Features and activations once per recording; the representations from them.
  tracker::FeatureConfig fc = g_features;
  fc.transcriptionWeight = 0;
  const auto model = tracker::TranscriberModel::shared(tracker::TranscriberModel::defaultDir());
  nlohmann::json out = nlohmann::json::array();
  std::printf("%-44s", "alignment case (median ms / % within 50 / % within 100)");
  for (const auto& [w, st, an] : variants) std::printf(" on %.2f st %.1f an %.1f", w, st, an);
  std::printf("\n");
  std::map<std::array<double, 3>, std::vector<double>> w100ByWeight;
  struct RefAnalysis {
    std::vector<float> features;
    tracker::NoteActivations act;
    std::size_t rows;
  };
  std::map<std::string, RefAnalysis> refCache;
  for (const auto& c : cases) {
    auto analyse = [&](const std::vector<float>& x, std::size_t* rows, int* dims) {
      tracker::FeatureExtractor fx(fc);
      auto f = fx.computeAll(x, rows);
      *dims = fx.dimensions();
      tracker::NoteTranscriber tr(model);
      return std::make_pair(std::move(f), tr.transcribe(x.data(), x.size()));
    };
    std::size_t nr = 0, mr = 0;
    int dims = 0;
    const auto a = analyse(c.rec, &nr, &dims);
    // The reference is one per piece: analysed once.
    const std::string piece = c.name.substr(0, c.name.rfind('/'));
    if (refCache.count(piece) == 0) {
      int d = 0;
      auto r = analyse(c.ref, &mr, &d);
      refCache.emplace(piece, RefAnalysis{std::move(r.first), std::move(r.second), mr});
    }
    const RefAnalysis& rc = refCache.at(piece);
    mr = rc.rows;
    const auto b = std::make_pair(std::cref(rc.features), std::cref(rc.act));
    std::printf("%-44s", c.name.c_str());
    nlohmann::json row = {{"case", c.name}};
    std::unique_ptr<plot::Figure> fig;
    plot::Panel* errPanel = nullptr;
    if (!plotDir.empty()) {
      fig = std::make_unique<plot::Figure>(1400, 700, c.name);
      errPanel = &fig->panel("recording (s)", "aligned - true reference time (ms)");
      errPanel->yRange(-1000, 1000).hline(100, plot::kLightGray).hline(-100, plot::kLightGray).hline(0, plot::kGray);
    }
    const std::array<plot::Color, 5> colours = {plot::kGray, plot::kBlue, plot::kOrange, plot::kGreen, plot::kRed};
    std::size_t variant = 0;
    for (const auto& [w, st, an] : variants) {
      tracker::AlignmentConfig ac;
      ac.transcriptionWeight = w;
      ac.straightenSeconds = st;
      ac.anchorThreshold = an;
      const auto fa = tracker::alignmentFrames(a.first, nr, dims, &a.second, fc, ac);
      const auto fb = tracker::alignmentFrames(b.first, mr, dims, &b.second, fc, ac);
      const auto path = tracker::alignFrames(fa, fb, fc, ac);
      const MonotoneMap map(tracker::pathToPoints(path, fc.hopSeconds(), fc.centreSeconds()));
      std::vector<double> e, xs, signedMs;
      for (const auto& [t, r] : c.truth) {
        e.push_back(std::abs(map(t) - r) * 1000);
        xs.push_back(t);
        signedMs.push_back(std::clamp((map(t) - r) * 1000, -1000.0, 1000.0));
      }
      if (errPanel) {
        char label[64];
        std::snprintf(label, sizeof label, "onsets %.2f, straighten %.1f s, anchors %.1f", w, st, an);
        errPanel->line(xs, signedMs, colours[variant % colours.size()], label);
      }
      ++variant;
      const double w50 = 100.0 * std::count_if(e.begin(), e.end(), [](double x) { return x <= 50; }) / std::max<std::size_t>(1, e.size());
      const double w100 = 100.0 * std::count_if(e.begin(), e.end(), [](double x) { return x <= 100; }) / std::max<std::size_t>(1, e.size());
      std::printf("  %5.0f %5.1f %5.1f", pct(e, 0.5), w50, w100);
      w100ByWeight[{w, st, an}].push_back(w100);
      row["w" + std::to_string(w) + "_s" + std::to_string(st) + "_a" + std::to_string(an)] = {{"median_ms", pct(e, 0.5)}, {"within_50_pct", w50}, {"within_100_pct", w100}};
    }
    std::printf("\n");
    std::fflush(stdout);
    if (fig) {
      std::string file = c.name;
      std::replace(file.begin(), file.end(), '/', '_');
      fig->save(plotDir / (file + ".png"));
    }
    out.push_back(row);
  }
  std::printf("%-44s", "mean within 100 ms");
  for (const auto& v : variants) {
    double m = 0;
    for (double x : w100ByWeight[v]) m += x / double(w100ByWeight[v].size());
    std::printf("        %5.1f      ", m);
  }
  std::printf("\n");
  if (!jsonOut.empty()) std::ofstream(jsonOut) << out.dump(1) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<cli::Option> opts = {
        {"--shared", "DIR", "shared data folder (default ../shared/data if it exists)"},
        {"--work", "DIR", "scratch folder (default build/bench-tracking)"},
        {"--filter", "TEXT", "only cases whose name contains TEXT (without the held-out piano's, unless --held-out)"},
        {"--held-out", "", "a filtered run takes the held-out piano's cases (*-sonivox*) too; a full run always does"},
        {"--plots", "DIR", "write one PNG per case"},
        {"--json", "FILE", "write the results as JSON"},
        {"--config", "FILE", "tracker config JSON (as duet-tracker --config); also \"features\" and \"alignment\" for the bundles"},
        {"--alignment", "", "only the offline alignment cases (duet prepare / duet eval tracking's representation)"},
        {"--help", "", "show this help"}};
    cli::Args a(argc, argv, opts);
    if (a.has("--help")) {
      std::cout << cli::usage("Usage: duet-bench-tracking [options]", opts);
      return 0;
    }
    const fs::path work = a.value("--work", "build/bench-tracking");
    g_work = work;
    fs::create_directories(work);
    fs::path shared = a.value("--shared", "");
    if (shared.empty())
      for (const char* c : {"../shared/data", "../../shared/data"})
        if (fs::exists(c)) { shared = c; break; }
    const std::string filter = a.value("--filter", "");
    const fs::path plots = a.value("--plots", "");
    if (!plots.empty()) fs::create_directories(plots);
    tracker::TrackerConfig cfg;
    if (auto p = a.get("--config")) {
      const auto j = config::loadJsonFile(*p);
      config::Errors errors;
      config::Reader root(&j, "", errors.sink());
      auto t = root.child("tracker");
      tracker::readConfig(t, cfg);
      auto f = root.child("features");
      tracker::readConfig(f, g_features);
      auto al = root.child("alignment");
      tracker::readConfig(al, g_alignment);
      root.finish();
      errors.throwIfErrors(*p);
    }
    // The held-out piano's cases are for the full run's report, not for a tuning subset: a filter
    // by piece would pick them up (bench/pianos/README.md).
    const bool heldOut = a.has("--held-out");
    bool skippedHeldOut = false;
    auto want = [&](const std::string& n) {
      if (!filter.empty() && n.find(filter) == std::string::npos) return false;
      if (!filter.empty() && !heldOut && n.find("sonivox") != std::string::npos) {
        skippedHeldOut = true;
        return false;
      }
      return true;
    };
    if (a.has("--alignment")) return runAlignment(work, shared, want, a.value("--json", ""), plots);

    std::vector<Result> results;
    auto report = [&](const Result& r) {
      // A column that only some cases have: "-" where it is NaN.
      auto optional = [](double v) {
        std::array<char, 16> out{};
        if (std::isnan(v)) std::snprintf(out.data(), out.size(), "     -");
        else std::snprintf(out.data(), out.size(), "%6.1f", v);
        return out;
      };
      std::printf("%-34s %7.0f %7.0f %7.0f %6.1f %6.1f %6.1f %s %7.0f %7.1f %7.1f %s %s %s %s\n", r.name.c_str(), r.mean, r.median, r.p95,
                  r.w50, r.w100, r.lockBars, optional(r.backS).data(), r.rtf, r.p50us, r.p99us, optional(r.w100score).data(),
                  optional(r.ceilBackS).data(), optional(r.violinLagMs).data(), optional(r.violinW50).data());
      std::fflush(stdout);
      results.push_back(r);
    };
    std::printf("%-34s %7s %7s %7s %6s %6s %6s %6s %7s %7s %7s %6s %6s %6s %6s\n", "case", "mean", "median", "p95", "<50ms", "<100ms",
                "lock", "back", "rtf", "p50us", "p99us", "score", "ceil", "violin", "violin");
    std::printf("%-34s %7s %7s %7s %6s %6s %6s %6s %7s %7s %7s %6s %6s %6s %6s\n", "", "ms", "ms", "ms", "%", "%", "bars", "s", "x", "", "",
                "<100ms", "named", "lag ms", "<50ms");

    // Score-based pieces: the demo excerpt, generated pieces, and (shared) other sonata excerpts.
    const auto scores = benchPieces(shared);
    const std::string rehearsalCurve = kRehearsalCurve;
    for (const auto& [name, score] : scores) {
      bool any = false;
      for (const char* c : {"self", "normal", "slow", "fast", "accel", "sf-musescore", "sf-timgm", "room-noise", "leadin-tuning",
                            "restart", "skip", "concert", "concert-noleak", "concert-accel", "concert-score", "concert-score-noleak",
                            "concert-salamander", "concert-salamander-score", "concert-tonejs", "concert-tonejs-score",
                            "concert-salamander-loop", "concert-tonejs-score-loop", "concert-recreh", "concert-tonejs-recreh",
                            "sf-sonivox", "concert-sonivox", "concert-sonivox-score"})
        any |= want(name + "/" + c);
      if (!any) continue;
      std::cerr << "bench: preparing " << name << "\n";
      const Piece p = preparePiece(name, score, work, rehearsalCurve);
      const double bars = score.barAtBeats(score.tempo.secondsToBeats(score.durationSeconds));
      const double bpm0 = score.tempo.bpmAtSeconds(0);
      const double endBeat = score.tempo.secondsToBeats(score.durationSeconds);
      std::vector<std::pair<std::string, LiveSpec>> specs;
      LiveSpec s;
      if (std::getenv("DUET_BENCH_SELF")) {  // sanity: the rehearsal itself as the live input
        LiveSpec self;
        self.curve = rehearsalCurve;
        self.soundfont = "fluid";
        self.rt60 = 0;
        self.noiseDb = -200;
        self.leadIn = 0;
        specs.push_back({"self", self});
      }
      s.curve = "beat,ratio\n0,1.0\n16,1.04\n32,0.97\n48,1.02\n";
      specs.push_back({"normal", s});
      s.curve = "beat,ratio\n0,0.72\n32,0.78\n64,0.7\n";
      specs.push_back({"slow", s});
      s.curve = "beat,ratio\n0,1.3\n32,1.35\n64,1.25\n";
      specs.push_back({"fast", s});
      {
        // The paper's accelerando: 80 to 160 bpm over the excerpt, scaled to the piece's tempo.
        std::ostringstream os;
        os << "beat,bpm\n0," << bpm0 * 0.6 << "\n" << endBeat << "," << bpm0 * 1.2 << "\n";
        s.curve = os.str();
        specs.push_back({"accel", s});
      }
      s = LiveSpec{};
      s.soundfont = "musescore";
      try {
        animator::synth::resolveSoundfont(s.soundfont);
      } catch (const duet::Error&) {
        s.soundfont = "timgm";  // MuseScore's soundfont is not installed
      }
      specs.push_back({"sf-" + s.soundfont, s});
      // The piano no choice has seen (bench/pianos/README.md), in the same room.
      s = LiveSpec{};
      s.soundfont = "sonivox";
      specs.push_back({"sf-sonivox", s});
      s = LiveSpec{};
      s.rt60 = 1.6;
      s.noiseDb = -38;
      specs.push_back({"room-noise", s});
      s = LiveSpec{};
      s.leadIn = 4.0;
      s.tuningLeadIn = true;
      specs.push_back({"leadin-tuning", s});
      s = LiveSpec{};
      const double third = std::floor(bars / 3);
      s.barSegments = {{1, 1 + 2 * third}, {1 + third, bars + 1}};
      specs.push_back({"restart", s});
      s.barSegments = {{1, 1 + third}, {1 + 2 * third - 4, bars + 1}};
      specs.push_back({"skip", s});
      for (const auto& [cname, spec] : specs) {
        const std::string full = name + "/" + cname;
        if (!want(full)) continue;
        auto c = renderScoreCase(full, p, spec);
        std::replace(c.name.begin(), c.name.end(), '/', '_');
        report(runCase(c, p.bundle, cfg, plots, &p.rehearsalToRef));
        results.back().name = full;
      }
      // A concert (issue 14): the live piano is a soundfont used nowhere else in the project
      // (csound's GM bank, held out of every tuning step; MuseScore's if it is missing), in a
      // hall (RT60 1.8 s, noise -45 dBFS), with the virtual violin leaking in at -6 dB; the
      // bundle from a rehearsal in a small room, or from the score alone.
      std::vector<std::tuple<std::string, LiveSpec, Rehearsal>> concert;
      LiveSpec cs;
      // DUET_BENCH_CONCERT_SOUNDFONT: another live piano, to check a choice made on csound's.
      const char* concertSf = std::getenv("DUET_BENCH_CONCERT_SOUNDFONT");
      cs.soundfont = concertSf && *concertSf ? concertSf : "csound";
      try {
        bench::pianoSound(g_work, cs.soundfont);
      } catch (const duet::Error&) {
        std::cerr << "bench: warning: " << cs.soundfont << " is not installed (scripts/deps bench installs csound-soundfont); "
                  << "the concert cases play MuseScore's piano, which the sf-musescore cases use too\n";
        cs.soundfont = "musescore";
      }
      g_concertPiano = cs.soundfont;
      cs.curve = "beat,ratio\n0,1.0\n16,1.04\n32,0.97\n48,1.02\n";
      cs.rt60 = 1.8;
      cs.noiseDb = -45;
      cs.violinLeakDb = 6;
      concert.emplace_back("concert", cs, Rehearsal::kSmallRoom);
      concert.emplace_back("concert-score", cs, Rehearsal::kNone);
      {
        LiveSpec accel = cs;
        std::ostringstream os;
        os << "beat,bpm\n0," << bpm0 * 0.6 << "\n" << endBeat << "," << bpm0 * 1.2 << "\n";
        accel.curve = os.str();
        concert.emplace_back("concert-accel", accel, Rehearsal::kSmallRoom);
      }
      // The same concert on pianos recorded note by note (bench/pianos: a Yamaha C5 grand and
      // tonejs-instruments' piano), with and without a rehearsal; neither is in any training.
      for (const char* recorded : {"salamander", "tonejs"}) {
        LiveSpec r = cs;
        r.soundfont = std::string("recorded:") + recorded;
        concert.emplace_back(std::string("concert-") + recorded, r, Rehearsal::kSmallRoom);
        concert.emplace_back(std::string("concert-") + recorded + "-score", r, Rehearsal::kNone);
      }
      // The same concert on the piano no choice has seen, with a rehearsal and from the score.
      {
        LiveSpec r = cs;
        r.soundfont = "sonivox";
        concert.emplace_back("concert-sonivox", r, Rehearsal::kSmallRoom);
        concert.emplace_back("concert-sonivox-score", r, Rehearsal::kNone);
      }
      // The leak in a closed loop (LoopViolin): the violin is where the tracker says, errors and
      // all, on both recorded pianos (a rehearsal for the one, the score alone for the other).
      {
        LiveSpec r = cs;
        r.closedLoop = true;
        r.soundfont = "recorded:salamander";
        concert.emplace_back("concert-salamander-loop", r, Rehearsal::kSmallRoom);
        r.soundfont = "recorded:tonejs";
        concert.emplace_back("concert-tonejs-score-loop", r, Rehearsal::kNone);
      }
      // The rehearsal recorded on another piano than the reference's (the Salamander grand in a
      // small room): the bundle's alignment is a real one, and the "score" column says what it
      // costs. Live: csound's piano, and tonejs' recorded one, in the hall with the leak.
      concert.emplace_back("concert-recreh", cs, Rehearsal::kRecordedRoom);
      {
        LiveSpec r = cs;
        r.soundfont = "recorded:tonejs";
        concert.emplace_back("concert-tonejs-recreh", r, Rehearsal::kRecordedRoom);
      }
      cs.violinLeakDb = std::nan("");
      concert.emplace_back("concert-noleak", cs, Rehearsal::kSmallRoom);
      concert.emplace_back("concert-score-noleak", cs, Rehearsal::kNone);
      std::map<Rehearsal, Piece> made;
      for (const auto& [cname, spec, kind] : concert) {
        const std::string full = name + "/" + cname;
        if (!want(full)) continue;
        if (!made.count(kind)) made.emplace(kind, preparePiece(name, score, work, rehearsalCurve, kind));
        const Piece& cp = made.at(kind);
        auto c = renderScoreCase(full, cp, spec);
        std::replace(c.name.begin(), c.name.end(), '/', '_');
        report(runCase(c, cp.bundle, cfg, plots, &cp.rehearsalToRef));
        results.back().name = full;
      }
    }
    // Real pianists: ASAP performance pairs (rehearsal = one pianist, live = another).
    if (!shared.empty()) {
      const fs::path asap = shared / "piano-performances/asap-dataset";
      const std::vector<std::tuple<std::string, std::string, std::string, std::string>> pairs = {
          {"asap-bach-848", "Bach/Prelude/bwv_848", "Denisova06M", "LeeSH01M"},
          {"asap-bach-848b", "Bach/Prelude/bwv_848", "SunY01M", "MiyashitaM01M"},
          {"asap-schubert-d899-3", "Schubert/Impromptu_op.90_D.899/3", "Hou06M", "Ko08M"},
          {"asap-chopin-berceuse", "Chopin/Berceuse_op_57", "LeungM07M", "Tario07M"},
          {"asap-beethoven-8-1", "Beethoven/Piano_Sonatas/8-1", "ChenS01", "Na06M"},
          {"asap-rachmaninoff-23-4", "Rachmaninoff/Preludes_op_23/4", "ChenGuang12M", "WuuE07M"},
          {"asap-debussy-reflets", "Debussy/Images_Book_1/1_Reflets_dans_lEau", "Kleisen11M", "ParkJH13M"},
          {"asap-mozart-12-1", "Mozart/Piano_Sonatas/12-1", "ADIG01", "MunA03M"},
          {"asap-beethoven-5-1", "Beethoven/Piano_Sonatas/5-1", "Colafelice02M", "SunD02M"},
      };
      for (const auto& [name, dir, reh, live] : pairs) {
        if (!want(name) || !fs::exists(asap / dir / (live + ".mid"))) continue;
        std::cerr << "bench: preparing " << name << "\n";
        Piece p;
        p.rehearsalTimingKnown = false;
        auto c = renderAsapCase(name, asap / dir, reh, live, work, &p);
        report(runCase(c, p.bundle, cfg, plots, p.rehearsalTimingKnown ? &p.rehearsalToRef : nullptr));
      }
    }
    // Summary: medians over cases, and the cases that miss the targets.
    std::vector<double> means, medians, w100s, heldW100, heldMedians;
    int misses = 0, withinBar = 0, jumps = 0, jumpsBack = 0, heldBar = 0;
    for (const auto& r : results) {
      if (r.name.find("sonivox") != std::string::npos) {
        heldW100.push_back(r.w100);
        heldMedians.push_back(r.median);
        heldBar += r.lockBars >= 0 && r.lockBars <= 1.0;
      }
      withinBar += r.lockBars >= 0 && r.lockBars <= 1.0;
      if (!std::isnan(r.backS)) {
        ++jumps;
        jumpsBack += r.backS >= 0 && r.backS <= 1.5;
      }
      means.push_back(r.mean);
      medians.push_back(r.median);
      w100s.push_back(r.w100);
      misses += r.mean > 100 || r.median > 40 || r.w100 < 85 || r.lockBars < 0 || r.lockBars > 2;
    }
    std::printf("\n%zu cases: median of means %.0f ms, median of medians %.0f ms, median within-100 %.1f%%; "
                "%d miss a target (mean<=100, median<=40, >=85%% within 100 ms, lock<=2 bars)\n",
                results.size(), pct(means, 0.5), pct(medians, 0.5), pct(w100s, 0.5), misses);
    std::printf("lock-on within a bar of the piano's first note: %d of %zu cases\n", withinBar, results.size());
    if (jumps > 0)
      std::printf("back within 1.5 s of the piano's first note after a jump: %d of %d jump cases\n", jumpsBack, jumps);
    if (!g_concertPiano.empty()) std::printf("the concert cases' live piano: %s\n", g_concertPiano.c_str());
    if (!heldW100.empty()) {
      double sum = 0;
      for (double w : heldW100) sum += w;
      std::printf("held-out piano (sonivox, kept out of tuning): %zu cases, mean within 100 ms %.2f%%, worst %.1f%%, "
                  "median of medians %.0f ms, lock-on within a bar %d\n",
                  heldW100.size(), sum / double(heldW100.size()), *std::min_element(heldW100.begin(), heldW100.end()),
                  pct(heldMedians, 0.5), heldBar);
    }
    if (skippedHeldOut)
      std::printf("the held-out piano's cases were left out of this filtered run (--held-out takes them)\n");
    if (auto j = a.get("--json")) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& r : results)
        out.push_back({{"case", r.name}, {"mean_ms", r.mean}, {"median_ms", r.median}, {"p95_ms", r.p95},
                       {"within_50_pct", r.w50}, {"within_100_pct", r.w100}, {"lock_bars", r.lockBars},
                       {"lock_bars_from_music", r.lockBarsMusic},
                       {"rtf", r.rtf}, {"compute_us_p50", r.p50us}, {"compute_us_p99", r.p99us},
                       {"back_s", std::isnan(r.backS) ? nlohmann::json(nullptr) : nlohmann::json(r.backS)},
                       {"back_from_music_s", std::isnan(r.backMusicS) ? nlohmann::json(nullptr) : nlohmann::json(r.backMusicS)},
                       {"ceiling_back_s", std::isnan(r.ceilBackS) ? nlohmann::json(nullptr) : nlohmann::json(r.ceilBackS)},
                       {"violin_lag_ms", std::isnan(r.violinLagMs) ? nlohmann::json(nullptr) : nlohmann::json(r.violinLagMs)},
                       {"violin_within_50ms_pct", std::isnan(r.violinW50) ? nlohmann::json(nullptr) : nlohmann::json(r.violinW50)},
                       {"within_100_score_pct", std::isnan(r.w100score) ? nlohmann::json(nullptr) : nlohmann::json(r.w100score)}});
      std::ofstream(*j) << out.dump(2) << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "duet-bench-tracking: " << e.what() << "\n";
    return 1;
  }
}
