// Motion generator benchmark: on violin parts it was not tuned on, do the right wrist's turns on
// the main bowing axis (x) fall on the strokes' onsets (each note, or each slur group)? F1 at
// delta = 1 frame (target >= 0.8), beside the paper's beat baseline (every beat an attack), and
// the generator's speed. Pieces: the demo part, generated parts (seeded: random rhythms,
// dynamics, rests, marked slurs, tempo changes) and, when ../shared/data is present, Beethoven's
// violin sonatas from Mutopia. Prints a table; not a test.
// Usage: duet-bench-generator [--shared DIR]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "animator/motion/generator.hpp"
#include "duet/eval_motion.hpp"
#include "duet/roles.hpp"

using namespace animator::motion;
namespace fs = std::filesystem;

namespace {
struct Case {
  std::string name;
  std::vector<BowNote> notes;
  BeatGrid grid;
};

// A generated part: phrases of notes of random lengths (16ths to halves) at a random tempo,
// dynamics that swell, rests between phrases, some runs marked slurred.
Case generatedPart(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double beat = 60.0 / (60 + 100 * u(rng));  // 60..160 bpm
  Case c{"generated-" + std::to_string(seed), {}, BeatGrid::regular(beat, 4, 400)};
  double t = 0.5;
  while (t < 180) {
    const int phrase = 4 + static_cast<int>(u(rng) * 12);
    bool slurring = false;
    for (int k = 0; k < phrase; ++k) {
      const double lengths[] = {0.25, 0.5, 0.5, 1, 1, 2};
      const double len = lengths[static_cast<int>(u(rng) * 6)] * beat;
      if (u(rng) < 0.2) slurring = !slurring;
      BowNote n;
      n.start = t;
      n.end = t + len * (u(rng) < 0.3 ? 0.6 : 0.98);  // some detached, most legato
      n.key = 55 + static_cast<int>(u(rng) * 36);
      n.velocity = 40 + static_cast<int>(80 * (0.5 + 0.5 * std::sin(t / 3)));
      n.slurred = slurring && k > 0;
      c.notes.push_back(n);
      t += len;
    }
    t += beat * (1 + static_cast<int>(u(rng) * 3));  // a rest
  }
  return c;
}

Case fromMidi(const fs::path& p) {
  const auto f = duet::midi::read(p);
  const auto roles = duet::tools::detectRoles(f, {}, nullptr);
  return {p.stem().string(), bowNotes(f, roles.violinTrack), BeatGrid::of(f)};
}

std::vector<int> toFrames(const std::vector<double>& times, double fps, double until) {
  std::vector<int> out;
  for (double t : times)
    if (t <= until) {
      const int f = static_cast<int>(std::lround(t * fps));
      if (out.empty() || out.back() != f) out.push_back(f);
    }
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  fs::path shared = fs::path(DUET_SOURCE_DIR) / "../shared/data/duet-scores/mutopia/generated-midi";
  for (int i = 1; i + 1 < argc; i += 2)
    if (std::string(argv[i]) == "--shared") shared = argv[i + 1];
  std::vector<Case> cases;
  cases.push_back(fromMidi(fs::path(DUET_SOURCE_DIR) / "pieces/kreutzer-presto/score.mid"));
  for (unsigned seed : {101u, 202u, 303u, 404u, 505u}) cases.push_back(generatedPart(seed));
  if (fs::is_directory(shared))
    for (const auto& e : fs::directory_iterator(shared))
      if (e.path().extension() == ".mid") cases.push_back(fromMidi(e.path()));

  const GeneratorConfig cfg;
  std::printf("| piece | notes | strokes | F1 x (strokes) | F1 x (notes) | baseline F1 (beats) | frames | ms to generate |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  double minF1 = 1, worstMargin = 1e9;
  for (const auto& c : cases) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto gen = generateMotion(c.notes, c.grid, cfg);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::vector<double> x, strokeOn, noteOn;
    for (const auto& f : gen.poses.frames) x.push_back(f[kRWrist].x());
    for (const auto& s : gen.strokes) strokeOn.push_back(s.start);
    for (const auto& n : c.notes) noteOn.push_back(n.start);
    const double until = gen.poses.times.back();
    // The first stroke starts from rest: no turn can mark it.
    auto strokes = toFrames(strokeOn, cfg.fps, until);
    if (!strokes.empty()) strokes.erase(strokes.begin());
    auto notes = toFrames(noteOn, cfg.fps, until);
    if (!notes.empty()) notes.erase(notes.begin());
    const auto attacks = duet::tools::attackFrames(x);
    const auto f1 = duet::tools::scoreAttacks(strokes, attacks, 1);
    const auto f1Notes = duet::tools::scoreAttacks(notes, attacks, 1);
    const auto baseline = duet::tools::scoreAttacks(strokes, toFrames(c.grid.beats, cfg.fps, until), 1);
    std::printf("| %s | %zu | %zu | %.3f | %.3f | %.3f | %zu | %.1f |\n", c.name.c_str(), c.notes.size(), gen.strokes.size(),
                f1.f1, f1Notes.f1, baseline.f1, gen.poses.size(), ms);
    minF1 = std::min(minF1, f1.f1);
    worstMargin = std::min(worstMargin, f1.f1 - baseline.f1);
  }
  std::printf("\nlowest F1 on strokes: %.3f (target >= 0.8); smallest margin over the beat baseline: %.3f\n", minF1, worstMargin);
  return 0;
}
