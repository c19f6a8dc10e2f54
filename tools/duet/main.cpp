// duet: the offline tool. Subcommands: render, prepare, mix, excerpt, inspect, eval, play, relay.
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

namespace {
using duet::cli::Option;
std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

const char* kTopUsage =
    "duet: offline tool of the Duet system.\n\n"
    "Usage: duet COMMAND [options]   (duet COMMAND --help for its options)\n\n"
    "Commands:\n"
    "  render    render a MIDI file (all or some tracks) to audio with FluidSynth, optionally on a\n"
    "            tempo curve and in a simulated room, with the exact timing written alongside\n"
    "  prepare   make a piece bundle: roles, reference piano, rehearsal alignment, features\n"
    "  mix       mix audio files into one stereo WAV (sample 0 of each at time 0)\n"
    "  excerpt   cut a self-contained excerpt [start, end) in bars out of a MIDI file\n"
    "  inspect   list a MIDI file's tracks, programs, notes and the roles prepare would give\n"
    "  eval      eval trace: tracking error of a trace against a render's known truth\n"
    "            eval onsets: when the violin's notes sounded against the pianist's timing\n"
    "            eval motion: L1 and bowing-attack F1 of a pose sequence against another\n"
    "            eval tracking: the paper's latency assessment of a duet recording\n"
    "  play      play an audio file to an output device (the speakers, or a JACK port)\n"
    "  motion    the violinist's body motion (pose CSV) from the violin part, or from its sound\n"
    "  motion-data  training data for the audio-to-body model (random parts, sound, motion)\n"
    "  pose      the violinist's pose from a rehearsal video (2-D keypoints, optional 3-D lifting)\n"
    "  relay     a fault-injecting UDP relay (loss, bursts, gaps, delay, jitter, duplicates)\n"
    "  avatar    write the project's own avatar as glTF, or render one frame of an avatar playing\n\n"
    "Options: --help, --version\n";

void progressLine(const std::string& what, double frac) {
  std::cerr << "\r" << what << " " << static_cast<int>(std::lround(frac * 100)) << "%" << std::flush;
  if (frac >= 1.0) std::cerr << "\n";
}

std::vector<int> tracksFor(const std::string& choice, const duet::midi::File& f) {
  if (choice == "all") return {};
  if (choice == "piano" || choice == "violin") {
    std::vector<std::string> warnings;
    const auto roles = duet::tools::detectRoles(f, {}, &warnings);
    if (choice == "piano") return roles.pianoTracks;
    if (roles.violinTrack < 0) throw duet::Error("--tracks violin: the file has no violin part");
    return {roles.violinTrack};
  }
  return duet::tools::parseTrackList(choice, "--tracks");
}

int cmdRender(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--midi", "FILE", "MIDI file to render (required)"},
      {"--out", "FILE", "output audio file, WAV or FLAC (required)"},
      {"--tracks", "LIST", "all (default), piano, violin, or track numbers like 2,3"},
      {"--soundfont", "FILE|NAME", "soundfont file, or fluid / timgm / musescore / csound (default: fluid)"},
      {"--tempo-curve", "FILE", "performance tempo: 'beat,bpm' or 'beat,ratio' CSV"},
      {"--lead-in", "SECONDS", "silence before the music (default 0)"},
      {"--sample-rate", "HZ", "output rate (default 44100)"},
      {"--gain", "G", "FluidSynth gain (default 0.5)"},
      {"--room", "RT60", "simulated room: reverberation time in seconds (default none)"},
      {"--room-wet-db", "DB", "reverb tail level relative to the direct sound (default -6)"},
      {"--noise-db", "DBFS", "add white noise at this RMS level (e.g. -50)"},
      {"--seed", "N", "random seed of the room and noise (default 1)"},
      {"--truth", "FILE", "write live_s,reference_s,reference_beats of the render"},
      {"--help", "", "show this help"},
  };
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet render --midi FILE --out FILE [options]", opts);
    return 0;
  }
  const auto midi = duet::midi::read(a.require("--midi"));
  const std::string outPath = a.require("--out");
  duet::tools::RenderOptions ro;
  ro.tracks = tracksFor(a.value("--tracks", "all"), midi);
  ro.soundfont = animator::synth::resolveSoundfont(a.value("--soundfont", ""));
  if (auto c = a.get("--tempo-curve")) ro.curve = duet::TempoCurve::load(*c);
  ro.leadInSeconds = a.number("--lead-in", 0.0);
  ro.sampleRate = static_cast<int>(a.number("--sample-rate", 44100));
  ro.gain = a.number("--gain", 0.5);
  if (ro.leadInSeconds < 0 || ro.leadInSeconds > 600) throw duet::UsageError("--lead-in must be in [0, 600]");
  if (ro.sampleRate < 8000 || ro.sampleRate > 192000) throw duet::UsageError("--sample-rate must be in [8000, 192000]");
  if (!(ro.gain > 0 && ro.gain <= 10)) throw duet::UsageError("--gain must be in (0, 10]");
  auto result = duet::tools::renderMidi(midi, ro, [](double f) { progressLine("render: synthesizing", f); });
  duet::tools::RoomOptions room;
  room.rt60Seconds = a.number("--room", 0.0);
  room.wetDb = a.number("--room-wet-db", -6.0);
  room.noiseDb = a.number("--noise-db", -200.0);
  room.seed = static_cast<std::uint32_t>(a.number("--seed", 1));
  if (room.rt60Seconds < 0 || room.rt60Seconds > 10) throw duet::UsageError("--room must be in [0, 10] seconds");
  if (room.rt60Seconds > 0 || room.noiseDb > -200) {
    std::cerr << "render: applying room (RT60 " << room.rt60Seconds << " s, noise " << room.noiseDb << " dBFS)\n";
    duet::tools::applyRoom(result.audio, room);
  }
  duet::audio::write(outPath, result.audio);
  if (auto t = a.get("--truth")) duet::tools::writeTruth(*t, midi, result);
  std::cerr << "render: wrote " << outPath << " (" << result.audio.seconds() << " s, soundfont "
            << ro.soundfont.filename().string() << ")\n";
  return 0;
}

int cmdPrepare(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--midi", "FILE", "reference MIDI with piano and violin parts (required)"},
      {"--rehearsal", "FILE", "the pianist's rehearsal recording (default: the synthesized piano)"},
      {"--out", "DIR", "bundle folder to write (required)"},
      {"--piano-tracks", "LIST", "piano tracks, e.g. 2,3 (default: from GM programs / names)"},
      {"--violin-track", "N", "violin track, or -1 for none (default: from GM program / name)"},
      {"--soundfont", "FILE|NAME", "soundfont for the reference piano (default: fluid)"},
      {"--title", "TEXT", "piece title for the manifest"},
      {"--violin-reference", "DB|off", "also the rehearsal with the violin part mixed in, DB under the piano (default 6): the tracker's microphone hears the loudspeakers"},
      {"--motion", "POSES.csv", "the performer's body motion (pose CSV, see animator/README.md)"},
      {"--motion-audio", "FILE", "the soundtrack of the video the poses came from: aligns them to the reference"},
      {"--config", "FILE", "JSON with \"features\", \"alignment\", \"dtw\" and \"motion\" sections (configs/prepare.json)"},
      {"--help", "", "show this help"},
  };
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet prepare --midi ref.mid [--rehearsal piano.wav] --out BUNDLE", opts);
    return 0;
  }
  duet::tools::PrepareOptions po;
  po.midi = a.require("--midi");
  po.out = a.require("--out");
  if (auto r = a.get("--rehearsal")) po.rehearsal = *r;
  po.soundfont = animator::synth::resolveSoundfont(a.value("--soundfont", ""));
  po.title = a.value("--title", "");
  if (auto v = a.get("--violin-reference")) {
    if (*v == "off") po.violinReferenceDb = std::nan("");
    else {
      po.violinReferenceDb = a.number("--violin-reference", 6);
      if (po.violinReferenceDb < -20 || po.violinReferenceDb > 60)
        throw duet::UsageError("--violin-reference must be off or a level in dB under the piano, -20 to 60");
    }
  }
  if (auto mo = a.get("--motion")) po.motion = *mo;
  if (auto ma = a.get("--motion-audio")) {
    if (!po.motion) throw duet::UsageError("--motion-audio needs --motion POSES.csv");
    po.motionAudio = *ma;
  }
  if (auto p = a.get("--piano-tracks")) po.roles.pianoTracks = duet::tools::parseTrackList(*p, "--piano-tracks");
  if (a.has("--violin-track")) {
    const double v = a.number("--violin-track", -1);
    if (v != std::floor(v) || v < -1) throw duet::UsageError("--violin-track must be a track number or -1");
    po.roles.violinTrack = static_cast<int>(v);
  }
  if (auto c = a.get("--config")) {
    const auto j = duet::config::loadJsonFile(*c);
    duet::config::Errors errors;
    duet::config::Reader root(&j, "", errors.sink());
    auto f = root.child("features");
    tracker::readConfig(f, po.features);
    auto mg = root.child("motion");
    animator::motion::readConfig(mg, po.generator);
    auto d = root.child("dtw");
    tracker::readConfig(d, po.dtw);
    auto al = root.child("alignment");
    tracker::readConfig(al, po.alignment);
    root.finish();
    errors.throwIfErrors(*c);
  }
  const auto rep = duet::tools::prepare(po, [](const std::string& s) { std::cerr << "prepare: " << s << "\n"; });
  for (const auto& w : rep.warnings) duet::log::warn(w);
  nlohmann::json summary = {{"bundle", po.out.string()},
                            {"piano_tracks", rep.roles.pianoTracks},
                            {"violin_track", rep.roles.violinTrack},
                            {"reference_s", rep.referenceSeconds},
                            {"rehearsal_s", rep.rehearsalSeconds},
                            {"align_s", rep.alignSeconds},  // the frames (the transcription) and the DTW
                            {"dtw_cells", rep.dtwCells},
                            {"dtw_mean_cost", rep.meanCost},
                            {"violin_reference_db", std::isfinite(po.violinReferenceDb) && rep.roles.violinTrack >= 0
                                                        ? nlohmann::json(po.violinReferenceDb) : nlohmann::json(nullptr)}};
  if (rep.motionFrames > 0) {
    summary["motion_frames"] = rep.motionFrames;
    if (rep.motionAlignCost >= 0) summary["motion_dtw_mean_cost"] = rep.motionAlignCost;
  }
  std::cout << summary.dump() << std::endl;
  return 0;
}

int cmdMotion(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--midi", "FILE", "the score with a violin part (the score-driven generator)"},
      {"--audio", "FILE", "the violin's sound (the learned model; with --model)"},
      {"--model", "FILE", "the audio-to-body model's weights (see animator/README.md; default: models/motion-lstm.bin in the data folder, common/data_dir.hpp)"},
      {"--no-stroke-shaping", "", "with --audio: the pose regression alone, without the attack heads' stroke shaping"},
      {"--out", "FILE", "pose CSV to write (required)"},
      {"--violin-track", "N", "the violin track (default: from GM program / name)"},
      {"--config", "FILE", "JSON with a \"motion\" section (see configs/README.md)"},
      {"--fps", "N", "frames per second (default 30)"},
      {"--dump-config", "", "print the generator's effective config and exit"},
      {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet motion --midi ref.mid --out poses.csv [--config FILE]\n"
                                  "       duet motion --audio violin.wav [--model weights.bin] [--no-stroke-shaping] --out poses.csv\n"
                                  "The violinist's body from the violin part: bow strokes (slur groups, speed from\n"
                                  "duration and dynamics, lifts in rests), string crossings, left-hand shifts, sway;\n"
                                  "or from the violin's sound through the paper's LSTM model (with attack heads that\n"
                                  "place the bow's turns, beyond the paper).", opts);
    return 0;
  }
  if (a.has("--audio")) {
    if (a.has("--midi")) throw duet::UsageError("--audio and --midi exclude each other");
    const std::filesystem::path modelPath = a.has("--model") ? std::filesystem::path(*a.get("--model"))
                                                             : duet::dataFile("models/motion-lstm.bin");
    const auto model = animator::motion::AudioModel::load(modelPath);
    const auto t0 = std::chrono::steady_clock::now();
    const auto mono = duet::audio::readMono(a.require("--audio"), model.mel().sampleRate);
    const auto mel = animator::motion::melSpectrogram(mono, model.mel());
    const auto poses = model.predict(mel, {.shapeStrokes = !a.has("--no-stroke-shaping")});
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    animator::motion::writePoseCsv(a.require("--out"), poses);
    std::cout << nlohmann::json{{"out", a.require("--out")}, {"frames", poses.size()}, {"model", modelPath.string()},
                                {"attack_heads", model.attackHeads()}, {"stroke_shaping", model.attackHeads() > 0 && !a.has("--no-stroke-shaping")},
                                {"seconds_of_audio", double(mono.size()) / model.mel().sampleRate}, {"compute_s", s}}.dump()
              << std::endl;
    return 0;
  }
  if (a.has("--model")) throw duet::UsageError("--model needs --audio FILE");
  if (a.has("--no-stroke-shaping")) throw duet::UsageError("--no-stroke-shaping needs --audio FILE");
  animator::motion::GeneratorConfig cfg;
  if (auto c = a.get("--config")) {
    const auto j = duet::config::loadJsonFile(*c);
    duet::config::Errors errors;
    duet::config::Reader root(&j, "", errors.sink());
    auto mg = root.child("motion");
    animator::motion::readConfig(mg, cfg);
    root.finish();
    errors.throwIfErrors(*c);
  }
  if (a.has("--fps")) {
    cfg.fps = a.number("--fps", 30);
    if (!(cfg.fps >= 1 && cfg.fps <= 240)) throw duet::UsageError("--fps must be in [1, 240]");
  }
  if (a.has("--dump-config")) {
    std::cout << nlohmann::json{{"motion", animator::motion::toJson(cfg)}}.dump(2) << "\n";
    return 0;
  }
  const auto f = duet::midi::read(a.require("--midi"));
  duet::tools::RoleChoice choice;
  if (a.has("--violin-track")) {
    const double v = a.number("--violin-track", -1);
    if (v != std::floor(v) || v < 0) throw duet::UsageError("--violin-track must be a track number");
    choice.violinTrack = static_cast<int>(v);
  }
  int violin = choice.violinTrack.value_or(-1);
  if (violin >= static_cast<int>(f.tracks.size()))
    throw duet::UsageError("--violin-track " + std::to_string(violin) + ": the file has " + std::to_string(f.tracks.size()) + " tracks");
  if (violin < 0) {
    try {
      violin = duet::tools::detectRoles(f, choice, nullptr).violinTrack;
    } catch (const duet::Error&) {
      // No piano part (a violin solo): the violin is the track with a violin program or name.
      for (std::size_t t = 0; t < f.tracks.size() && violin < 0; ++t) {
        std::string name = f.tracks[t].name;
        std::transform(name.begin(), name.end(), name.begin(), ::tolower);
        if (f.tracks[t].program == 40 || name.find("violin") != std::string::npos) violin = static_cast<int>(t);
      }
    }
  }
  if (violin < 0) throw duet::Error(a.require("--midi") + ": no violin part found (name it with --violin-track N)");
  const auto gen = animator::motion::generateMotion(f, violin, cfg);
  animator::motion::writePoseCsv(a.require("--out"), gen.poses);
  std::cout << nlohmann::json{{"out", a.require("--out")}, {"frames", gen.poses.size()}, {"fps", cfg.fps},
                              {"violin_track", violin}, {"strokes", gen.strokes.size()},
                              {"notes", animator::motion::bowNotes(f, violin).size()}}.dump()
            << std::endl;
  return 0;
}

int cmdMotionData(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--out", "DIR", "where to write the pieces and index.json (required)"},
      {"--seeds", "A-B", "the pieces' seeds, e.g. 1-40 (default 1-8)"},
      {"--seconds", "S", "length of each piece (default 60)"},
      {"--soundfonts", "LIST", "soundfonts cycled over the pieces (default fluid,timgm)"},
      {"--room", "RT60", "a simulated room on the sound: reverberation time in seconds (default none)"},
      {"--noise-db", "DBFS", "add white noise at this RMS level (e.g. -45)"},
      {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet motion-data --out DIR [--seeds 1-40] [--seconds 60]\n"
                                  "Random violin parts, their rendered sound (log-mel features) and their generated\n"
                                  "motion: the audio-to-body model's training and test data (scripts/train-motion).", opts);
    return 0;
  }
  duet::tools::MotionDataOptions o;
  o.out = a.require("--out");
  const std::string seeds = a.value("--seeds", "1-8");
  unsigned lo = 0, hi = 0;
  if (std::sscanf(seeds.c_str(), "%u-%u", &lo, &hi) != 2 || hi < lo || hi - lo > 10000)
    throw duet::UsageError("--seeds must be A-B with A <= B, e.g. 1-40");
  for (unsigned s2 = lo; s2 <= hi; ++s2) o.seeds.push_back(s2);
  o.seconds = a.number("--seconds", 60);
  if (!(o.seconds >= 5 && o.seconds <= 3600)) throw duet::UsageError("--seconds must be in [5, 3600]");
  std::string list = a.value("--soundfonts", "fluid,timgm");
  for (std::size_t p = 0; p <= list.size();) {
    const auto q = std::min(list.find(',', p), list.size());
    o.soundfonts.push_back(animator::synth::resolveSoundfont(list.substr(p, q - p)));
    p = q + 1;
  }
  o.room.rt60Seconds = a.number("--room", 0.0);
  o.room.noiseDb = a.number("--noise-db", -200.0);
  if (o.room.rt60Seconds < 0 || o.room.rt60Seconds > 10) throw duet::UsageError("--room must be in [0, 10] seconds");
  const auto frames = duet::tools::writeMotionData(o, [](const std::string& m) { std::cerr << "motion-data: " << m << "\n"; });
  std::cout << nlohmann::json{{"out", o.out.string()}, {"pieces", o.seeds.size()}, {"frames", frames}}.dump() << std::endl;
  return 0;
}

int cmdPose(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--video", "FILE", "the rehearsal video (required)"},
      {"--model", "FILE", "2-D keypoint model, COCO's 17 keypoints (ONNX; required)"},
      {"--lift", "FILE", "temporal 3-D lifting model (VideoPose3D-style; ONNX)"},
      {"--lift-frames", "N", "frames the lifting model takes (default 27)"},
      {"--input-size", "WxH", "the keypoint model's input (default 192x256)"},
      {"--no-normalize", "", "feed 0..1 RGB without ImageNet mean/std"},
      {"--out", "FILE", "pose CSV to write (required)"},
      {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet pose --video violinist.mp4 --model keypoints.onnx [--lift lift3d.onnx] --out poses.csv\n"
                                  "The paper's basic path: 2-D keypoints per frame (OpenCV DNN), optionally lifted to 3-D, mapped\n"
                                  "to the pose CSV's 15 joints. Then: duet prepare --motion poses.csv --motion-audio the-video's.wav", opts);
    return 0;
  }
  duet::tools::PoseVideoOptions o;
  o.video = a.require("--video");
  o.model = a.require("--model");
  if (auto l = a.get("--lift")) o.lift = *l;
  o.liftFrames = static_cast<int>(a.number("--lift-frames", 27));
  if (o.liftFrames < 1 || o.liftFrames > 1000) throw duet::UsageError("--lift-frames must be in [1, 1000]");
  const std::string size = a.value("--input-size", "192x256");
  if (std::sscanf(size.c_str(), "%dx%d", &o.inputW, &o.inputH) != 2 || o.inputW < 8 || o.inputH < 8 || o.inputW > 4096 || o.inputH > 4096)
    throw duet::UsageError("--input-size must be WxH, e.g. 192x256");
  o.normalize = !a.has("--no-normalize");
  duet::tools::PoseVideoReport rep;
  const auto seq = duet::tools::poseFromVideo(o, &rep, [](double f) { std::cerr << "\rpose: " << std::lround(100 * f) << "%" << std::flush; });
  std::cerr << "\r";
  animator::motion::writePoseCsv(a.require("--out"), seq);
  std::cout << nlohmann::json{{"out", a.require("--out")}, {"frames", rep.frames}, {"fps", rep.fps}, {"width", rep.width},
                              {"height", rep.height}, {"mean_score", rep.meanScore}, {"lifted", o.lift.has_value()}}.dump()
            << std::endl;
  return 0;
}

int cmdMix(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--out", "FILE", "stereo WAV to write (required)"},
      {"--input", "FILE[@PAN[@GAIN_DB]]", "an input; PAN in [-1, 1] (default 0), repeatable"},
      {"--help", "", "show this help"},
  };
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet mix --out duet.wav --input piano.wav@-0.3 --input violin.wav@0.3", opts);
    return 0;
  }
  const auto out = a.require("--out");
  const auto inputs = a.all("--input");
  if (inputs.empty()) throw duet::UsageError("mix: give at least one --input");
  duet::audio::Buffer mix{0, 2, {}};
  for (const auto& spec : inputs) {
    std::string path = spec;
    double pan = 0, gainDb = 0;
    if (auto at = spec.find('@'); at != std::string::npos) {
      path = spec.substr(0, at);
      std::string rest = spec.substr(at + 1);
      auto at2 = rest.find('@');
      pan = std::stod(rest.substr(0, at2));
      if (at2 != std::string::npos) gainDb = std::stod(rest.substr(at2 + 1));
      if (pan < -1 || pan > 1) throw duet::UsageError("mix: pan of '" + path + "' must be in [-1, 1]");
    }
    const auto b = duet::audio::read(path);
    if (mix.sampleRate == 0) mix.sampleRate = b.sampleRate;
    const auto mono = duet::audio::resample(duet::audio::mixToMono(b), b.sampleRate, mix.sampleRate);
    const double g = std::pow(10.0, gainDb / 20.0);
    const double angle = (pan + 1) * M_PI / 4;  // equal-power pan
    const float gl = static_cast<float>(g * std::cos(angle)), gr = static_cast<float>(g * std::sin(angle));
    if (mix.samples.size() < mono.size() * 2) mix.samples.resize(mono.size() * 2, 0.0f);
    for (std::size_t i = 0; i < mono.size(); ++i) {
      mix.samples[2 * i] += gl * mono[i];
      mix.samples[2 * i + 1] += gr * mono[i];
    }
  }
  duet::audio::write(out, mix);
  std::cerr << "mix: wrote " << out << " (" << mix.seconds() << " s)\n";
  return 0;
}

int cmdExcerpt(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--midi", "FILE", "source MIDI (required)"},
      {"--out", "FILE", "excerpt MIDI to write (required)"},
      {"--from-bar", "N", "first bar, 1-based (required)"},
      {"--to-bar", "N", "bar after the last one (required)"},
      {"--repeat", "N", "play the excerpt N times in a row (e.g. a long piece for an endurance run)"},
      {"--help", "", "show this help"},
  };
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet excerpt --midi IN --out OUT --from-bar N --to-bar M [--repeat N]", opts);
    return 0;
  }
  const auto f = duet::midi::read(a.require("--midi"));
  const double from = a.number("--from-bar", 0), to = a.number("--to-bar", 0);
  if (from < 1 || to <= from) throw duet::UsageError("excerpt: need 1 <= --from-bar < --to-bar");
  auto e = duet::midi::excerpt(f, f.beatsAtBar(from), f.beatsAtBar(to));
  const double times = a.number("--repeat", 1);
  if (times != std::floor(times) || times < 1 || times > 1000) throw duet::UsageError("--repeat must be a whole number in [1, 1000]");
  if (times > 1) e = duet::midi::repeat(e, static_cast<int>(times));
  duet::midi::write(a.require("--out"), e);
  std::cerr << "excerpt: bars " << from << " to " << to << ", " << e.durationSeconds << " s\n";
  return 0;
}

int cmdInspect(int argc, char** argv) {
  const std::vector<Option> opts = {{"--midi", "FILE", "MIDI file (required)"}, {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet inspect --midi FILE", opts);
    return 0;
  }
  const auto f = duet::midi::read(a.require("--midi"));
  nlohmann::json j = {{"format", f.format}, {"ticks_per_quarter", f.ticksPerQuarter},
                      {"duration_s", f.durationSeconds}, {"tempo_changes", f.tempo.points().size()},
                      {"bars", f.barAtBeats(f.tempo.secondsToBeats(f.durationSeconds)) - 1}};
  for (const auto& p : f.tempo.points())
    j["tempo"].push_back({{"beat", double(p.tick) / f.ticksPerQuarter}, {"seconds", p.seconds},
                          {"bpm", 60e6 / p.usPerQuarter}});
  for (const auto& ts : f.timeSignatures)
    j["time_signatures"].push_back({{"bar", f.barAtBeats(ts.beats)}, {"beat", ts.beats},
                                    {"signature", std::to_string(ts.numerator) + "/" + std::to_string(ts.denominator)}});
  for (std::size_t i = 0; i < f.tracks.size(); ++i) {
    const auto& t = f.tracks[i];
    j["tracks"].push_back({{"index", i}, {"name", t.name}, {"program", t.program},
                           {"program_name", duet::midi::gmProgramName(t.program)}, {"notes", t.notes.size()},
                           {"first_note_s", t.notes.empty() ? 0.0 : t.notes.front().onSeconds}});
  }
  std::vector<std::string> warnings;
  try {
    const auto roles = duet::tools::detectRoles(f, {}, &warnings);
    j["roles"] = {{"piano_tracks", roles.pianoTracks}, {"violin_track", roles.violinTrack}};
  } catch (const duet::Error& e) {
    j["roles"] = {{"error", e.what()}};
  }
  if (!warnings.empty()) j["warnings"] = warnings;
  std::cout << j.dump(2) << std::endl;
  return 0;
}

int cmdEvalTrace(int argc, char** argv) {
  const std::vector<Option> opts = {{"--trace", "FILE", "tracker trace CSV (required)"},
                                    {"--truth", "FILE", "truth CSV from 'duet render --truth' (required)"},
                                    {"--plot", "PNG", "draw position and lag over time"},
                                    {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 3);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet eval trace --trace trace.csv --truth truth.csv", opts);
    return 0;
  }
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
  duet::cli::Args a(argc, argv, opts, 3);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet eval motion --pred A.csv --truth B.csv [--delta 1] [--midi ref.mid | --beats FILE] [--plot out.png]\n"
                                  "The paper's motion metrics: mean L1 distance of the joints, bowing-attack F1 per axis\n"
                                  "(the right wrist turning), and the beat baseline beside them. Prints one JSON object.", opts);
    return 0;
  }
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
  duet::cli::Args a(argc, argv, opts, 3);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet eval onsets --notes notes.csv --truth truth.csv [--midi score.mid]", opts);
    return 0;
  }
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
  duet::cli::Args a(argc, argv, opts, 3);
  if (a.has("--help")) {
    std::cout << duet::cli::usage(
        "Usage: duet eval tracking --record duet.wav --bundle DIR [--plot latency.png]\n"
        "The paper's assessment: latency of the virtual violin against the live piano's timing.",
        opts);
    return 0;
  }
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
  if (what == "trace") return cmdEvalTrace(argc, argv);
  if (what == "onsets") return cmdEvalOnsets(argc, argv);
  if (what == "motion") return cmdEvalMotion(argc, argv);
  if (what == "tracking") return cmdEvalTracking(argc, argv);
  throw duet::UsageError("usage: duet eval trace|onsets|tracking|motion ... (duet eval WHAT --help)");
}

int cmdAvatar(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--out", "FILE", "write the project's own avatar as glTF 2.0 (.gltf or .glb)"},
      {"--avatar", "FILE", "a glTF/VRM avatar to render instead of the project's own"},
      {"--bone-map", "JSON", "for an avatar not named as VRM's humanoid: {\"hips\": \"NodeName\", ...}"},
      {"--png", "FILE", "render one frame of the avatar playing (needs a display: xvfb-run -a)"},
      {"--poses", "CSV", "the pose for --png: a pose file, at --time"},
      {"--time", "SECONDS", "reference time in --poses (default 0)"},
      {"--bow", "X", "without --poses: the bow arm from -1 (frog) to 1 (tip) (default 0)"},
      {"--string", "N", "the string bowed: 0 G, 1 D, 2 A, 3 E (default 2)"},
      {"--size", "WxH", "image size for --png (default 640x360)"},
      {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help") || (!a.has("--out") && !a.has("--png"))) {
    std::cout << duet::cli::usage("Usage: duet avatar --out avatar.glb | --png frame.png [--avatar FILE] [--poses poses.csv --time T]", opts);
    return a.has("--help") ? 0 : 2;
  }
  const animator::avatar::BoneMap boneMap =
      a.has("--bone-map") ? animator::avatar::readBoneMap(a.require("--bone-map")) : animator::avatar::BoneMap{};
  const auto av = a.has("--avatar") ? animator::avatar::loadGltf(a.require("--avatar"), boneMap) : animator::avatar::makeDefaultAvatar();
  if (auto o = a.get("--out")) {
    animator::avatar::writeGltf(av, *o);
    std::cerr << "avatar: wrote " << *o << "\n";
  }
  if (auto png = a.get("--png")) {
    int w = 640, h = 360;
    const std::string size = a.value("--size", "640x360");
    if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192)
      throw duet::UsageError("--size must be WxH, e.g. 640x360");
    animator::motion::PoseFrame src = animator::motion::playingPose(a.number("--bow", 0.0));
    if (auto p = a.get("--poses")) {
      auto seq = animator::motion::readPoseCsv(*p);
      src = seq.at(a.number("--time", 0.0));
    }
    animator::motion::Body body(av.rig);
    const auto& f = body.still(src, static_cast<int>(a.number("--string", 2)));
    animator::render::RendererConfig rc;
    rc.width = w;
    rc.height = h;
    animator::render::Renderer r(rc, av);
    r.draw(*f.pose, f.instruments);
    std::vector<std::uint8_t> rgb;
    r.readPixels(rgb);
    plot::writeRgbPng(*png, w, h, rgb.data());
    std::cerr << "avatar: rendered " << *png << " (" << r.glRenderer() << ")\n";
  }
  return 0;
}

int cmdRelay(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--listen", "HOST:PORT", "where to receive (default 127.0.0.1:0)"},
      {"--forward", "HOST:PORT", "where to send (required)"},
      {"--loss", "P", "drop each datagram with probability P (0..1)"},
      {"--burst", "P:LEN", "enter a burst of losses with probability P per datagram, LEN datagrams long on average"},
      {"--gap", "START:SECONDS", "drop everything for SECONDS from START s after the first datagram"},
      {"--delay", "SECONDS", "hold every datagram this long"},
      {"--jitter", "SECONDS", "plus a uniform random 0..SECONDS (reorders when > the packet interval)"},
      {"--duplicate", "P", "send a datagram twice with probability P"},
      {"--seed", "N", "random seed (default 1)"},
      {"--port-file", "FILE", "write the bound port here"},
      {"--idle-exit", "SECONDS", "stop when nothing came for this long after the first datagram"},
      {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet relay --forward HOST:PORT [--listen HOST:PORT] [--loss 0.2] [--gap 20:1] ...\n"
                                  "A fault-injecting UDP relay, for tests and benchmarks.", opts);
    return 0;
  }
  duet::tools::FaultConfig f;
  auto prob = [&](const char* name, double& out) {
    out = a.number(name, out);
    if (!(out >= 0 && out <= 1)) throw duet::UsageError(std::string(name) + " must be in [0, 1]");
  };
  auto pair = [&](const char* name, double& x, double& y) {
    const auto v = a.get(name);
    if (!v) return;
    const auto colon = v->find(':');
    try {
      if (colon == std::string::npos) throw std::invalid_argument(*v);
      x = std::stod(v->substr(0, colon));
      y = std::stod(v->substr(colon + 1));
    } catch (const std::exception&) {
      throw duet::UsageError(std::string(name) + " expects A:B, got '" + *v + "'");
    }
    if (!(x >= 0 && y >= 0)) throw duet::UsageError(std::string(name) + " values must be >= 0");
  };
  prob("--loss", f.loss);
  prob("--duplicate", f.duplicate);
  pair("--burst", f.burstStart, f.burstLength);
  if (f.burstStart > 1) throw duet::UsageError("--burst probability must be in [0, 1]");
  pair("--gap", f.gapStart, f.gapSeconds);
  f.delaySeconds = a.number("--delay", 0.0);
  f.jitterSeconds = a.number("--jitter", 0.0);
  if (!(f.delaySeconds >= 0 && f.delaySeconds <= 10 && f.jitterSeconds >= 0 && f.jitterSeconds <= 10))
    throw duet::UsageError("--delay and --jitter must be in [0, 10] seconds");
  f.seed = static_cast<std::uint64_t>(a.number("--seed", 1.0));
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  const auto st = duet::tools::runRelay(a.value("--listen", "127.0.0.1:0"), a.require("--forward"), f,
                                        a.value("--port-file", ""), g_stop, a.number("--idle-exit", 0.0));
  std::cout << nlohmann::json{{"received", st.received}, {"forwarded", st.forwarded}, {"dropped", st.dropped},
                              {"duplicated", st.duplicated}}.dump()
            << std::endl;
  return 0;
}

int cmdPlay(int argc, char** argv) {
  const std::vector<Option> opts = {{"--input", "FILE", "audio file to play (required)"},
                                    {"--device", "NAME", "output device: 'default' (default) or part of its name"},
                                    {"--client", "NAME", "JACK client name (default duet-play)"},
                                    {"--help", "", "show this help"}};
  duet::cli::Args a(argc, argv, opts, 2);
  if (a.has("--help")) {
    std::cout << duet::cli::usage("Usage: duet play --input live.wav [--device NAME]", opts);
    return 0;
  }
  auto b = duet::audio::read(a.require("--input"));
  duet::device::PortAudioSession pa(a.value("--client", "duet-play"));
  const std::string dev = a.value("--device", "default");
  // Play at the device's own rate (a JACK server runs at one rate for every client).
  const int idx = pa.find(dev, false);
  for (const auto& d : pa.devices())
    if (d.index == idx && static_cast<int>(d.defaultRate) != b.sampleRate) {
      const int rate = static_cast<int>(d.defaultRate);
      duet::audio::Buffer r{rate, b.channels, {}};
      for (int c = 0; c < b.channels; ++c) {
        std::vector<float> ch(b.frames());
        for (std::size_t i = 0; i < ch.size(); ++i) ch[i] = b.samples[i * b.channels + c];
        const auto rc = duet::audio::resample(ch, b.sampleRate, rate);
        if (r.samples.empty()) r.samples.assign(rc.size() * b.channels, 0.0f);
        for (std::size_t i = 0; i < rc.size() && i * b.channels + c < r.samples.size(); ++i) r.samples[i * b.channels + c] = rc[i];
      }
      b = std::move(r);
    }
  duet::device::FilePlayer player(pa, dev, b.samples, b.channels, b.sampleRate);
  std::cerr << "play: " << a.require("--input") << " (" << b.seconds() << " s) to '" << player.deviceName() << "'\n";
  player.start();
  while (!player.finished()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  return 0;
}

int run(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cout << kTopUsage;
    return argc < 2 ? 2 : 0;
  }
  const std::string cmd = argv[1];
  if (cmd == "--version") {
    std::cout << "duet " << duet::kVersion << " (protocol " << protocol::v1::kVersion << ")\n";
    return 0;
  }
  duet::log::setProgramName("duet " + cmd);
  if (cmd == "render") return cmdRender(argc, argv);
  if (cmd == "prepare") return cmdPrepare(argc, argv);
  if (cmd == "mix") return cmdMix(argc, argv);
  if (cmd == "excerpt") return cmdExcerpt(argc, argv);
  if (cmd == "inspect") return cmdInspect(argc, argv);
  if (cmd == "eval") return cmdEval(argc, argv);
  if (cmd == "play") return cmdPlay(argc, argv);
  if (cmd == "relay") return cmdRelay(argc, argv);
  if (cmd == "motion") return cmdMotion(argc, argv);
  if (cmd == "motion-data") return cmdMotionData(argc, argv);
  if (cmd == "pose") return cmdPose(argc, argv);
  if (cmd == "avatar") return cmdAvatar(argc, argv);
  throw duet::UsageError("unknown command '" + cmd + "' (see duet --help)");
}
}  // namespace

int main(int argc, char** argv) {
  duet::log::setProgramName("duet");
  try {
    return run(argc, argv);
  } catch (const duet::UsageError& e) {
    duet::log::error(e.what());
    return 2;
  } catch (const std::exception& e) {
    duet::log::error(e.what());
    return 1;
  }
}
