// duet-bench-midi: the symbolic tracker (duet-tracker --midi-in / --midi-file) on real
// performance MIDI pairs. Reference: one pianist's performance (or the score MIDI); live: another
// pianist's, as played, with wrong, missed and extra notes, and restarted or skipped. Truth: the
// ASAP beat annotations, which pair one to one between performances.
//
//   duet-bench-midi --shared ../shared/data [--json out.json] [--config tracker.json] [--filter S]
//
// Prints one row per case and the groups' summaries. Errors are in reference seconds, at every
// beat of the live performance, from the estimate with the notes up to the beat (the audio
// benchmark's measure at its frames); the "ahead" column is the median from the last 20 ms
// estimate before the beat carried to it at its tempo (what the animator does between packets:
// strictly causal). The groups also split the beats in two: those with a live note in the 30 ms
// before them ("at note": their share, and the share of them within 100 ms) and the others
// ("gap": a held note or a rest, where the position is the tempo's extrapolation from the last
// note). The pieces are split in two: the tuning set (Bach, Mozart, Beethoven Op. 10/1, Chopin)
// and the held-out set (Schubert, Debussy, Rachmaninoff, Pathetique), reported separately.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/app.hpp"
#include "common/config.hpp"
#include "common/midi.hpp"
#include "common/monotone_map.hpp"
#include "tracker/symbolic.hpp"

namespace fs = std::filesystem;
using duet::MonotoneMap;

namespace {

struct LiveNote {
  double t;         // live seconds
  double original;  // the performance's own time (truth), < 0: an inserted note
  int pitch, velocity;
};

std::vector<double> readBeats(const fs::path& p) {
  std::ifstream in(p);
  std::vector<double> out;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    double t1, t2;
    std::string label;
    if (ls >> t1 >> t2 >> label) out.push_back(t1);
  }
  return out;
}

std::vector<LiveNote> notesOf(const duet::midi::File& f) {
  std::vector<LiveNote> out;
  for (const auto& t : f.tracks)
    if (!t.playsDrums())
      for (const auto& n : t.notes) out.push_back({n.onSeconds, n.onSeconds, n.pitch, n.velocity});
  std::sort(out.begin(), out.end(), [](const LiveNote& a, const LiveNote& b) { return a.t < b.t; });
  return out;
}

struct Splice {  // live time -> the performance's time, piecewise (a restart or a skip)
  std::vector<double> liveStart, offset;  // from liveStart on, original = live - offset
  double original(double live) const {
    std::size_t i = 0;
    while (i + 1 < liveStart.size() && live >= liveStart[i + 1]) ++i;
    return live - offset[i];
  }
};

struct Take {
  std::vector<LiveNote> notes;
  Splice splice;
  double jumpAt = -1;  // live time of the jump (the first note after it), -1: none
};

// A restart (back) or a skip (forward) of `beats` beats at beat `at`, with a 0.4 s pause.
Take jumpTake(const std::vector<LiveNote>& notes, const std::vector<double>& beats, std::size_t at, int beats_) {
  Take k;
  const double cut = beats[at];
  const long to = std::clamp(static_cast<long>(at) + beats_, 0L, static_cast<long>(beats.size()) - 1);
  const double from = beats[static_cast<std::size_t>(to)];
  const double pause = 0.4;
  const double shift = cut + pause - from;  // live = original + shift after the cut
  for (const auto& n : notes)
    if (n.t < cut - 0.01) k.notes.push_back(n);
  for (const auto& n : notes)
    if (n.t >= from - 0.01) k.notes.push_back({n.t + shift, n.original, n.pitch, n.velocity});
  k.splice.liveStart = {-1e9, cut + pause - 0.01};
  k.splice.offset = {0.0, shift};
  k.jumpAt = cut + pause;
  return k;
}

// Wrong (4%: a semitone or two off), missed (4%) and extra notes (3%: near a played one).
Take errorTake(const std::vector<LiveNote>& notes, unsigned seed) {
  Take k;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (const auto& n : notes) {
    const double r = u(rng);
    if (r < 0.04) continue;
    LiveNote m = n;
    if (r < 0.08) m.pitch = std::clamp(n.pitch + (u(rng) < 0.5 ? -1 : 1) * (u(rng) < 0.7 ? 1 : 2), 21, 108);
    k.notes.push_back(m);
    if (u(rng) < 0.03) k.notes.push_back({n.t + 0.01 + 0.04 * u(rng), -1, std::clamp(n.pitch + int(u(rng) * 13) - 6, 21, 108), n.velocity});
  }
  std::sort(k.notes.begin(), k.notes.end(), [](const LiveNote& a, const LiveNote& b) { return a.t < b.t; });
  k.splice.liveStart = {-1e9};
  k.splice.offset = {0.0};
  return k;
}

struct Result {
  std::string name, group, condition;
  bool heldOut = false;
  // At the beats, from the notes up to each beat (the audio benchmark's measure at its frames);
  // after: the median from the last 20 ms frame before the beat carried to it at its tempo
  // (the animator's prediction: stricter, as a note on the beat is not known yet).
  double mean = 0, median = 0, p95 = 0, within50 = 0, within100 = 0, after = 0;
  double framesWithin100 = 0;
  double backS = -1;  // jumps: seconds from the jump until right again for 1 s
  double lockBeats = 0;  // beats from the first until right for 3 s
  double realtime = 0;
  int beats = 0;
  // The beats with a live note in the kAtNoteSeconds before them (heard by then), and the others
  // (a held note, a rest, a note just after the beat: the position there is the tempo's
  // extrapolation from the last note).
  int beatsAtNote = 0, okAtNote = 0, okBetween = 0;  // okAtNote / okBetween: those within 100 ms
};

constexpr double kAtNoteSeconds = 0.03;

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

std::string g_traceDir;

// A case's trace file: its name with underscores for spaces, and the suffix.
fs::path tracePath(const std::string& name, const char* suffix) {
  std::string file = name;
  std::replace(file.begin(), file.end(), ' ', '_');
  return fs::path(g_traceDir) / (file + suffix);
}

Result run(const tracker::SymbolicConfig& cfg, const tracker::SymbolicPiece& ref, const Take& take,
           const MonotoneMap& liveToRef, const std::vector<double>& liveBeats, const std::string& name) {
  struct Row { double live, ref, tempo; tracker::State state; };
  std::vector<Row> rows;
  const double hop = 0.02;
  const double end = take.notes.back().t + 2.0;
  // The 20 ms frames, as duet-tracker sends them.
  {
    tracker::SymbolicTracker tr(cfg, ref);
    std::size_t next = 0;
    for (double f = hop; f <= end; f += hop) {
      while (next < take.notes.size() && take.notes[next].t <= f) {
        tr.noteOn(take.notes[next].t, take.notes[next].pitch, take.notes[next].velocity);
        ++next;
      }
      const auto& e = tr.frame(f);
      rows.push_back({e.liveS, e.refS, e.tempoRatio, e.state});
    }
  }
  // The same run queried at every beat instant too, with the notes up to it ("now"): what the
  // audio benchmark measures at its frames. Timed: the frames and the beats.
  std::vector<std::pair<double, double>> nowAt;  // beat live time, estimate
  std::vector<double> queries;
  for (std::size_t seg = 0; seg < take.splice.liveStart.size(); ++seg)
    for (double b : liveBeats) queries.push_back(b + take.splice.offset[seg]);
  std::sort(queries.begin(), queries.end());
  std::map<double, double> nowMap;
  std::vector<std::pair<double, double>> noteErr;  // after a jump: (live time of a note, error just after it)
  std::ofstream notesOut;
  if (!g_traceDir.empty()) {
    notesOut.open(tracePath(name, ".notes.csv"));
    notesOut << "live_s,pitch,estimate_s,chosen_event_s,truth_s\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  {
    tracker::SymbolicTracker tr(cfg, ref);
    std::size_t next = 0, q = 0;
    for (double f = hop; f <= end; f += hop) {
      while (true) {
        const double nt = next < take.notes.size() ? take.notes[next].t : 1e18;
        const double qt = q < queries.size() ? queries[q] : 1e18;
        if (qt < nt && qt <= f) {
          const auto& e = tr.frame(qt);
          nowMap[qt] = e.state == tracker::State::kWaiting ? -1e6 : e.refS;
          ++q;
        } else if (nt <= f) {
          tr.noteOn(nt, take.notes[next].pitch, take.notes[next].velocity);
          if (notesOut) {
            const auto& e = tr.frame(nt);
            const double orig = take.notes[next].original;
            const bool known = orig >= liveToRef.xs().front() && orig <= liveToRef.xs().back();
            notesOut << nt << "," << take.notes[next].pitch << "," << (e.state == tracker::State::kWaiting ? -1.0 : e.refS) << ","
                     << (tr.chosenEvent() >= 0 ? tr.eventTime(static_cast<std::size_t>(tr.chosenEvent())) : -1.0) << ","
                     << (known ? liveToRef(orig) : -1.0) << "\n";
          }
          // The estimate just after each played note, against the note's own truth.
          if (take.notes[next].original >= 0 && take.jumpAt > 0 && nt >= take.jumpAt - 1e-9) {
            const auto& e = tr.frame(nt);
            const double orig = take.notes[next].original;
            if (orig >= liveToRef.xs().front() && orig <= liveToRef.xs().back())
              noteErr.emplace_back(nt, e.state == tracker::State::kWaiting ? 1e3 : std::abs(e.refS - liveToRef(orig)));
          }
          ++next;
        } else {
          break;
        }
      }
      tr.frame(f);
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!g_traceDir.empty()) {
    std::ofstream out(tracePath(name, ".csv"));
    out << "live_s,reference_s,truth_s,tempo,state\n";
    for (const auto& row : rows) {
      const double orig = take.splice.original(row.live);
      out << row.live << "," << row.ref << "," << liveToRef(orig) << "," << row.tempo << "," << tracker::toString(row.state) << "\n";
    }
  }
  Result r;
  r.realtime = wall > 0 ? end / wall : 0;
  // Beats of the live take: each original beat at its live time(s).
  std::vector<double> err, errAfter, atNoteErr, betweenErr;
  std::vector<std::pair<double, double>> beatErr;  // live time, error
  std::ofstream beatsOut;
  if (!g_traceDir.empty()) {
    beatsOut.open(tracePath(name, ".beats.csv"));
    beatsOut << "live_s,truth_s,estimate_s,error_ms,since_note_s,ahead_error_ms\n";
  }
  for (std::size_t seg = 0; seg < take.splice.liveStart.size(); ++seg) {
    const double lo = take.splice.liveStart[seg];
    const double hi = seg + 1 < take.splice.liveStart.size() ? take.splice.liveStart[seg + 1] : 1e18;
    for (double b : liveBeats) {
      const double live = b + take.splice.offset[seg];
      if (live < lo || live >= hi || live < take.notes.front().t || live > take.notes.back().t) continue;
      if (take.jumpAt > 0 && seg == 0 && live > take.jumpAt - 0.4) continue;  // cut off by the jump
      const long i = static_cast<long>(std::floor(live / hop)) - 1;  // the last frame ending at or before it
      if (i < 0 || i + 1 >= static_cast<long>(rows.size())) continue;
      const auto& row = rows[static_cast<std::size_t>(i)];
      const double truth = liveToRef(b);
      const double e = row.state == tracker::State::kWaiting ? 1e3 : std::abs(row.ref + row.tempo * (live - row.live) - truth);
      const auto now = nowMap.find(live);
      const double en = now == nowMap.end() || now->second < -1e5 ? 1e3 : std::abs(now->second - truth);
      errAfter.push_back(e);
      err.push_back(en);
      {
        const auto first = std::lower_bound(take.notes.begin(), take.notes.end(), live - kAtNoteSeconds,
                                            [](const LiveNote& n, double t) { return n.t < t; });
        const bool atNote = first != take.notes.end() && first->t <= live + 1e-9;
        (atNote ? atNoteErr : betweenErr).push_back(en);
      }
      if (beatsOut) {
        // Seconds since the last live note at or before the beat.
        const auto it = std::upper_bound(take.notes.begin(), take.notes.end(), live + 1e-9,
                                         [](double t, const LiveNote& n) { return t < n.t; });
        const double since = it == take.notes.begin() ? -1 : live - std::prev(it)->t;
        beatsOut << live << "," << truth << "," << (now == nowMap.end() ? -1.0 : now->second) << "," << 1e3 * en << ","
                 << since << "," << 1e3 * e << "\n";
      }
      beatErr.emplace_back(live, en);
    }
  }
  std::sort(beatErr.begin(), beatErr.end());
  r.beats = static_cast<int>(err.size());
  double s = 0;
  int w50 = 0, w100 = 0;
  for (double e : err) {
    s += std::min(e, 60.0);
    w50 += e <= 0.05;
    w100 += e <= 0.1;
  }
  r.mean = err.empty() ? 0 : 1e3 * s / double(err.size());
  r.median = 1e3 * pct(err, 0.5);
  r.p95 = 1e3 * pct(err, 0.95);
  r.after = 1e3 * pct(errAfter, 0.5);
  r.within50 = err.empty() ? 0 : 100.0 * w50 / double(err.size());
  r.within100 = err.empty() ? 0 : 100.0 * w100 / double(err.size());
  auto within100 = [](const std::vector<double>& v) {
    return static_cast<int>(std::count_if(v.begin(), v.end(), [](double e) { return e <= 0.1; }));
  };
  r.beatsAtNote = static_cast<int>(atNoteErr.size());
  r.okAtNote = within100(atNoteErr);
  r.okBetween = within100(betweenErr);
  // Frames: the truth at every frame between the first and last notes.
  int fn = 0, fw = 0;
  std::vector<std::pair<double, double>> frameErr;
  for (const auto& row : rows) {
    if (row.live < take.notes.front().t + 0.1 || row.live > take.notes.back().t) continue;
    if (take.jumpAt > 0 && row.live > take.jumpAt - 0.4 && row.live < take.jumpAt) continue;
    const double orig = take.splice.original(row.live);
    if (orig < liveToRef.xs().front() || orig > liveToRef.xs().back()) continue;
    const double e = row.state == tracker::State::kWaiting ? 1e3 : std::abs(row.ref - liveToRef(orig));
    ++fn;
    fw += e <= 0.1;
    frameErr.emplace_back(row.live, e);
  }
  r.framesWithin100 = fn ? 100.0 * fw / fn : 0;
  // Time back after a jump: from the jump to the first frame from which 1 s of frames are right.
  auto rightFrom = [&](double from, double hold) {
    for (std::size_t i = 0; i < frameErr.size(); ++i) {
      if (frameErr[i].first < from) continue;
      bool ok = true;
      for (std::size_t j = i; j < frameErr.size() && frameErr[j].first < frameErr[i].first + hold; ++j)
        if (frameErr[j].second > 0.1) { ok = false; break; }
      if (ok) return frameErr[i].first - from;
    }
    return 1e9;
  };
  // Back after a jump: from the first note after it to the first note from which five notes in
  // a row are placed within 100 ms of their truth (the estimate just after each).
  if (take.jumpAt > 0) {
    r.backS = 1e9;
    for (std::size_t i = 0; i + 4 < noteErr.size(); ++i) {
      bool ok = true;
      for (std::size_t k = i; k < i + 5; ++k) ok = ok && noteErr[k].second <= 0.1;
      if (ok) {
        r.backS = noteErr[i].first - take.jumpAt;
        break;
      }
    }
  }
  {
    const double first = take.notes.front().t;
    const double at = rightFrom(first, 3.0);
    // In beats of the live performance at its opening tempo.
    const double beat = liveBeats.size() > 4 ? (liveBeats[4] - liveBeats[0]) / 4 : 0.5;
    r.lockBeats = at / beat;
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  return duet::app::runMain("duet-bench-midi", [&] {
    CLI::App app{"duet-bench-midi: the symbolic tracker on real performance MIDI pairs (ASAP)"};
    std::string shared, json, config, filter;
    app.add_option("--shared", shared, "the shared data folder (piano-performances/asap-dataset)")->required();
    app.add_option("--json", json, "write the results here");
    app.add_option("--config", config, "tracker config JSON (its \"symbolic\" section)");
    app.add_option("--filter", filter, "only cases whose name contains this");
    std::string set = "all";
    app.add_option("--set", set, "tuning, held-out or all (default)")->check(CLI::IsMember({"tuning", "held-out", "all"}));
    app.add_option("--trace", g_traceDir, "write each case's 20 ms estimates and the truth (NAME.csv), and its beats (NAME.beats.csv), here");
    app.parse(argc, argv);
    if (!g_traceDir.empty()) fs::create_directories(g_traceDir);
    tracker::TrackerConfig tc;
    if (!config.empty()) tc = duet::config::loadSection<tracker::TrackerConfig>(config, "tracker");
    const auto& cfg = tc.symbolic;
    const fs::path asap = fs::path(shared) / "piano-performances/asap-dataset";
    struct PieceDir { std::string key, dir; bool heldOut; };
    const std::vector<PieceDir> pieces = {
        {"bach-848", "Bach/Prelude/bwv_848", false},
        {"mozart-12-1", "Mozart/Piano_Sonatas/12-1", false},
        {"beethoven-5-1", "Beethoven/Piano_Sonatas/5-1", false},
        {"chopin-berceuse", "Chopin/Berceuse_op_57", false},
        {"schubert-d899-3", "Schubert/Impromptu_op.90_D.899/3", true},
        {"debussy-reflets", "Debussy/Images_Book_1/1_Reflets_dans_lEau", true},
        {"rachmaninoff-23-4", "Rachmaninoff/Preludes_op_23/4", true},
        {"beethoven-8-1", "Beethoven/Piano_Sonatas/8-1", true},
    };
    std::vector<Result> results;
    std::printf("%-58s %7s %7s %7s %7s %7s %7s %7s %6s %6s %7s\n", "case", "mean", "median", "p95", "<50ms", "<100ms",
                "ahead", "frm100", "back", "lock", "speed");
    for (const auto& pd : pieces) {
      const fs::path d = asap / pd.dir;
      if (!fs::exists(d) || (set == "tuning" && pd.heldOut) || (set == "held-out" && !pd.heldOut)) continue;
      std::vector<std::string> perfs;
      for (const auto& f : fs::directory_iterator(d))
        if (f.path().extension() == ".mid" && f.path().stem() != "midi_score") perfs.push_back(f.path().stem().string());
      std::sort(perfs.begin(), perfs.end());
      std::map<std::string, duet::midi::File> files;
      std::map<std::string, std::vector<double>> beats;
      for (const auto& p : perfs) {
        files[p] = duet::midi::read(d / (p + ".mid"));
        beats[p] = readBeats(d / (p + "_annotations.txt"));
      }
      const auto score = duet::midi::read(d / "midi_score.mid");
      const auto scoreBeats = readBeats(d / "midi_score_annotations.txt");
      // References: each performance, and the score.
      std::vector<std::string> refs = perfs;
      refs.push_back("score");
      for (const auto& refName : refs) {
        const auto& refFile = refName == "score" ? score : files[refName];
        const auto& refBeats = refName == "score" ? scoreBeats : beats[refName];
        const auto piece = tracker::SymbolicPiece::fromMidi(refFile);
        for (const auto& liveName : perfs) {
          if (liveName == refName) continue;
          const auto& lb = beats[liveName];
          const std::size_t n = std::min(lb.size(), refBeats.size());
          if (n < 8) continue;
          std::vector<std::pair<double, double>> pts;
          for (std::size_t i = 0; i < n; ++i) pts.emplace_back(lb[i], refBeats[i]);
          const MonotoneMap liveToRef(pts);
          const auto notes = notesOf(files[liveName]);
          const std::vector<double> lbn(lb.begin(), lb.begin() + static_cast<long>(n));
          struct Cond { std::string name; Take take; };
          std::vector<Cond> conds;
          Take clean;
          clean.notes = notes;
          clean.splice.liveStart = {-1e9};
          clean.splice.offset = {0.0};
          conds.push_back({"clean", clean});
          const bool perfRef = refName != "score";
          // The conditions on the first reference only (one pair per live): wrong notes, a restart, a skip.
          if (perfRef ? refName == perfs.front() || (liveName == perfs.front() && refName == perfs[1]) : true) {
            conds.push_back({"errors", errorTake(notes, static_cast<unsigned>(std::hash<std::string>{}(refName + liveName)))});
            conds.push_back({"restart", jumpTake(notes, lbn, n / 2, -16)});
            conds.push_back({"skip", jumpTake(notes, lbn, n * 2 / 5, 16)});
          }
          for (auto& c : conds) {
            const std::string name = pd.key + " " + liveName + " vs " + refName + " " + c.name;
            if (!filter.empty() && name.find(filter) == std::string::npos) continue;
            auto r = run(cfg, piece, c.take, liveToRef, lbn, name);
            r.name = name;
            r.group = perfRef ? "performance" : "score";
            r.condition = c.name;
            r.heldOut = pd.heldOut;
            std::printf("%-58s %7.1f %7.1f %7.1f %6.1f%% %6.1f%% %7.1f %6.1f%% %6.2f %6.2f %6.0fx\n", name.c_str(), r.mean,
                        r.median, r.p95, r.within50, r.within100, r.after, r.framesWithin100, r.backS, r.lockBeats, r.realtime);
            std::fflush(stdout);
            results.push_back(r);
          }
        }
      }
    }
    // Summaries: per (reference kind, condition, tuning/held-out).
    std::printf("\n%-40s %5s %9s %9s %9s %9s %9s %9s %9s %9s %9s\n", "group", "cases", "mean", "median", "<100ms", "worst<100", "back med",
                "back max", "at note", "<100 note", "<100 gap");
    nlohmann::json out = nlohmann::json::array();
    std::map<std::string, std::vector<const Result*>> groups;
    for (const auto& r : results) {
      groups[r.group + " " + r.condition + (r.heldOut ? " held-out" : " tuning")].push_back(&r);
      out.push_back({{"case", r.name}, {"group", r.group}, {"condition", r.condition}, {"held_out", r.heldOut},
                     {"mean_ms", r.mean}, {"median_ms", r.median}, {"p95_ms", r.p95}, {"within50", r.within50},
                     {"within100", r.within100}, {"ahead_median_ms", r.after}, {"frames_within100", r.framesWithin100},
                     {"back_s", r.backS}, {"lock_beats", r.lockBeats}, {"realtime", r.realtime}, {"beats", r.beats},
                     {"beats_at_note", r.beatsAtNote},
                     {"within100_at_note", r.beatsAtNote ? 100.0 * r.okAtNote / r.beatsAtNote : 100.0},
                     {"within100_between_notes",
                      r.beats > r.beatsAtNote ? 100.0 * r.okBetween / (r.beats - r.beatsAtNote) : 100.0}});
    }
    for (const auto& [g, v] : groups) {
      std::vector<double> mean, med, w, back;
      double worst = 100, atNote = 0, beats = 0, okAtNote = 0, okBetween = 0;
      for (const auto* r : v) {
        // Pooled over the group's beats.
        atNote += r->beatsAtNote;
        beats += r->beats;
        okAtNote += r->okAtNote;
        okBetween += r->okBetween;
        mean.push_back(r->mean);
        med.push_back(r->median);
        w.push_back(r->within100);
        worst = std::min(worst, r->within100);
        if (r->backS >= 0) back.push_back(r->backS);
      }
      double wm = 0;
      for (double x : w) wm += x;
      std::printf("%-40s %5zu %9.1f %9.1f %8.1f%% %8.1f%% %9.2f %9.2f %8.1f%% %8.1f%% %8.1f%%\n", g.c_str(), v.size(), pct(mean, 0.5),
                  pct(med, 0.5), wm / double(w.size()), worst, back.empty() ? -1.0 : pct(back, 0.5),
                  back.empty() ? -1.0 : pct(back, 1.0), beats > 0 ? 100.0 * atNote / beats : 0.0,
                  atNote > 0 ? 100.0 * okAtNote / atNote : 100.0, beats > atNote ? 100.0 * okBetween / (beats - atNote) : 100.0);
    }
    if (!json.empty()) std::ofstream(json) << out.dump(1) << "\n";
    return 0;
  });
}
