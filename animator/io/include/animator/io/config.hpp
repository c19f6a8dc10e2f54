#pragma once
// duet-animator's config: every section of configs/animator.json, with its defaults, its
// validating reader (named errors, unknown keys reported) and its JSON form (--dump-config).
#include <nlohmann/json.hpp>
#include <string>

#include "animator/console/server.hpp"
#include "animator/follower.hpp"
#include "animator/motion/hands.hpp"
#include "animator/render/stage.hpp"
#include "animator/score_player.hpp"
#include "animator/synth/engine.hpp"
#include "animator/synth/synth.hpp"
#include "common/config.hpp"
#include "protocol/v1/gate.hpp"

namespace animator::io {

struct Config {
  animator::FollowerConfig follower;
  animator::ScorePlayerConfig player;
  animator::synth::SynthConfig synth;
  animator::synth::EngineConfig engine;
  protocol::v1::GateConfig gate;     // the receiver's judgement of packets
  animator::synth::ControlsConfig controls;  // how the violin obeys the operator
  animator::console::ConsoleConfig console;  // the console's server
  animator::render::StageConfig stage;       // the window's and the video's look and camera
  animator::motion::HandConfig hands;        // the violinist's fingers (motion/hands.hpp)
  std::string soundfont;
  double tailSeconds = 1.5;          // release tail rendered after the last note
  double pacedPeriodSeconds = 0.005;  // without a device: the buffer a paced thread renders
};

// Every key of the "animator" section, once (common/config.hpp).
void fields(duet::config::Visitor& v, Config& c);
// Reads the "animator" section; problems go to the reader's error list.
void readConfig(duet::config::Reader& r, Config& c);
// {"animator": {...}}, every field with its effective value.
nlohmann::json toJson(const Config& c);

}  // namespace animator::io
