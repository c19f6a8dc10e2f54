#include "duet/motion_data.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "animator/motion/audio_model.hpp"
#include "animator/motion/generator.hpp"
#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "duet/render.hpp"

namespace duet::tools {
using midi::Event;
using midi::EventKind;

midi::File randomViolinPart(unsigned seed, double seconds) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const int tpq = 480;
  const double bpm = 60 + 110 * u(rng);
  std::vector<std::uint8_t> bytes;
  // Built as events, then serialised and read back, so every derived field is the reader's.
  midi::File f;
  f.format = 1;
  f.ticksPerQuarter = tpq;
  midi::Track tempo, violin;
  Event t;
  t.kind = EventKind::kTempo;
  t.metaType = 0x51;
  t.value = static_cast<int>(60'000'000 / bpm);
  tempo.events.push_back(t);
  Event ts;
  ts.kind = EventKind::kTimeSignature;
  ts.metaType = 0x58;
  ts.a = 4;
  ts.b = 2;
  tempo.events.push_back(ts);
  violin.name = "Violin";
  Event prog;
  prog.kind = EventKind::kProgramChange;
  prog.a = 40;
  violin.events.push_back(prog);
  auto at = [&](double beats) { return static_cast<std::uint32_t>(std::lround(beats * tpq)); };
  const double totalBeats = seconds * bpm / 60;
  double beat = 1;
  const double lengths[] = {0.25, 0.5, 0.5, 1, 1, 1.5, 2, 3};
  while (beat < totalBeats) {
    const int phrase = 4 + static_cast<int>(u(rng) * 12);
    bool slur = false;
    for (int k = 0; k < phrase && beat < totalBeats; ++k) {
      const double len = lengths[static_cast<int>(u(rng) * 8)];
      if (u(rng) < 0.15) {
        slur = !slur;
        Event cc;
        cc.kind = EventKind::kControlChange;
        cc.a = 68;
        cc.b = slur ? 127 : 0;
        cc.tick = at(beat);
        violin.events.push_back(cc);
      }
      const double sounding = len * (u(rng) < 0.3 ? 0.55 : 0.97);
      Event on;
      on.kind = EventKind::kNoteOn;
      on.a = static_cast<std::uint8_t>(55 + static_cast<int>(u(rng) * 36));
      on.b = static_cast<std::uint8_t>(std::clamp(40 + static_cast<int>(80 * (0.5 + 0.5 * std::sin(beat / 5 + seed))), 1, 127));
      on.tick = at(beat);
      Event off = on;
      off.kind = EventKind::kNoteOff;
      off.b = 0;
      off.tick = at(beat + sounding);
      violin.events.push_back(on);
      violin.events.push_back(off);
      beat += len;
    }
    beat += 1 + std::floor(u(rng) * 3);  // a rest between phrases
  }
  std::stable_sort(violin.events.begin(), violin.events.end(), [](const Event& a, const Event& b) { return a.tick < b.tick; });
  for (auto* tr : {&tempo, &violin}) {
    Event eot;
    eot.kind = EventKind::kEndOfTrack;
    eot.metaType = 0x2F;
    eot.tick = at(beat + 1);
    tr->events.push_back(eot);
  }
  f.tracks = {tempo, violin};
  return midi::parse(midi::serialize(f), "random-part-" + std::to_string(seed));
}

std::size_t writeMotionData(const MotionDataOptions& opt, const std::function<void(const std::string&)>& say) {
  namespace mo = animator::motion;
  std::filesystem::create_directories(opt.out);
  nlohmann::json index = nlohmann::json::array();
  std::size_t total = 0;
  const mo::MelConfig mel;
  for (std::size_t i = 0; i < opt.seeds.size(); ++i) {
    const unsigned seed = opt.seeds[i];
    const std::string name = "part-" + std::to_string(seed);
    const auto file = randomViolinPart(seed, opt.seconds);
    midi::write(opt.out / (name + ".mid"), file);
    RenderOptions ro;
    ro.soundfont = opt.soundfonts.at(i % opt.soundfonts.size());
    ro.sampleRate = 44100;
    ro.tailSeconds = 1.0;
    auto r = renderMidi(file, ro);
    RoomOptions room = opt.room;  // none by default: applyRoom leaves the sound as it is
    room.seed = seed;
    applyRoom(r.audio, room);
    audio::write(opt.out / (name + ".wav"), r.audio);
    const auto mono = audio::resample(audio::mixToMono(r.audio), r.audio.sampleRate, mel.sampleRate);
    const Eigen::MatrixXf features = mo::melSpectrogram(mono, mel);
    const auto gen = mo::generateMotion(file, 1);
    const auto frames = std::min<std::size_t>(static_cast<std::size_t>(features.rows()), gen.poses.size());
    {
      std::ofstream fo(opt.out / (name + ".features.f32"), std::ios::binary), po(opt.out / (name + ".poses.f32"), std::ios::binary);
      for (std::size_t k = 0; k < frames; ++k) {
        const Eigen::VectorXf row = features.row(static_cast<Eigen::Index>(k)).transpose();
        fo.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size() * 4));
        for (const auto& j : gen.poses.frames[k]) {
          const float xyz[3] = {float(j.x()), float(j.y()), float(j.z())};
          po.write(reinterpret_cast<const char*>(xyz), 12);
        }
      }
      if (!fo || !po) throw Error((opt.out / name).string() + ": cannot write the data files");
    }
    std::vector<std::size_t> downbeats;
    for (double b : mo::BeatGrid::of(file).bars) {
      const auto k = static_cast<std::size_t>(std::lround(b * mel.fps));
      if (k < frames) downbeats.push_back(k);
    }
    index.push_back({{"name", name}, {"frames", frames}, {"bands", features.cols()}, {"outputs", mo::kJointCount * 3},
                     {"fps", mel.fps}, {"downbeats", downbeats}, {"soundfont", ro.soundfont.filename().string()},
                     {"strokes", gen.strokes.size()}});
    total += frames;
    if (say) say("[" + std::to_string(i + 1) + "/" + std::to_string(opt.seeds.size()) + "] " + name + ": " +
                 std::to_string(frames) + " frames, " + std::to_string(gen.strokes.size()) + " strokes");
  }
  std::ofstream(opt.out / "index.json") << index.dump(1) << "\n";
  return total;
}

}  // namespace duet::tools
