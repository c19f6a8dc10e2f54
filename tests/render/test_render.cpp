// The renderer under Xvfb (a real OpenGL 3.3 core context from Mesa) and the instrument
// binding. Golden images: tests/data/golden/*.png, small, compared with a tolerance; to
// regenerate after an intended change run
//   DUET_REGENERATE_GOLDEN=1 xvfb-run -a build/bin/duet_render_tests
// and look at the new images before committing them.
#include <gtest/gtest.h>

#include "animator/motion/body.hpp"

#include <cstdlib>
#include <string>
#include <filesystem>

#include "animator/motion/hands.hpp"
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
  explicit Scene(int w, int h, const std::string& quality = "high") {
    cfg.width = w;
    cfg.height = h;
    cfg.stage.quality = quality;  // the goldens hold the full look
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
  // The figure is framed: against the empty stage (no player, no instruments), the centre
  // column holds the player over a third of the frame's height.
  Scene empty(320, 180);
  empty.avatar.body.clear();
  empty.avatar.violin.clear();
  empty.avatar.bow.clear();
  empty.renderer.reset();
  empty.renderer = std::make_unique<render::Renderer>(empty.cfg, empty.avatar);
  const auto stage = empty.frame(-1.0);
  std::size_t figure = 0;
  for (int y = 0; y < 180; ++y) {
    const std::size_t at = (static_cast<std::size_t>(y) * 320 + 160) * 3;
    figure += std::abs(int(a[at]) - int(stage[at])) + std::abs(int(a[at + 1]) - int(stage[at + 1])) +
                  std::abs(int(a[at + 2]) - int(stage[at + 2])) > 30;
  }
  EXPECT_GT(figure, 60u);
}

TEST(Renderer, EveryQualityDrawsTheSameStageAndTheShadowsDarkenTheFloor) {
  // The three settings draw the same scene (the player, the piano, the curtain): each within
  // a small mean difference of the full look. Shadows fall: with the key light's shadow map the
  // picture is darker than without it (the player's and the piano's shadows on the boards).
  constexpr int kW = 320, kH = 180;
  std::vector<std::vector<std::uint8_t>> img;
  fs::create_directories(DUET_TEST_ARTEFACTS);
  for (const char* q : {"low", "medium", "high"}) {
    Scene s(kW, kH, q);
    img.push_back(s.frame(0.0));
    plot::writeRgbPng(fs::path(DUET_TEST_ARTEFACTS) / (std::string("stage-") + q + ".png"), kW, kH, img.back().data());
  }
  auto brightness = [](const std::vector<std::uint8_t>& v) {
    double sum = 0;
    for (auto c : v) sum += c;
    return sum / double(v.size());
  };
  const auto [lowMean, lowShare] = compare(img[0], img[2]);
  const auto [midMean, midShare] = compare(img[1], img[2]);
  EXPECT_LT(lowMean, 12.0) << "low draws another scene";
  EXPECT_LT(midMean, 6.0) << "medium draws another scene";
  EXPECT_GT(lowMean, 0.5) << "low looks the same as high: are the shadows there?";
  EXPECT_LT(brightness(img[2]), brightness(img[0]) - 0.5) << "the shadows darken nothing";
}

TEST(Renderer, GoldenCloseUpsOfBothHands) {
  // The left hand on a held note (first finger down on the A string, first position) and the
  // right hand at a bow change, framed close; kept as artefacts (build/test-artefacts/hands) and
  // compared with their goldens. Each must differ from the same hand unposed (fingers straight,
  // the bow bound to the wrist): the hands are what the picture shows.
  constexpr int kW = 240, kH = 160;
  const auto av = avatar::makeDefaultAvatar();
  motion::IkSolver ik(av.rig);
  const auto solved = ik.solve(motion::playingPose(0.0), 1.0);
  const auto bound = motion::bindInstruments(solved, 2);
  const motion::HandPoser hands(av.rig);
  motion::LeftHand left;
  left.stop = {2, 1, 1, motion::positionBase(1), false};
  left.handSemitones = motion::positionBase(1);
  left.pressed = true;
  auto posed = solved;
  auto inst = bound;
  hands.apply(posed, inst, left, 1.0);
  const fs::path art = fs::path(DUET_TEST_ARTEFACTS) / "hands";
  fs::create_directories(art);
  for (int side = 0; side < 2; ++side) {
    render::RendererConfig cfg;
    cfg.width = kW;
    cfg.height = kH;
    cfg.stage.quality = "high";
    cfg.fovDegrees = 30;
    cfg.target = posed.head[side == 0 ? motion::kBLHand : motion::kBRHand];
    if (side == 0) cfg.target = 0.5 * (cfg.target + inst.violin * Eigen::Vector3d(0, 0.42, 0.05));
    cfg.eye = cfg.target + Eigen::Vector3d(side == 0 ? 0.20 : -0.20, 0.12, 0.38);
    std::vector<std::uint8_t> img, plain;
    {
      render::Renderer r(cfg, av);
      r.draw(posed, inst);
      r.readPixels(img);
      r.draw(solved, bound);
      r.readPixels(plain);
    }
    const std::string name = side == 0 ? "left-hand-held-note" : "right-hand-bow-change";
    plot::writeRgbPng(art / (name + ".png"), kW, kH, img.data());
    const auto [dm, ds] = compare(img, plain);
    EXPECT_GT(ds, 0.03) << name << ": the posed hand looks like the unposed one";
    const fs::path golden = kGolden / (name + "-240x160.png");
    if (std::getenv("DUET_REGENERATE_GOLDEN")) {
      plot::writeRgbPng(golden, kW, kH, img.data());
      continue;
    }
    int w = 0, h = 0;
    const auto ref = plot::readRgbPng(golden, &w, &h);
    ASSERT_EQ(w, kW);
    ASSERT_EQ(h, kH);
    const auto [mean, share] = compare(img, ref);
    EXPECT_LT(mean, 2.0) << name;
    EXPECT_LT(share, 0.01) << name;
  }
}
