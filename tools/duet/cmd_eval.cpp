// duet eval trace | motion | onsets | tracking: the paper's metrics and the project's own.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <thread>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/cli.hpp"
#include "common/config.hpp"
#include "common/device/device.hpp"
#include "common/data_dir.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "animator/motion/body.hpp"
#include "animator/render/renderer.hpp"
#include "duet/eval.hpp"
#include "duet/eval_tracking.hpp"
#include "duet/eval_motion.hpp"
#include "animator/motion/audio_model.hpp"
#include "animator/motion/generator.hpp"
#include "duet/motion_data.hpp"
#include "duet/pose_video.hpp"
#include "duet/prepare.hpp"
#include "duet/relay.hpp"
#include "duet/render.hpp"
#include "plot/plot.hpp"
#include "duet/room.hpp"
#include "protocol/v1/messages.hpp"

#include "commands.hpp"
#include "common/app.hpp"

namespace duet::commands {
using duet::cli::Option;

int cmdEvalTrace(int argc, char** argv) {
  const std::vector<Option> opts = {{"--trace", "FILE", "tracker trace CSV (required)"},
                                    {"--truth", "FILE", "truth CSV from 'duet render --truth' (required)"},
                                    {"--plot", "PNG", "draw position and lag over time"},
                                    {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet eval trace", "Usage: duet eval trace --trace trace.csv --truth truth.csv", opts, argc, argv, 3);
  const auto frames = duet::tools::readTrace(a.require("--trace"));
  const auto truth = duet::tools::readTruth(a.require("--truth"));
  const auto score = duet::tools::scoreTracking(frames, truth);
  if (auto p = a.get("--plot")) duet::tools::plotTracking(frames, truth, *p, "Tracking: " + std::filesystem::path(a.require("--trace")).filename().string());
  std::cout << score.toJson().dump() << std::endl;
  return 0;
}

int cmdEvalMotion(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--pred", "FILE", "predicted pose CSV (required)"},
      {"--truth", "FILE", "true pose CSV, the frames scored (required)"},
      {"--delta", "N", "a predicted attack within +-N frames of a true one is a hit (default 1, as the paper)"},
      {"--midi", "FILE", "the score: its quarter-note beats are the baseline's attacks"},
      {"--beats", "FILE", "beat times in seconds, one per line (instead of --midi)"},
      {"--plot", "PNG", "draw the right wrist's trajectories with the attacks marked"},
      {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet eval motion", "Usage: duet eval motion --pred A.csv --truth B.csv [--delta 1] [--midi ref.mid | --beats FILE] [--plot out.png]\n"
                                  "The paper's motion metrics: mean L1 distance of the joints, bowing-attack F1 per axis\n"
                                  "(the right wrist turning), and the beat baseline beside them. Prints one JSON object.", opts, argc, argv, 3);
  if (a.has("--midi") && a.has("--beats")) throw duet::UsageError("--midi and --beats exclude each other");
  const double delta = a.number("--delta", 1);
  if (delta < 0 || delta > 100 || delta != std::floor(delta)) throw duet::UsageError("--delta must be a whole number of frames in [0, 100]");
  const auto pred = animator::motion::readPoseCsv(a.require("--pred"));
  const auto truth = animator::motion::readPoseCsv(a.require("--truth"));
  std::vector<double> beats;
  if (auto m = a.get("--midi")) {
    const auto f = duet::midi::read(*m);
    for (double b = 0; f.tempo.beatsToSeconds(b) <= f.durationSeconds + 1e-9; b += 1) beats.push_back(f.tempo.beatsToSeconds(b));
  } else if (auto bf = a.get("--beats")) {
    beats = duet::tools::readBeats(*bf);
  }
  const auto score = duet::tools::scoreMotion(pred, truth, static_cast<int>(delta), beats);
  if (auto p = a.get("--plot"))
    duet::tools::plotMotion(pred, truth, static_cast<int>(delta), *p,
                            "Bowing attacks: " + std::filesystem::path(a.require("--pred")).filename().string());
  std::cout << score.toJson().dump() << std::endl;
  return 0;
}

int cmdEvalOnsets(int argc, char** argv) {
  const std::vector<Option> opts = {{"--notes", "FILE", "note log of 'duet-animator --notes' (required)"},
                                    {"--truth", "FILE", "truth CSV of the live take, from 'duet render --truth' (required)"},
                                    {"--midi", "FILE", "the score, to count violin notes that never sounded"},
                                    {"--plot", "PNG", "draw the onset lag over time"},
                                    {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet eval onsets", "Usage: duet eval onsets --notes notes.csv --truth truth.csv [--midi score.mid]", opts, argc, argv, 3);
  const auto notes = duet::tools::readNotes(a.require("--notes"));
  const auto truth = duet::tools::readTruth(a.require("--truth"));
  std::vector<double> expected;
  if (auto m = a.get("--midi")) {
    const auto f = duet::midi::read(*m);
    const auto roles = duet::tools::detectRoles(f, {}, nullptr);
    if (roles.violinTrack >= 0)
      for (const auto& e : f.tracks[static_cast<std::size_t>(roles.violinTrack)].events)
        if (e.kind == duet::midi::EventKind::kNoteOn && e.b > 0) expected.push_back(e.seconds);
  }
  const auto score = duet::tools::scoreOnsets(notes, truth, expected);
  if (auto p = a.get("--plot")) duet::tools::plotOnsets(notes, truth, *p, "Violin onsets: " + std::filesystem::path(a.require("--notes")).filename().string());
  std::cout << score.toJson().dump() << std::endl;
  return 0;
}

int cmdEvalTracking(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--record", "FILE", "duet recording: live piano left, violin right ('duet-animator --record') (required)"},
      {"--bundle", "DIR", "the piece's bundle: score, roles, reference piano, feature config (required)"},
      {"--soundfont", "FILE|NAME", "soundfont to render the reference violin with (use the animator's)"},
      {"--plot", "PNG", "draw latency (16ths) and tempo (bpm) over time, bar lines marked"},
      {"--csv", "FILE", "write live_s,ref_s,latency_ms,latency_16ths,bpm per violin onset"},
      {"--config", "FILE", "JSON with \"alignment\" and/or \"dtw\" sections, as configs/prepare.json (default here: alignment.transcriptionWeight 0.9, for a microphone that hears the violin)"},
      {"--help", "", "show this help"}};
  const auto a = duet::app::parseTable("duet eval tracking",
        "Usage: duet eval tracking --record duet.wav --bundle DIR [--plot latency.png]\n"
        "The paper's assessment: latency of the virtual violin against the live piano's timing.",
        opts, argc, argv, 3);
  const auto bundle = duet::bundle::Bundle::open(a.require("--bundle"));
  const auto& m = bundle.manifest();
  const auto score = duet::midi::read(bundle.file(m.midi));
  if (m.roles.violinTrack < 0) throw duet::Error(a.require("--bundle") + ": the piece has no violin part");
  tracker::FeatureConfig fc;
  {
    duet::config::Errors errors;
    duet::config::Reader r(&m.featureConfig, "features", errors.sink());
    tracker::readBundleConfig(m.featureConfig, r, fc);
    errors.throwIfErrors(bundle.file("manifest.json").string());
  }
  tracker::AlignmentConfig ac = duet::tools::concertAlignment();
  tracker::DtwConfig dtw;
  if (auto c = a.get("--config")) {
    const auto j = duet::config::loadJsonFile(*c);
    duet::config::Errors errors;
    duet::config::Reader root(&j, "", errors.sink());
    auto al = root.child("alignment");
    tracker::readConfig(al, ac);
    auto d = root.child("dtw");
    tracker::readConfig(d, dtw);
    root.child("features");  // a prepare config is accepted as it is: its other sections are
    root.child("motion");    // the bundle's business
    root.finish();
    errors.throwIfErrors(*c);
  }
  const int rate = fc.sampleRate;
  const auto rec = duet::audio::read(a.require("--record"));
  if (rec.channels != 2)
    throw duet::Error(a.require("--record") + ": a duet recording has 2 channels (piano, violin), this has " +
                      std::to_string(rec.channels));
  auto channel = [&](int c) {
    std::vector<float> x(rec.frames());
    for (std::size_t i = 0; i < x.size(); ++i) x[i] = rec.samples[2 * i + static_cast<std::size_t>(c)];
    return duet::audio::resample(x, rec.sampleRate, rate);
  };
  duet::tools::DuetRecording d;
  d.livePiano = channel(0);
  d.liveViolin = channel(1);
  d.refPiano = duet::audio::readMono(bundle.file("reference-piano.wav"), rate);
  std::cerr << "eval tracking: rendering the reference violin\n";
  duet::tools::RenderOptions ro;
  ro.tracks = {m.roles.violinTrack};
  ro.soundfont = animator::synth::resolveSoundfont(a.value("--soundfont", ""));
  ro.tailSeconds = 1.0;
  const auto violin = duet::tools::renderMidi(score, ro);
  d.refViolin = duet::audio::resample(duet::audio::mixToMono(violin.audio), violin.audio.sampleRate, rate);
  const auto result = duet::tools::assessDuet(d, score, m.roles.violinTrack, fc, ac, dtw,
                                              [](const std::string& s) { std::cerr << "eval tracking: " << s << "\n"; });
  if (auto p = a.get("--plot"))
    duet::tools::plotDuet(result, *p, "Violin latency and tempo: " + std::filesystem::path(a.require("--record")).filename().string());
  if (auto c = a.get("--csv")) {
    std::ofstream out(*c);
    if (!out) throw duet::Error(*c + ": cannot write");
    out << "live_s,ref_s,latency_ms,latency_16ths,bpm\n";
    for (const auto& p : result.onsets)
      out << p.liveS << "," << p.refS << "," << p.latencyS * 1000 << "," << p.sixteenths << "," << p.bpm << "\n";
  }
  std::cout << result.toJson().dump() << std::endl;
  return 0;
}

int cmdEval(int argc, char** argv) {
  const std::string what = argc >= 3 ? argv[2] : "";
  if (what == "--help" || what == "-h") {
    std::cout << "Usage: duet eval WHAT [options]   (duet eval WHAT --help for its options)\n\n"
                 "  trace     a tracker trace against the truth of a rendered take (error, lock-on, plot)\n"
                 "  onsets    the violin's notes as they sounded against the truth (onset lag, plot)\n"
                 "  tracking  the paper's assessment of a recorded duet: latency and tempo (no truth needed)\n"
                 "  motion    a predicted pose sequence against a true one (the paper's L1 and attack F1)\n";
    return 0;
  }
  if (what == "trace") return cmdEvalTrace(argc, argv);
  if (what == "onsets") return cmdEvalOnsets(argc, argv);
  if (what == "motion") return cmdEvalMotion(argc, argv);
  if (what == "tracking") return cmdEvalTracking(argc, argv);
  throw duet::UsageError("usage: duet eval trace|onsets|tracking|motion ... (duet eval WHAT --help)");
}

}  // namespace duet::commands
