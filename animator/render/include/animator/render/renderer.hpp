#pragma once
// The avatar's OpenGL renderer: OpenGL 3.3 core through GLFW; GPU skinning (the joint matrices
// in a uniform buffer); the stage (stage.hpp: boards, curtain, grand piano); a warm key spot
// with shadow mapping (filtered taps), a cool fill, a rim light from behind and a hemisphere
// ambient; materials by name (skin, cloth, hair, varnish, lacquer, ...); MSAA. The quality
// setting (stage.hpp) picks the shadow map and the samples. Draws into an off-screen
// framebuffer of exactly width x height (a hidden window gives the context: Xvfb in tests)
// and/or a visible window (the stage). Not thread-safe: one thread owns it.
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "animator/avatar/avatar.hpp"
#include "animator/motion/binding.hpp"
#include "animator/render/camera.hpp"
#include "animator/render/stage.hpp"

namespace animator::render {

struct RendererConfig {
  int width = 1280, height = 720;
  bool window = false;      // a visible window (else hidden: off-screen only)
  std::string title = "Duet";
  double fovDegrees = 32;
  Eigen::Vector3d eye{1.0, 1.45, 3.7};     // the camera, in front of the player and to its left
  Eigen::Vector3d target{0.0, 0.95, 0.0};  // framing the whole figure
  std::array<float, 3> background{0.07f, 0.08f, 0.11f};
  bool vsync = false;
  StageConfig stage;  // its quality, the props; its camera settings are the director's
};

class Renderer {
 public:
  // Throws duet::Error when no display or no OpenGL 3.3 core context is available.
  Renderer(const RendererConfig& cfg, const avatar::Avatar& avatar);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // The camera from now on (the config's eye, target and field of view until then).
  void setCamera(const CameraShot& shot);
  // Draws one frame off screen (and into the window, if any, then swaps).
  void draw(const motion::RigPose& pose, const motion::InstrumentPose& instruments);
  // The last frame, RGB8, rows top to bottom.
  void readPixels(std::vector<std::uint8_t>& rgb);
  bool windowClosed() const;  // the user closed the stage window
  void pollEvents();
  std::string glRenderer() const;
  // What the quality setting got from this OpenGL (MSAA samples are clamped to GL_MAX_SAMPLES).
  QualitySettings settings() const { return m_settings; }
  int width() const { return m_cfg.width; }
  int height() const { return m_cfg.height; }

 private:
  struct Gl;
  RendererConfig m_cfg;
  QualitySettings m_settings;
  int m_iw = 0, m_ih = 0;  // the internal size (renderScale)
  const avatar::Avatar& m_avatar;
  std::unique_ptr<Gl> m_gl;
};

}  // namespace animator::render
