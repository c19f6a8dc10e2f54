#pragma once
// The stage around the violinist, and how it is lit and filmed: a wooden floor, a curtain, a
// grand piano and its bench (generated in code, in world coordinates: metres, y up, the player at
// the origin facing +z, the audience toward +z), the look's quality setting and the camera's
// mode. Pure: meshes and settings, no OpenGL (renderer.hpp draws them).
#include <string>
#include <vector>

#include "animator/avatar/avatar.hpp"
#include "common/config.hpp"

namespace animator::render {

// What the renderer spends per frame. `low`: no shadows, no anti-aliasing, a cheaper shader,
// drawn at 0.6 of the output's size and scaled up; `medium`: the key light's shadow map (1024²,
// 4 filtered taps), full size, no MSAA; `high`: a 2048² shadow map, 9 taps and 4x MSAA.
// animator/README.md has each one's frame rate on the development machine.
enum class Quality { kLow, kMedium, kHigh };
Quality qualityByName(const std::string& name);  // throws duet::UsageError naming the choices
const char* qualityName(Quality q);

struct QualitySettings {
  int msaaSamples = 0;    // 0: none
  int shadowMapSize = 0;  // 0: no shadows
  int shadowTaps = 0;     // 1, 4 or 9 (the 3x3 kernel)
  double renderScale = 1;  // the internal resolution's share of the output's (scaled up by a linear blit)
  bool detail = true;      // the boards' grain and the rim light (false: a cheaper shader)
};
QualitySettings settingsFor(Quality q);

struct StageConfig {
  std::string quality = "low";    // low | medium | high (low keeps 60 fps on 2 cores of llvmpipe)
  bool stage = true;              // the floor, curtain and piano (false: the old checkerboard)
  bool piano = true;
  std::string camera = "directed";  // fixed | directed (framings changing on phrase boundaries)
  double holdSeconds = 8;         // a framing is held at least this long (reference seconds) ...
  double easeSeconds = 3.5;       // ... and the next one eased in over this (0: a cut)
  double minRestSeconds = 0.6;    // a rest in the violin part this long ends a phrase
};
void fields(duet::config::Visitor& v, StageConfig& c);

// The props, each a primitive in world coordinates (joints unused: drawn unskinned). Their
// `material` names what the renderer shades: "floor", "curtain", "lacquer", "ivory", "ebony",
// "brass", "wood", "cloth".
std::vector<avatar::Primitive> makeStageProps(const StageConfig& cfg);

// The piano's place (for cameras and tests): its keyboard's centre and its tail, world metres.
struct PianoPlacement {
  Eigen::Vector3f keyboard, tail;
};
PianoPlacement pianoPlacement();

}  // namespace animator::render
