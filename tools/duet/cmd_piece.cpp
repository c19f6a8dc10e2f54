// duet render, prepare, mix, excerpt, inspect: making and looking at pieces.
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
      {"--midi-out", "FILE", "also write the performance as MIDI: the rendered tracks at the render's timing (duet-tracker --midi-file)"},
      {"--help", "", "show this help"},
  };
  const auto a = duet::app::parseTable("duet render", "Usage: duet render --midi FILE --out FILE [options]", opts, argc, argv, 2);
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
  duet::Progress progress("synthesizing");
  auto result = duet::tools::renderMidi(midi, ro, [&progress](double f) { progress.update(f); });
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
  if (auto m = a.get("--midi-out")) duet::midi::write(*m, duet::tools::performedMidi(midi, ro));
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
  const auto a = duet::app::parseTable("duet prepare", "Usage: duet prepare --midi ref.mid [--rehearsal piano.wav] --out BUNDLE", opts, argc, argv, 2);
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

int cmdMix(int argc, char** argv) {
  const std::vector<Option> opts = {
      {"--out", "FILE", "stereo WAV to write (required)"},
      {"--input", "FILE[@PAN[@GAIN_DB]]", "an input; PAN in [-1, 1] (default 0), repeatable", true},
      {"--help", "", "show this help"},
  };
  const auto a = duet::app::parseTable("duet mix", "Usage: duet mix --out duet.wav --input piano.wav@-0.3 --input violin.wav@0.3", opts, argc, argv, 2);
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
  const auto a = duet::app::parseTable("duet excerpt", "Usage: duet excerpt --midi IN --out OUT --from-bar N --to-bar M [--repeat N]", opts, argc, argv, 2);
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
  const std::vector<Option> opts = {{"--midi", "FILE", "MIDI file (required; or give it as the argument)", false, "midi"}};
  const auto a = duet::app::parseTable("duet inspect", "Usage: duet inspect score.mid", opts, argc, argv, 2);
  const auto f = duet::midi::read(a.require("--midi"));
  // Times to the millisecond, beats and bars to a thousandth, tempi to a hundredth of a bpm.
  auto r = [](double v, double unit) { return std::round(v / unit) * unit; };
  nlohmann::json j = {{"format", f.format}, {"ticks_per_quarter", f.ticksPerQuarter},
                      {"duration_s", r(f.durationSeconds, 1e-3)}, {"tempo_changes", f.tempo.points().size()},
                      {"bars", r(f.barAtBeats(f.tempo.secondsToBeats(f.durationSeconds)) - 1, 1e-3)}};
  for (const auto& p : f.tempo.points())
    j["tempo"].push_back({{"beat", r(double(p.tick) / f.ticksPerQuarter, 1e-3)}, {"seconds", r(p.seconds, 1e-3)},
                          {"bpm", r(60e6 / p.usPerQuarter, 1e-2)}});
  for (const auto& ts : f.timeSignatures)
    j["time_signatures"].push_back({{"bar", r(f.barAtBeats(ts.beats), 1e-3)}, {"beat", r(ts.beats, 1e-3)},
                                    {"signature", std::to_string(ts.numerator) + "/" + std::to_string(ts.denominator)}});
  for (std::size_t i = 0; i < f.tracks.size(); ++i) {
    const auto& t = f.tracks[i];
    j["tracks"].push_back({{"index", i}, {"name", t.name}, {"program", t.program},
                           {"program_name", duet::midi::gmProgramName(t.program)}, {"notes", t.notes.size()},
                           {"first_note_s", r(t.notes.empty() ? 0.0 : t.notes.front().onSeconds, 1e-3)}});
  }
  std::vector<std::string> warnings;
  try {
    const auto roles = duet::tools::detectRoles(f, {}, &warnings);
    j["roles"] = {{"piano_tracks", roles.pianoTracks}, {"violin_track", roles.violinTrack}};
  } catch (const duet::Error& e) {
    j["roles"] = {{"error", e.what()}};
  }
  if (!warnings.empty()) j["warnings"] = warnings;
  // Track names are whatever bytes the file holds: what is not UTF-8 is shown as U+FFFD.
  std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
  return 0;
}

}  // namespace duet::commands
