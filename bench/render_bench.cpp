// Render benchmark (figures, not a test): the stage window at 1280x720 on this machine's OpenGL
// (Mesa's llvmpipe under Xvfb here), frames per second with IK and instrument binding each
// frame; and the off-screen path with read-back, as the video export uses it.
// Run: xvfb-run -a -s "-screen 0 1280x720x24 -noreset" build/bin/duet-bench-render
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "animator/motion/ik.hpp"
#include "animator/motion/motion_source.hpp"
#include "animator/render/renderer.hpp"

using namespace animator;
using Clock = std::chrono::steady_clock;

namespace {
double run(bool window, bool readBack, int frames, std::vector<double>* ikUs, const std::string& quality) {
  const auto av = avatar::makeDefaultAvatar();
  render::RendererConfig rc;
  rc.window = window;
  rc.stage.quality = quality;
  render::Renderer r(rc, av);
  motion::IkSolver ik(av.rig);
  std::vector<motion::BowNote> notes;
  for (int i = 0; i < 400; ++i) notes.push_back({0.4 * i, 0.4 * i + 0.38, 62 + i % 20});
  const motion::MotionSource src(notes, motion::BeatGrid::regular(0.4, 4, 170), std::nullopt);
  std::vector<std::uint8_t> rgb;
  for (int k = 0; k < 10; ++k) r.draw(ik.solve(src.at(0).pose), {});  // warm-up
  const auto t0 = Clock::now();
  for (int k = 0; k < frames; ++k) {
    const auto f = src.at(k / 60.0);
    const auto a = Clock::now();
    const auto& pose = ik.solve(f.pose);
    const auto inst = motion::bindInstruments(pose, f.string);
    if (ikUs) ikUs->push_back(std::chrono::duration<double, std::micro>(Clock::now() - a).count());
    r.draw(pose, inst);
    if (readBack) r.readPixels(rgb);
    r.pollEvents();
  }
  return frames / std::chrono::duration<double>(Clock::now() - t0).count();
}
}  // namespace

int main() {
  std::vector<double> ik;
  // The stage, the avatar and the piano at each quality (stage.hpp): the window, then the
  // off-screen path with read-back.
  for (const char* q : {"low", "medium", "high"}) {
    std::vector<double>* keep = std::string(q) == "high" ? &ik : nullptr;
    const double win = run(true, false, 240, keep, q);
    const double off = run(false, true, 120, nullptr, q);
    std::printf("render: quality %-6s window 1280x720: %.1f fps (target >= 60); off-screen with read-back: %.1f fps\n", q, win, off);
  }
  std::sort(ik.begin(), ik.end());
  std::printf("render: IK + instrument binding per frame: p50 %.1f us, p99 %.1f us (target <= 50 us)\n",
              ik[ik.size() / 2], ik[static_cast<std::size_t>(0.99 * ik.size())]);
  return 0;
}
