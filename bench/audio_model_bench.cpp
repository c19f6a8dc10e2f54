// The audio-to-body model on held-out pieces of its training distribution (`duet motion-data`
// with seeds it was not trained on): L1 and bowing-attack F1 (x, y, z) of its poses against the
// generator's, beside the paper's beat baseline and the paper's own figures; and the inference
// speed for a 10-minute piece (target under 2 s). Prints figures; not a test.
// Usage: duet-bench-audio-model --data DIR [--model FILE]
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "animator/motion/audio_model.hpp"
#include "animator/motion/generator.hpp"
#include "common/midi.hpp"
#include "duet/eval_motion.hpp"

using namespace animator::motion;
namespace fs = std::filesystem;


int main(int argc, char** argv) {
  fs::path data, modelPath = fs::path(DUET_SOURCE_DIR) / "models/motion-lstm.bin";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--data") data = argv[i + 1];
    else if (k == "--model") modelPath = argv[i + 1];
  }
  if (data.empty()) {
    std::fprintf(stderr, "usage: duet-bench-audio-model --data DIR [--model FILE]\n");
    return 2;
  }
  const auto model = AudioModel::load(modelPath);
  const auto index = nlohmann::json::parse(std::ifstream(data / "index.json"));
  std::printf("| piece | frames | L1 | F1 x | F1 y | F1 z | F1 avg | baseline x | baseline y | baseline z | baseline avg |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  double l1 = 0, f[3] = {0, 0, 0}, b[3] = {0, 0, 0}, rl1 = 0, rf[3] = {0, 0, 0};
  std::size_t pieces = 0;
  for (const auto& p : index) {
    const std::string name = p["name"];
    const auto n = p["frames"].get<Eigen::Index>();
    const auto mel = readFloat32Rows(data / (name + ".features.f32"), n, p["bands"].get<Eigen::Index>());
    const auto poses = readFloat32Rows(data / (name + ".poses.f32"), n, 45);
    PoseSequence truth;
    for (Eigen::Index k = 0; k < n; ++k) {
      PoseFrame fr;
      for (int j = 0; j < kJointCount; ++j) fr[static_cast<std::size_t>(j)] = poses.row(k).segment<3>(3 * j).transpose().cast<double>();
      truth.times.push_back(double(k) / 30);
      truth.frames.push_back(fr);
    }
    const auto pred = model.predict(mel);
    const auto beats = BeatGrid::of(duet::midi::read(data / (name + ".mid"))).beats;
    const auto s = duet::tools::scoreMotion(pred, truth, 1, beats);
    const auto j = s.toJson();
    std::printf("| %s | %lld | %.4f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", name.c_str(), static_cast<long long>(n), s.l1,
                s.axes[0].f1, s.axes[1].f1, s.axes[2].f1, j["f1"]["avg"].get<double>(), s.baseline[0].f1, s.baseline[1].f1,
                s.baseline[2].f1, j["baseline_f1"]["avg"].get<double>());
    l1 += s.l1;
    for (int a = 0; a < 3; ++a) {
      f[a] += s.axes[a].f1;
      b[a] += s.baseline[a].f1;
    }
    if (model.attackHeads()) {  // the pose regression alone, without the heads' stroke shaping
      const auto r = duet::tools::scoreMotion(model.predict(mel, {.shapeStrokes = false}), truth, 1, beats);
      rl1 += r.l1;
      for (int a = 0; a < 3; ++a) rf[a] += r.axes[a].f1;
    }
    ++pieces;
  }
  const double np = double(std::max<std::size_t>(pieces, 1));
  std::printf("| **mean** | | %.4f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", l1 / np, f[0] / np, f[1] / np, f[2] / np,
              (f[0] + f[1] + f[2]) / 3 / np, b[0] / np, b[1] / np, b[2] / np, (b[0] + b[1] + b[2]) / 3 / np);
  if (model.attackHeads())
    std::printf("| mean, regression only (no stroke shaping) | | %.4f | %.3f | %.3f | %.3f | %.3f | | | | |\n", rl1 / np, rf[0] / np,
                rf[1] / np, rf[2] / np, (rf[0] + rf[1] + rf[2]) / 3 / np);
  std::printf("| paper (real violinists) | | 0.0393 | 0.353 | 0.413 | 0.330 | 0.366 | | | | ~0.167 |\n");

  // Inference speed: 10 minutes of features (18000 frames), best of 3.
  const Eigen::MatrixXf tenMinutes = Eigen::MatrixXf::Random(18000, model.inputs()).array() * 2.0f - 3.0f;
  double best = 1e9;
  for (int r = 0; r < 3; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto out = model.predict(tenMinutes);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (out.size() != 18000) return 1;
  }
  std::printf("\ninference of a 10-minute piece (18000 frames, features given): %.2f s, %.0fx real time (target < 2 s)\n", best, 600 / best);
  return 0;
}
