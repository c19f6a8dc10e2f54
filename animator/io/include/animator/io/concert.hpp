#pragma once
// duet-animator --from-trace trace.csv --video-out concert.mp4: the concert rendered offline and
// deterministically from a tracker trace, faster than real time. The trace's rows become the
// packets the live animator would have received (at their live times); the same follower and
// score player play the violin (FluidSynth, offline) and place the avatar; every video frame is
// rendered off screen, written with OpenCV (H.264, avc1), and the audio (violin, or live piano
// left + violin right with --record-piano) is muxed in with ffmpeg.
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "animator/follower.hpp"
#include "animator/motion/hands.hpp"
#include "animator/score_player.hpp"
#include "animator/render/stage.hpp"
#include "animator/synth/synth.hpp"
#include "common/bundle.hpp"

namespace animator::io {

struct ConcertOptions {
  std::filesystem::path trace, videoOut;
  std::optional<std::filesystem::path> piano, avatar;
  std::map<std::string, std::string> boneMap;  // see avatar::loadGltf
  std::optional<std::filesystem::path> motionOut;  // the source poses of every frame, live timeline
  std::optional<std::filesystem::path> notesOut;   // every violin note as it sounds (as --notes)
  int width = 1280, height = 720;
  double fps = 30;
  double tailSeconds = 1.5;
  FollowerConfig follower;
  ScorePlayerConfig player;
  synth::SynthConfig synth;
  render::StageConfig stage;  // the look's quality, the props, the camera
  motion::HandConfig hands;   // the violinist's fingers
  std::filesystem::path soundfont;
};

struct ConcertReport {
  std::size_t frames = 0, notes = 0;
  double seconds = 0, wallSeconds = 0;
  bool muxed = false;
  std::string renderer;
};

ConcertReport renderConcert(const ConcertOptions& opt, const duet::bundle::Bundle& bundle);

}  // namespace animator::io
