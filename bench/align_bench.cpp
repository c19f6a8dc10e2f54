// Offline alignment benchmark: a long rehearsal (10 minutes or more) aligned to the synthesized
// reference as `duet prepare` does (tracker/alignment.hpp: features and onsets, multiscale DTW,
// onset anchors). Prints wall time, peak memory (RSS) and
// accuracy against the known warp of the rendered rehearsal (another soundfont, a tempo curve
// with rubato, a room).
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/cli.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "common/error.hpp"
#include "tracker/alignment.hpp"
#include "tracker/dtw.hpp"
#include "tracker/features.hpp"

namespace fs = std::filesystem;
using namespace duet;

namespace {
double peakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}
}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<cli::Option> opts = {{"--midi", "FILE", "piece (default: the Kreutzer movement from ../shared, else the demo piece repeated)"},
                                           {"--minutes", "M", "repeat the piece up to at least this long (default 10)"},
                                           {"--onsets", "W", "alignment.transcriptionWeight (default: duet prepare's; 0: the features alone)"},
                                           {"--help", "", "show this help"}};
    cli::Args a(argc, argv, opts);
    if (a.has("--help")) {
      std::cout << cli::usage("Usage: duet-bench-align [--midi FILE] [--minutes M]", opts);
      return 0;
    }
    fs::path midiPath = a.value("--midi", "");
    if (midiPath.empty()) {
      for (const char* c : {"../shared/data/duet-scores/mutopia/generated-midi/BeethovenLv_O47_Violinsonata_No9_1.mid"})
        if (fs::exists(c)) midiPath = c;
      if (midiPath.empty()) midiPath = DUET_SOURCE_DIR "/pieces/kreutzer-presto/score.mid";
    }
    const double minutes = a.number("--minutes", 10);
    const auto score = midi::read(midiPath);
    std::vector<int> piano;
    for (std::size_t i = 0; i < score.tracks.size(); ++i)
      if (!score.tracks[i].notes.empty() && score.tracks[i].program != 40) piano.push_back(static_cast<int>(i));
    const int rate = 22050;
    // Reference: the score's piano; rehearsal: another piano, rubato, a room. Repeat both until
    // the rehearsal is long enough (repeats make the alignment harder, not easier).
    tools::RenderOptions ro;
    ro.tracks = piano;
    ro.soundfont = animator::synth::resolveSoundfont("fluid");
    ro.tailSeconds = 0.5;
    tools::RenderOptions rr = ro;
    rr.soundfont = animator::synth::resolveSoundfont("timgm");
    rr.curve = TempoCurve::parse("beat,ratio\n0,0.9\n40,1.05\n80,0.85\n120,1.0\n200,0.92\n300,1.08\n400,0.95\n", "rubato");
    std::cerr << "align-bench: rendering " << midiPath.filename().string() << "\n";
    auto ref = tools::renderMidi(score, ro);
    auto reh = tools::renderMidi(score, rr);
    tools::RoomOptions room;
    room.rt60Seconds = 0.8;
    room.noiseDb = -55;
    tools::applyRoom(reh.audio, room);
    auto refMono = audio::resample(audio::mixToMono(ref.audio), ref.audio.sampleRate, rate);
    auto rehMono = audio::resample(audio::mixToMono(reh.audio), reh.audio.sampleRate, rate);
    const double refLen = double(refMono.size()) / rate, rehLen = double(rehMono.size()) / rate;
    int reps = 1;
    std::vector<float> refAll = refMono, rehAll = rehMono;
    while (double(rehAll.size()) / rate < minutes * 60) {
      refAll.insert(refAll.end(), refMono.begin(), refMono.end());
      rehAll.insert(rehAll.end(), rehMono.begin(), rehMono.end());
      ++reps;
    }
    refMono.clear();
    rehMono.clear();
    tracker::FeatureConfig fc;
    tracker::AlignmentConfig ac;  // duet prepare's defaults
    ac.transcriptionWeight = a.number("--onsets", ac.transcriptionWeight);
    if (ac.transcriptionWeight < 0 || ac.transcriptionWeight > 1) throw UsageError("--onsets must be in [0, 1]");
    if (ac.transcriptionWeight == 0) ac.anchorThreshold = 0;  // the anchors need the transcription
    const auto tf = std::chrono::steady_clock::now();
    auto fRef = tracker::alignmentFrames(refAll, fc, ac);
    auto fReh = tracker::alignmentFrames(rehAll, fc, ac);
    const double framesWall = std::chrono::duration<double>(std::chrono::steady_clock::now() - tf).count();
    const std::size_t nRef = fRef.rows, nReh = fReh.rows;
    refAll.clear();
    rehAll.clear();
    refAll.shrink_to_fit();
    rehAll.shrink_to_fit();
    const double rssBefore = peakRssMb();
    const auto t0 = std::chrono::steady_clock::now();
    const auto path = tracker::alignFrames(fReh, fRef, fc, ac);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Accuracy: for each path point, the reference time the rehearsal frame truly corresponds to.
    const double hop = fc.hopSeconds();
    std::vector<double> errs;
    for (const auto& [i, j] : path.points) {
      const double r = (i + 1) * hop;
      const int rep = static_cast<int>(r / rehLen);
      const double local = r - rep * rehLen;
      const double trueRef = rep * refLen + reh.liveToReference(local);
      if (local > rehLen - 1.0) continue;  // the tail between repeats
      errs.push_back(std::abs((j + 1) * hop - trueRef) * 1000);
    }
    std::sort(errs.begin(), errs.end());
    double mean = 0;
    for (double e : errs) mean += e;
    mean /= std::max<std::size_t>(1, errs.size());
    std::printf("rehearsal %.1f min (%d x %.0f s), reference %.1f min: %zu x %zu frames\n", nReh * hop / 60, reps, rehLen,
                nRef * hop / 60, nReh, nRef);
    // Working memory of the finest level: one direction byte per band cell, a row offset per
    // rehearsal frame, two cost rows of reference length, the path; coarser levels are smaller.
    const double dtwMb = (path.cellsVisited + nReh * 8.0 + 2.0 * nRef * 8 + path.points.size() * 8.0) / 1e6;
    std::printf("frames (%s) of both: %.1f s, %.0fx real time over the two\n",
                ac.transcriptionWeight >= 1  ? "basic-pitch's onsets"
                : ac.transcriptionWeight > 0 ? "features and basic-pitch's onsets"
                                             : "features",
                framesWall, 2 * nReh * hop / framesWall);
    std::printf("multiscale DTW (and the onset anchors): %.2f s, %zu band cells, working memory %.1f MB (finest level); process peak RSS\n"
                "  %.0f MB before the DTW, %.0f MB after (the rendered audio dominates)\n",
                wall, path.cellsVisited, dtwMb, rssBefore, peakRssMb());
    std::printf("accuracy on the known warp: mean %.1f ms, median %.1f ms, p95 %.1f ms, %.1f%% within 50 ms\n", mean,
                errs[errs.size() / 2], errs[static_cast<std::size_t>(0.95 * errs.size())],
                100.0 * std::count_if(errs.begin(), errs.end(), [](double e) { return e <= 50; }) / errs.size());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "duet-bench-align: " << e.what() << "\n";
    return 1;
  }
}
