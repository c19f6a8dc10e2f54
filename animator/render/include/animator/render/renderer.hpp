#pragma once
// The avatar's OpenGL renderer: OpenGL 3.3 core through GLFW; GPU skinning (the joint matrices
// in a uniform buffer); two lights, a floor, a camera that frames the player. Draws into an
// off-screen framebuffer of exactly width x height (a hidden window gives the context: Xvfb in
// tests) and/or a visible window (the stage). Not thread-safe: one thread owns it.
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "animator/avatar/avatar.hpp"
#include "animator/motion/binding.hpp"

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
};

class Renderer {
 public:
  // Throws duet::Error when no display or no OpenGL 3.3 core context is available.
  Renderer(const RendererConfig& cfg, const avatar::Avatar& avatar);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Draws one frame off screen (and into the window, if any, then swaps).
  void draw(const motion::RigPose& pose, const motion::InstrumentPose& instruments);
  // The last frame, RGB8, rows top to bottom.
  void readPixels(std::vector<std::uint8_t>& rgb);
  bool windowClosed() const;  // the user closed the stage window
  void pollEvents();
  std::string glRenderer() const;
  int width() const { return m_cfg.width; }
  int height() const { return m_cfg.height; }

 private:
  struct Gl;
  RendererConfig m_cfg;
  const avatar::Avatar& m_avatar;
  std::unique_ptr<Gl> m_gl;
};

}  // namespace animator::render
