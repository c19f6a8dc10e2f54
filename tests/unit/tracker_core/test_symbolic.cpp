// The symbolic tracker (tracker/symbolic.hpp) on generated performances of a generated piece:
// tempo and rubato, chords in any order, an early chord note, wrong, missed and extra notes, a
// restart (and how soon a path in trouble gives way), a start
// elsewhere, a repeated section, a cue, nonsense, and no allocation per note or frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "common/error.hpp"
#include "tracker/symbolic.hpp"

namespace {
using tracker::State;
using tracker::SymbolicConfig;
using tracker::SymbolicPiece;
using tracker::SymbolicTracker;

duet::midi::Note note(double t, int pitch, double dur = 0.2) {
  duet::midi::Note n;
  n.pitch = static_cast<std::uint8_t>(pitch);
  n.velocity = 80;
  n.onSeconds = t;
  n.offSeconds = t + dur;
  n.soundingOffSeconds = n.offSeconds;
  return n;
}

// A piece of `bars` 4/4 bars at 120 bpm: a melody in eighths (a pseudo-random walk in C major)
// over a chord on every beat. Section `sections[i]` of 4 bars each (repeats make look-alikes).
SymbolicPiece makePiece(const std::vector<int>& sections, unsigned seed = 7) {
  static const int scale[] = {60, 62, 64, 65, 67, 69, 71, 72, 74, 76, 77, 79};
  static const int chords[][3] = {{48, 52, 55}, {45, 48, 52}, {41, 45, 48}, {43, 47, 50}};
  // Each distinct section's material, generated once.
  std::vector<std::vector<std::pair<double, int>>> material;
  std::mt19937 rng(seed);
  const int distinct = *std::max_element(sections.begin(), sections.end()) + 1;
  for (int s = 0; s < distinct; ++s) {
    std::vector<std::pair<double, int>> m;
    int at = 4 + static_cast<int>(rng() % 4);
    for (int i = 0; i < 32; ++i) {  // 4 bars of eighths, 0.25 s each
      at = std::clamp(at + static_cast<int>(rng() % 5) - 2, 0, 11);
      m.emplace_back(i * 0.25, scale[at]);
      if (i % 2 == 0) {
        const auto& c = chords[(s + i / 8) % 4];
        for (int k : c) m.emplace_back(i * 0.25, k);
      }
    }
    material.push_back(m);
  }
  SymbolicPiece p;
  double offset = 0.5;
  for (int s : sections) {
    for (const auto& [t, pitch] : material[static_cast<std::size_t>(s)]) p.piano.push_back(note(offset + t, pitch));
    offset += 8.0;
  }
  std::sort(p.piano.begin(), p.piano.end(), [](const auto& a, const auto& b) {
    return a.onSeconds != b.onSeconds ? a.onSeconds < b.onSeconds : a.pitch < b.pitch;
  });
  return p;
}

struct LiveNote {
  double t;
  int pitch;
  double truth;  // the reference time it plays (-1: an extra note)
};

// The piece played at `tempo` with a slow rubato (+-8%), chords spread over 0-30 ms in a random
// order, from reference time `from` on.
std::vector<LiveNote> perform(const SymbolicPiece& p, double tempo, unsigned seed, double from = 0, double startLive = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<LiveNote> out;
  // live(ref) = integral of 1 / (tempo (1 + 0.08 sin)): stepped at 10 ms.
  double live = startLive, ref = from;
  std::size_t i = 0;
  while (i < p.piano.size() && p.piano[i].onSeconds < from) ++i;
  for (; i < p.piano.size(); ++i) {
    const double target = p.piano[i].onSeconds;
    while (ref < target) {
      const double step = std::min(0.01, target - ref);
      live += step / (tempo * (1 + 0.08 * std::sin(ref * 0.7)));
      ref += step;
    }
    out.push_back({live + 0.03 * u(rng), p.piano[i].pitch, target});
  }
  std::sort(out.begin(), out.end(), [](const LiveNote& a, const LiveNote& b) { return a.t < b.t; });
  return out;
}

struct Run {
  std::vector<double> errAtNotes;  // |estimate - truth| just after each played (non-extra) note
  std::vector<std::pair<double, double>> frames;  // live, refS
  std::vector<State> states;
};

Run follow(SymbolicTracker& tr, const std::vector<LiveNote>& live) {
  Run r;
  std::size_t next = 0;
  const double end = live.back().t + 1.0;
  for (double f = 0.02; f <= end; f += 0.02) {
    while (next < live.size() && live[next].t <= f) {
      tr.noteOn(live[next].t, live[next].pitch, 80);
      if (live[next].truth >= 0) {
        // The estimate at the note's own instant, against the truth of the note's chord (its
        // first note's reference time).
        const auto& e = tr.frame(live[next].t);
        r.errAtNotes.push_back(e.state == State::kWaiting ? 1e3 : std::abs(e.refS - live[next].truth));
      }
      ++next;
    }
    const auto& e = tr.frame(f);
    r.frames.emplace_back(e.liveS, e.refS);
    r.states.push_back(e.state);
  }
  return r;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1)))];
}

double share(const std::vector<double>& v, double limit) {
  return double(std::count_if(v.begin(), v.end(), [&](double e) { return e <= limit; })) / double(v.size());
}

TEST(Symbolic, HeaderExample) {
  SymbolicPiece p;
  p.piano = {note(1.0, 60), note(1.0, 64), note(1.0, 67), note(1.5, 67)};
  SymbolicTracker tr({}, p);
  EXPECT_EQ(tr.events(), 2u);
  EXPECT_EQ(tr.frame(9.0).state, State::kWaiting);
  tr.noteOn(10.00, 60, 80);
  tr.noteOn(10.01, 64, 80);
  tr.noteOn(10.02, 67, 80);
  EXPECT_EQ(tr.chosenEvent(), 0);
  EXPECT_NEAR(tr.frame(10.02).refS, 1.0 + 0.02, 0.01);  // at the chord, running at tempo 1
  EXPECT_EQ(tr.last().state, State::kTracking);
  tr.noteOn(10.60, 67, 80);
  EXPECT_EQ(tr.chosenEvent(), 1);
  const auto& e = tr.frame(10.60);
  EXPECT_NEAR(e.refS, 1.5, 1e-9);
  // The path's tempo moved from 1 toward 0.5 / 0.6 (its gain): between the two.
  EXPECT_LT(e.tempoRatio, 1.0);
  EXPECT_GT(e.tempoRatio, 0.5 / 0.6 - 1e-9);
}

TEST(Symbolic, FollowsTempoRubatoAndChordsInAnyOrder) {
  const auto piece = makePiece({0, 1, 2, 3});
  for (double tempo : {0.7, 1.0, 1.4}) {
    SymbolicTracker tr({}, piece);
    const auto run = follow(tr, perform(piece, tempo, 11));
    EXPECT_LT(quantile(run.errAtNotes, 0.5), 0.01) << "tempo " << tempo;
    EXPECT_GE(share(run.errAtNotes, 0.05), 0.98) << "tempo " << tempo;
    EXPECT_EQ(run.states.back(), State::kTracking);
  }
}

TEST(Symbolic, SurvivesWrongMissedAndExtraNotes) {
  const auto piece = makePiece({0, 1, 2, 3});
  auto live = perform(piece, 1.1, 3);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<LiveNote> noisy;
  int wrong = 0, missed = 0, extra = 0;
  for (const auto& n : live) {
    const double r = u(rng);
    if (r < 0.06) { ++missed; continue; }
    LiveNote m = n;
    if (r < 0.12) { m.pitch += 1; m.truth = -1; ++wrong; }
    noisy.push_back(m);
    if (u(rng) < 0.06) { noisy.push_back({n.t + 0.02, n.pitch + 5, -1}); ++extra; }
  }
  std::sort(noisy.begin(), noisy.end(), [](const LiveNote& a, const LiveNote& b) { return a.t < b.t; });
  ASSERT_GT(wrong, 10);
  ASSERT_GT(missed, 10);
  ASSERT_GT(extra, 10);
  SymbolicTracker tr({}, piece);
  const auto run = follow(tr, noisy);
  EXPECT_LT(quantile(run.errAtNotes, 0.5), 0.02);
  EXPECT_GE(share(run.errAtNotes, 0.1), 0.95);
  EXPECT_EQ(run.states.back(), State::kTracking);
}

// Played up to 30 s, then a pause of 0.5 s and back to 14 s, at `tempo`: the seconds from the
// first note after the restart until right (within 100 ms of the truth's line), and the error at
// the last 40 notes' 90th percentile. `cfg` as given.
std::pair<double, double> restartAt(double tempo, const SymbolicConfig& cfg) {
  const auto piece = makePiece({0, 1, 2, 3, 4, 5});
  auto first = perform(piece, tempo, 1);
  std::vector<LiveNote> live;
  for (const auto& n : first)
    if (n.truth < 30.0) live.push_back(n);
  const double restartLive = live.back().t + 0.5;
  const auto second = perform(piece, tempo, 2, 14.0, restartLive);
  live.insert(live.end(), second.begin(), second.end());
  SymbolicTracker tr(cfg, piece);
  const auto run = follow(tr, live);
  // The truth at a frame: the last note's reference time plus the time since it at the tempo.
  double back = -1;
  for (const auto& [t, ref] : run.frames) {
    if (t < restartLive) continue;
    auto it = std::lower_bound(second.begin(), second.end(), t, [](const LiveNote& n, double v) { return n.t < v; });
    if (it == second.begin() || it == second.end()) continue;
    const auto& a = *(it - 1);
    const double truth = a.truth + tempo * (t - a.t);
    if (std::abs(ref - truth) < 0.1) {
      back = t - restartLive;
      break;
    }
  }
  std::vector<double> tail(run.errAtNotes.end() - 40, run.errAtNotes.end());
  return {back, quantile(tail, 0.9)};
}

TEST(Symbolic, FindsARestartWithinASecond) {
  // At the piece's tempo (8 notes a second) and slower (4.8 a second: fewer notes of evidence a
  // second, which a fixed evidence threshold turns into a slower find).
  for (double tempo : {1.0, 0.6}) {
    const auto [back, tail] = restartAt(tempo, {});
    ASSERT_GE(back, 0) << "never found the restart, tempo " << tempo;
    EXPECT_LT(back, 1.0) << "tempo " << tempo;
    EXPECT_LT(tail, 0.03) << "tempo " << tempo;  // and it stays there
  }
}

TEST(Symbolic, APathInTroubleGivesWayToAFarPlaceSooner) {
  // troubleDiscount: the far place need not earn back its whole entry once the chosen path has
  // stopped being played. Without it the slow restart takes longer.
  SymbolicConfig without;
  without.troubleDiscount = 0;
  const double with = restartAt(0.6, {}).first, slower = restartAt(0.6, without).first;
  ASSERT_GE(with, 0);
  EXPECT_LT(with, slower);
}

TEST(Symbolic, APianistWhoStartsElsewhereIsFound) {
  const auto piece = makePiece({0, 1, 2, 3});
  const auto live = perform(piece, 1.0, 4, 16.5);
  SymbolicTracker tr({}, piece);
  const auto run = follow(tr, live);
  // After the first 1.5 s of playing every note is placed.
  std::size_t late = 0;
  while (late < live.size() && live[late].t < live.front().t + 1.5) ++late;
  std::vector<double> after(run.errAtNotes.begin() + static_cast<long>(late), run.errAtNotes.end());
  EXPECT_GE(share(after, 0.05), 0.98);
}

TEST(Symbolic, ARepeatedSectionIsNotALookAlikeJump) {
  // A B A C A B: the same four bars three times. Played straight through, with some wrong notes.
  const auto piece = makePiece({0, 1, 0, 2, 0, 1});
  auto live = perform(piece, 1.2, 9);
  for (std::size_t i = 7; i < live.size(); i += 23) live[i].pitch += 2, live[i].truth = -1;
  SymbolicTracker tr({}, piece);
  const auto run = follow(tr, live);
  EXPECT_LT(*std::max_element(run.errAtNotes.begin() + 8, run.errAtNotes.end()), 0.3);
}

TEST(Symbolic, AnEarlyNoteOfAChordDoesNotPushThePositionAhead) {
  // A bass note, then a chord whose top note the pianist played 120 ms before the rest (the path
  // entered the chord with it): when the rest of the chord is heard the position is at the chord
  // (at most memberSeconds past it), not 120 ms past it.
  SymbolicPiece p;
  p.piano = {note(0.5, 48), note(1.0, 60), note(1.0, 64), note(1.0, 67), note(1.5, 72), note(2.0, 48)};
  SymbolicTracker tr({}, p);
  tr.noteOn(10.00, 48, 80);
  tr.noteOn(10.38, 67, 80);
  tr.noteOn(10.50, 60, 80);
  tr.noteOn(10.50, 64, 80);
  EXPECT_EQ(tr.chosenEvent(), 1);
  const double at = tr.frame(10.50).refS;
  EXPECT_GE(at, 1.0 - 1e-9);
  EXPECT_LE(at, 1.0 + SymbolicConfig{}.memberSeconds + 1e-9);
  // And on from there at the tempo.
  EXPECT_GT(tr.frame(10.60).refS, at + 0.05);
}

TEST(Symbolic, ACueMovesItAndItFollowsOnFromThere) {
  const auto piece = makePiece({0, 1, 2, 3});
  SymbolicTracker tr({}, piece);
  EXPECT_FALSE(tr.cue(-50.0));
  EXPECT_FALSE(tr.cue(1e6));
  EXPECT_FALSE(tr.cue(std::nan("")));
  EXPECT_EQ(tr.cues(), 0u);
  tr.frame(0.5);  // the cue is "now": the last instant the tracker was given
  ASSERT_TRUE(tr.cue(20.5));
  EXPECT_EQ(tr.cues(), 1u);
  const auto& e = tr.frame(0.5);
  EXPECT_EQ(e.state, State::kTracking);
  EXPECT_NEAR(e.refS, 20.5, 1e-9);
  EXPECT_NEAR(tr.frame(0.6).refS, 20.6, 1e-9);  // and on at the tempo
  const auto live = perform(piece, 1.0, 6, 20.5, 0.6);
  const auto run = follow(tr, live);
  EXPECT_GE(share(run.errAtNotes, 0.05), 0.98);
}

TEST(Symbolic, NonsenseIsLostNotTracked) {
  const auto piece = makePiece({0, 1});
  SymbolicTracker tr({}, piece);
  const auto live = perform(piece, 1.0, 1);
  for (std::size_t i = 0; i < 40; ++i) tr.noteOn(live[i].t, live[i].pitch, 80);
  EXPECT_EQ(tr.frame(live[39].t).state, State::kTracking);
  // Then a long run of a pitch the piece never has.
  double t = live[39].t;
  for (int i = 0; i < 30; ++i) tr.noteOn(t += 0.1, 100 + i % 3, 80);
  EXPECT_EQ(tr.frame(t).state, State::kLost);
  EXPECT_LT(tr.last().confidence, 0.35);
}

TEST(Symbolic, RefusesAnEmptyPieceAndClampsBadInput) {
  SymbolicPiece empty;
  EXPECT_THROW(SymbolicTracker({}, empty), duet::Error);
  const auto piece = makePiece({0});
  SymbolicTracker tr({}, piece);
  tr.noteOn(5.0, 200, 500);  // out of range: clamped, not a crash
  tr.noteOn(4.0, -3, 0);     // earlier than the last: taken as the last time
  const auto& e = tr.frame(3.0);
  EXPECT_GE(e.liveS, 5.0);
  EXPECT_TRUE(std::isfinite(e.refS));
}

TEST(Symbolic, NoAllocationPerNoteOrFrame) {
  const auto piece = makePiece({0, 1, 2, 3, 0, 1});
  SymbolicTracker tr({}, piece);
  const auto live = perform(piece, 1.0, 8);
  // Warm up (the first notes), then count.
  std::size_t i = 0;
  for (; i < 20; ++i) tr.noteOn(live[i].t, live[i].pitch, 80);
  const std::size_t before = duet::test::allocationsOnThisThread();
  for (; i < live.size(); ++i) {
    tr.noteOn(live[i].t, live[i].pitch, 80);
    tr.frame(live[i].t + 0.01);
  }
  tr.cue(10.0);
  tr.frame(live.back().t + 1);
  EXPECT_EQ(duet::test::allocationsOnThisThread(), before);
}

}  // namespace
