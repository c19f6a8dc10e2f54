// The renderer under Xvfb (a real OpenGL 3.3 core context from Mesa) and the instrument
// binding. Golden images: tests/data/golden/*.png, small, compared with a tolerance; to
// regenerate after an intended change run
//   DUET_REGENERATE_GOLDEN=1 xvfb-run -a build/bin/duet_render_tests
// and look at the new images before committing them.
#include <gtest/gtest.h>

#include "animator/motion/body.hpp"

#include <cstdlib>
#include <filesystem>

#include "animator/motion/ik.hpp"
#include "animator/render/renderer.hpp"
#include "image_compare.hpp"
#include "plot/plot.hpp"

using namespace animator;
namespace fs = std::filesystem;

namespace {
const fs::path kGolden = DUET_TEST_DATA "/golden";

struct Scene {
  avatar::Avatar avatar = avatar::makeDefaultAvatar();
  motion::Body body{avatar.rig};  // IK, the instruments and the hands on them
  render::RendererConfig cfg;
  std::unique_ptr<render::Renderer> renderer;
  explicit Scene(int w, int h) {
    cfg.width = w;
    cfg.height = h;
    renderer = std::make_unique<render::Renderer>(cfg, avatar);
  }
  std::vector<std::uint8_t> frame(double bow, int string = 2) {
    body.reset();
    const auto& f = body.still(motion::playingPose(bow), string, 1.0);
    renderer->draw(*f.pose, f.instruments);
    std::vector<std::uint8_t> rgb;
    renderer->readPixels(rgb);
    return rgb;
  }
};

// Mean absolute difference per channel (0..255) and the share of pixels off by more than 24.
std::pair<double, double> compare(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  return duet::test::compareRgb(a, b, 24);
}
}  // namespace

TEST(Renderer, GoldenImageOfTheDefaultViolinist) {
  // 320x180, and a tolerance that cannot hide an instrument: the share of pixels allowed to
  // differ is a quarter of what the bow alone covers (measured in this run, the bow removed),
  // and at most 0.5% (the old 160x90 golden allowed 1%, seven times the bow).
  constexpr int kW = 320, kH = 180;
  Scene scene(kW, kH);
  std::cout << "OpenGL: " << scene.renderer->glRenderer() << "\n";
  const auto img = scene.frame(0.0);
  const fs::path golden = kGolden / "violinist-320x180.png";
  if (std::getenv("DUET_REGENERATE_GOLDEN")) {
    fs::create_directories(kGolden);
    plot::writeRgbPng(golden, kW, kH, img.data());
    GTEST_SKIP() << "regenerated " << golden;
  }
  Scene noBow(kW, kH);
  noBow.avatar.bow.clear();
  noBow.renderer.reset();  // (its window and context go first: one current context at a time)
  noBow.renderer = std::make_unique<render::Renderer>(noBow.cfg, noBow.avatar);
  const auto [bowMean, bowShare] = compare(img, noBow.frame(0.0));
  std::cout << "the bow covers " << 100 * bowShare << "% of the frame\n";
  ASSERT_GT(bowShare, 0.0005) << "the bow is not in the picture";  // measured 0.14% (79 pixels): a thin stick
  const double allowed = std::min(0.005, bowShare / 4);
  int w = 0, h = 0;
  const auto ref = plot::readRgbPng(golden, &w, &h);
  ASSERT_EQ(w, kW);
  ASSERT_EQ(h, kH);
  const auto [mean, share] = compare(img, ref);
  EXPECT_LT(mean, 1.0) << "mean difference per channel";
  EXPECT_LT(share, allowed) << "share of pixels off by more than 24";
  if (mean >= 1.0 || share >= allowed)
    plot::writeRgbPng(fs::temp_directory_path() / "violinist-320x180.actual.png", kW, kH, img.data());
}

TEST(Renderer, TheBowArmMovesTheImageAndTheFigureIsInFrame) {
  Scene scene(320, 180);
  const auto a = scene.frame(-1.0), b = scene.frame(1.0);
  const auto [mean, share] = compare(a, b);
  EXPECT_GT(share, 0.005) << "the bow stroke changes the picture";
  // The figure is framed: the background colour is not everywhere, and the centre column holds
  // the player.
  std::size_t figure = 0;
  for (int y = 0; y < 180; ++y) {
    const auto* p = &a[(static_cast<std::size_t>(y) * 320 + 160) * 3];
    figure += (p[0] + p[1] + p[2]) > 3 * 40;
  }
  EXPECT_GT(figure, 60u);
}
