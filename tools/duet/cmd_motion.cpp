// duet motion, motion-data, pose, avatar: the violinist's body.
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
  const auto a = duet::app::parseTable("duet motion", "Usage: duet motion --midi ref.mid --out poses.csv [--config FILE]\n"
                                  "       duet motion --audio violin.wav [--model weights.bin] [--no-stroke-shaping] --out poses.csv\n"
                                  "The violinist's body from the violin part: bow strokes (slur groups, speed from\n"
                                  "duration and dynamics, lifts in rests), string crossings, left-hand shifts, sway;\n"
                                  "or from the violin's sound through the paper's LSTM model (with attack heads that\n"
                                  "place the bow's turns, beyond the paper).", opts, argc, argv, 2);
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
  const auto a = duet::app::parseTable("duet motion-data", "Usage: duet motion-data --out DIR [--seeds 1-40] [--seconds 60]\n"
                                  "Random violin parts, their rendered sound (log-mel features) and their generated\n"
                                  "motion: the audio-to-body model's training and test data (scripts/train-motion).", opts, argc, argv, 2);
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
  const auto a = duet::app::parseTable("duet pose", "Usage: duet pose --video violinist.mp4 --model keypoints.onnx [--lift lift3d.onnx] --out poses.csv\n"
                                  "The paper's basic path: 2-D keypoints per frame (OpenCV DNN), optionally lifted to 3-D, mapped\n"
                                  "to the pose CSV's 15 joints. Then: duet prepare --motion poses.csv --motion-audio the-video's.wav", opts, argc, argv, 2);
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
  duet::Progress progress("reading the video");
  const auto seq = duet::tools::poseFromVideo(o, &rep, [&progress](double f) { progress.update(f); });
  animator::motion::writePoseCsv(a.require("--out"), seq);
  std::cout << nlohmann::json{{"out", a.require("--out")}, {"frames", rep.frames}, {"fps", rep.fps}, {"width", rep.width},
                              {"height", rep.height}, {"mean_score", rep.meanScore}, {"lifted", o.lift.has_value()}}.dump()
            << std::endl;
  return 0;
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
      {"--close-up", "HAND", "frame the left hand (on the neck) or the right (on the bow) instead of the whole player"},
      {"--framing", "NAME", "one of the directed camera's framings: full (default), wide, medium, close, bow-side"},
      {"--quality", "Q", "low, medium or high (default): shadows and anti-aliasing"},
      {"--no-stage", "", "the plain floor instead of the stage and the piano"},
      {"--help", "", "show this help"}};
  const std::string synopsis = "Usage: duet avatar --out avatar.glb | --png frame.png [--avatar FILE] [--poses poses.csv --time T]";
  const auto a = duet::app::parseTable("duet avatar", synopsis, opts, argc, argv, 2);
  if (!a.has("--out") && !a.has("--png")) {
    std::cout << synopsis << "\n(see duet avatar --help)\n";
    return 2;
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
    rc.stage.quality = a.value("--quality", "high");
    animator::render::qualityByName(rc.stage.quality);
    rc.stage.stage = !a.has("--no-stage");
    if (auto framing = a.get("--framing")) {
      const auto shot = animator::render::shotOf(animator::render::framingByName(*framing), 0.0);
      rc.eye = shot.eye;
      rc.target = shot.target;
      rc.fovDegrees = shot.fovDegrees;
    }
    if (auto hand = a.get("--close-up")) {
      if (*hand != "left" && *hand != "right") throw duet::UsageError("--close-up must be left or right");
      // From in front, a little above and to the side: the hand and what it holds.
      const bool left = *hand == "left";
      rc.target = f.pose->head[left ? animator::motion::kBLHand : animator::motion::kBRHand];
      if (left) rc.target = 0.5 * (rc.target + f.instruments.violin * Eigen::Vector3d(0, 0.42, 0.05));
      rc.eye = rc.target + Eigen::Vector3d(left ? 0.20 : -0.20, 0.12, 0.38);
      rc.fovDegrees = 30;
    }
    animator::render::Renderer r(rc, av);
    r.draw(*f.pose, f.instruments);
    std::vector<std::uint8_t> rgb;
    r.readPixels(rgb);
    plot::writeRgbPng(*png, w, h, rgb.data());
    std::cerr << "avatar: rendered " << *png << " (" << r.glRenderer() << ")\n";
  }
  return 0;
}

}  // namespace duet::commands
