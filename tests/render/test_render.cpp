// The renderer under Xvfb (a real OpenGL 3.3 core context from Mesa) and the instrument
// binding. Golden images: tests/data/golden/*.png, small, compared with a tolerance; to
// regenerate after an intended change run
//   DUET_REGENERATE_GOLDEN=1 xvfb-run -a build/bin/duet_render_tests
// and look at the new images before committing them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "animator/motion/ik.hpp"
#include "animator/render/renderer.hpp"
#include "plot/plot.hpp"

using namespace animator;
namespace fs = std::filesystem;

namespace {
const fs::path kGolden = DUET_TEST_DATA "/golden";

struct Scene {
  avatar::Avatar avatar = avatar::makeDefaultAvatar();
  motion::IkSolver ik{avatar.rig};
  render::RendererConfig cfg;
  std::unique_ptr<render::Renderer> renderer;
  explicit Scene(int w, int h) {
    cfg.width = w;
    cfg.height = h;
    renderer = std::make_unique<render::Renderer>(cfg, avatar);
  }
  std::vector<std::uint8_t> frame(double bow, int string = 2) {
    ik.reset();
    const auto& pose = ik.solve(motion::playingPose(bow), 1.0);
    renderer->draw(pose, render::bindInstruments(pose, avatar, string));
    std::vector<std::uint8_t> rgb;
    renderer->readPixels(rgb);
    return rgb;
  }
};

// Mean absolute difference per channel (0..255) and the share of pixels off by more than 24.
std::pair<double, double> compare(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double sum = 0;
  std::size_t off = 0;
  for (std::size_t i = 0; i < a.size(); i += 3) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int d = std::abs(int(a[i + c]) - int(b[i + c]));
      sum += d;
      worst = std::max(worst, d);
    }
    off += worst > 24;
  }
  return {sum / double(a.size()), double(off) / double(a.size() / 3)};
}
}  // namespace

TEST(InstrumentBinding, ViolinOnTheShoulderAndTheBowOnTheString) {
  const auto av = avatar::makeDefaultAvatar();
  motion::IkSolver ik(av.rig);
  const auto& pose = ik.solve(motion::playingPose(0.3), 1.0);
  for (int s = 0; s < 4; ++s) {
    const auto inst = render::bindInstruments(pose, av, s);
    const Eigen::Vector3d origin = inst.violin.translation();
    const Eigen::Vector3d mid = 0.5 * (pose.head[motion::kBLUpperArm] + pose.head[motion::kBNeck]);
    EXPECT_LT((origin - mid).norm(), 0.06);  // between the left shoulder and the neck
    const Eigen::Vector3d y = inst.violin.linear().col(1);
    EXPECT_GT(y.dot((pose.head[motion::kBLHand] - origin).normalized()), 0.999);  // toward the left hand
    EXPECT_NEAR(inst.violin.linear().determinant(), 1.0, 1e-9);
    // The bow: its frog in the right hand, its stick through the contact point.
    EXPECT_LT((inst.bow.translation() - pose.head[motion::kBRHand]).norm(), 0.06);
    const Eigen::Vector3d stick = inst.bow.linear().col(1);
    const Eigen::Vector3d toContact = inst.contact - inst.bow.translation();
    EXPECT_GT(stick.dot(toContact.normalized()), 0.999);
    EXPECT_LT(toContact.norm(), av.bowLength);  // the contact lies on the bow
  }
  // String crossing moves the contact across the strings.
  const auto g = render::bindInstruments(pose, av, 0), e = render::bindInstruments(pose, av, 3);
  EXPECT_NEAR((g.contact - e.contact).norm(), 0.024, 1e-6);
  EXPECT_EQ(render::stringForPitch(55), 0);
  EXPECT_EQ(render::stringForPitch(64), 1);
  EXPECT_EQ(render::stringForPitch(71), 2);
  EXPECT_EQ(render::stringForPitch(88), 3);
}

TEST(Renderer, GoldenImageOfTheDefaultViolinist) {
  Scene scene(160, 90);
  std::cout << "OpenGL: " << scene.renderer->glRenderer() << "\n";
  const auto img = scene.frame(0.0);
  const fs::path golden = kGolden / "violinist-160x90.png";
  if (std::getenv("DUET_REGENERATE_GOLDEN")) {
    fs::create_directories(kGolden);
    plot::writeRgbPng(golden, 160, 90, img.data());
    GTEST_SKIP() << "regenerated " << golden;
  }
  int w = 0, h = 0;
  const auto ref = plot::readRgbPng(golden, &w, &h);
  ASSERT_EQ(w, 160);
  ASSERT_EQ(h, 90);
  const auto [mean, share] = compare(img, ref);
  EXPECT_LT(mean, 2.0) << "mean difference per channel";
  EXPECT_LT(share, 0.01) << "share of pixels off by more than 24";
  if (mean >= 2.0 || share >= 0.01) plot::writeRgbPng(fs::temp_directory_path() / "violinist-160x90.actual.png", 160, 90, img.data());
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

#include "animator/render/motion_source.hpp"

TEST(MotionSource, TheBowChangesDirectionAtEveryNoteAndCrossesStringsWithThePitch) {
  std::vector<motion::BowNote> notes = {{0.0, 0.5, 67}, {0.5, 1.0, 74}, {1.0, 2.5, 81}, {3.0, 3.4, 60}};
  const render::MotionSource src(notes, motion::BeatGrid::regular(0.5, 4, 5), std::nullopt);
  auto dir = [&](double t) { return src.at(t + 0.01).bow - src.at(t).bow; };
  EXPECT_GT(dir(0.1), 0);  // down-bow first
  EXPECT_LT(dir(0.6), 0);  // up
  EXPECT_GT(dir(1.5), 0);  // down again
  EXPECT_EQ(src.at(2.8).bow, src.at(2.9).bow);  // held in the rest
  EXPECT_LT(dir(3.1), 0);
  EXPECT_EQ(src.at(0.2).string, 1);  // G4 67 is on the D string
  EXPECT_EQ(src.at(0.7).string, 2);
  EXPECT_EQ(src.at(1.2).string, 3);
  EXPECT_EQ(src.at(3.2).string, 0);
  for (double t = 0; t < 4; t += 0.05) {
    EXPECT_GE(src.at(t).bow, -1.0);  // the bow never runs out
    EXPECT_LE(src.at(t).bow, 1.0);
  }
  EXPECT_TRUE(src.at(1.2).sounding);
  EXPECT_FALSE(src.at(2.8).sounding);
  // The right wrist follows the bow.
  EXPECT_LT(src.at(0.45).pose[motion::kRWrist].x(), src.at(0.05).pose[motion::kRWrist].x());
}
