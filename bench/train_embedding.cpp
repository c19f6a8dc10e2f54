// Trains the tracker's frame embedding (tracker/embedding.hpp) and writes its weight file.
//
// The training material is made here, from nothing in the repository's benchmark: random piano
// textures (block chords, Alberti basses, arpeggios, runs, pedalled broken chords, sparse
// melodies; random keys, tempi, registers, dynamics, sustain pedal) with a violin line, each
// rendered several times through the training pianos (FluidR3, TimGM6mb, MuseScore General,
// FluidR3 Mono), dry or in rooms (RT60 0-2.2 s) with noise, the violin leaking in or not. All
// renderings of one texture share its timing exactly, so frame t of one is frame t of another:
// those are the "same" pairs; frames 0.1-2 s apart (also across renderings) are the "different"
// ones. The csound GM bank's piano (the benchmark's concert piano) is never used here.
//
// It then reports, on held-out textures (other seeds) played by the csound piano in a hall with
// the violin leaking against a dry FluidR3 reference, how often each representation ranks the true
// frame first among the frames within 1 s (within 2 frames), for the base features, the embedding
// alone and mixtures: a quick proxy; the tracking benchmark is the measure.
//
//   duet-train-embedding --out models/frame-embedding-v1.bin [--textures 24] [--seconds 50]
//       [--dims 48] [--lags 0,3,8] [--no-onsets] [--regularisation 0.001] [--eval-textures 4]
//       [--pianos fluid,timgm,musescore,FILE,recorded:NAME] [--eval-piano csound] [--work DIR]
//       [--evaluate MODEL]   (only the held-out check, of a weight file)
//       [--eq]   (the random conditions also colour the piano: random shelves and a peak)
//       [--export FILE]   (also writes every rendering's inputs: "DUETEMBX", then per texture
//                          uint32 frames, renderings, inputs and the float32 rows; for
//                          scripts/train_embedding.py)
//       [--perform SHARE]   (that share of the random renderings is another performance of the
//                            same notes: loudness, lengths, a chord's spread, the pedal)
//
// --pianos: the training pianos (a soundfont's name or file, or recorded:NAME for a piano of
// bench/pianos, built into --work); --eval-piano: the held-out check's live piano.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <unistd.h>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "common/midi.hpp"
#include "duet/render.hpp"
#include "duet/room.hpp"
#include "duet_midi.hpp"
#include "recorded_piano.hpp"
#include "tracker/embedding.hpp"
#include "tracker/features.hpp"

namespace fs = std::filesystem;
namespace midi = duet::midi;
using namespace duet;

namespace {

constexpr int kRate = 22050;

using bench::event;

// How another pianist might play the same notes at the same moments: each note's loudness
// (a global level, the hands' balance, every note its own), its length (legato or detached),
// a chord's spread (each note a few ms early or late) and the sustain pedal (a bar pedalled or
// not, a change a little early or late). Frame t of a variant is still frame t of the original.
struct Performance {
  unsigned seed = 0;  // 0: the texture as written
};

// A random piano texture with a violin line over it, played as `perf` says.
midi::File randomTexture(unsigned seed, double seconds, Performance perf = {}) {
  std::mt19937 rng(seed);
  std::mt19937 prng(perf.seed);  // the performance's own draws: the notes stay those of `seed`
  auto puni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(prng); };
  const bool varied = perf.seed != 0;
  const double level = varied ? puni(-18, 12) : 0, balance = varied ? puni(-12, 12) : 0;
  const double lengthScale = varied ? std::exp(puni(std::log(0.45), std::log(1.4))) : 1;
  const double spreadMs = varied ? puni(0, 12) : 0, pedalFlip = varied ? puni(0, 0.4) : 0;
  auto uni = [&](int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); };
  const double bpm = std::uniform_real_distribution<double>(58, 150)(rng);
  const int bars = std::max(4, static_cast<int>(seconds * bpm / 60 / 4));
  const int key = uni(0, 11);
  const bool minor = uni(0, 2) == 0;
  const int majorScale[] = {0, 2, 4, 5, 7, 9, 11}, minorScale[] = {0, 2, 3, 5, 7, 8, 11};
  const int* scale = minor ? minorScale : majorScale;
  auto pitchOf = [&](int degree, int octave) {  // degree may exceed 6
    const int o = degree >= 0 ? degree / 7 : (degree - 6) / 7;
    return 12 * (octave + 1 + o) + key + scale[((degree % 7) + 7) % 7];
  };
  bench::DuetTracks d(bpm);
  auto& violin = d.violin;
  auto& piano = d.piano;
  const double ticksPerMs = 480 * bpm / 60000;
  auto note = [&](midi::Track& t, int ch, std::uint32_t on, std::uint32_t len, int pitch, int vel) {
    if (pitch < 21 || pitch > 108) return;
    if (varied && &t == &piano) {  // the violin is the animator's: it keeps its part as written
      vel = static_cast<int>(std::lround(vel + level + (pitch < 60 ? balance : -balance) + puni(-10, 10)));
      len = static_cast<std::uint32_t>(std::max(30.0, len * lengthScale * puni(0.8, 1.2)));
      const auto shift = static_cast<long>(std::lround(puni(-spreadMs, spreadMs) * ticksPerMs));
      on = static_cast<std::uint32_t>(std::max(0L, static_cast<long>(on) + shift));
    }
    t.events.push_back(event(on, midi::EventKind::kNoteOn, ch, pitch, std::clamp(vel, 1, 127)));
    t.events.push_back(event(on + std::max<std::uint32_t>(len, 30), midi::EventKind::kNoteOff, ch, pitch, 0));
  };
  const std::uint32_t q = 480, bar = 4 * q;
  int dyn = uni(55, 95);
  for (int b = 0; b < bars; ++b) {
    const std::uint32_t t0 = static_cast<std::uint32_t>(b) * bar;
    if (b % 4 == 0) dyn = std::clamp(dyn + uni(-20, 20), 40, 110);
    const int root = uni(0, 6);
    const int chord[] = {root, root + 2, root + 4, root + 6};
    const int sevenths = uni(0, 3) == 0 ? 4 : 3;
    const int octave = uni(3, 4);
    const int texture = uni(0, 6);
    bool pedal = texture == 4 || uni(0, 3) == 0;
    if (varied && puni(0, 1) < pedalFlip) pedal = !pedal;
    if (pedal) {
      const auto early = static_cast<std::uint32_t>(varied ? puni(0, 60) * ticksPerMs : 0);
      const auto late = static_cast<std::uint32_t>(varied ? puni(0, 80) * ticksPerMs : 0);
      piano.events.push_back(event(t0 + 10 + late, midi::EventKind::kControlChange, 1, 64, 127));
      piano.events.push_back(event(t0 + bar - 20 - std::min<std::uint32_t>(early, bar / 4), midi::EventKind::kControlChange, 1, 64, 0));
    }
    auto v = [&] { return dyn + uni(-12, 12); };
    switch (texture) {
      case 0: {  // block chords
        const int hits = 1 << uni(0, 2);
        for (int h = 0; h < hits; ++h) {
          const std::uint32_t on = t0 + static_cast<std::uint32_t>(h) * bar / hits, len = bar / hits - 20;
          note(piano, 1, on, len, pitchOf(chord[0], octave - 1), v());
          for (int k = 0; k < sevenths; ++k) note(piano, 1, on, len, pitchOf(chord[k], octave), v());
        }
        break;
      }
      case 1:  // Alberti bass + melody
        for (int k = 0; k < 8; ++k) {
          const int idx[] = {0, 2, 1, 2};
          note(piano, 1, t0 + k * q / 2, q / 2 - 10, pitchOf(chord[idx[k % 4]], octave - 1), v() - 10);
        }
        for (int k = 0; k < 4; ++k) note(piano, 1, t0 + k * q, q - 20, pitchOf(root + uni(-2, 6), octave + 1), v());
        break;
      case 2: {  // arpeggio over two octaves, 16ths
        const bool down = uni(0, 1);
        for (int k = 0; k < 16; ++k) {
          const int step = down ? 15 - k : k;
          note(piano, 1, t0 + k * q / 4, q / 4, pitchOf(chord[step % 3] + 7 * (step / 3 % 3), octave - 1), v());
        }
        break;
      }
      case 3:  // scale run in the right hand, bass in halves
        for (int k = 0; k < 16; ++k) note(piano, 1, t0 + k * q / 4, q / 4 - 5, pitchOf(root + (uni(0, 1) ? k : -k), octave + 1), v());
        note(piano, 1, t0, 2 * q - 20, pitchOf(chord[0], octave - 2), v());
        note(piano, 1, t0 + 2 * q, 2 * q - 20, pitchOf(chord[2], octave - 2), v());
        break;
      case 4:  // pedalled broken chord: every note held to the bar's end
        for (int k = 0; k < 8; ++k) {
          const std::uint32_t on = t0 + k * q / 2;
          note(piano, 1, on, t0 + bar - on - 10, pitchOf(chord[k % sevenths] + 7 * (k / sevenths), octave - 1), v());
        }
        break;
      case 5:  // sparse melody with rests
        for (int k = 0; k < 4; ++k)
          if (uni(0, 2) > 0) note(piano, 1, t0 + k * q, static_cast<std::uint32_t>(uni(1, 3)) * q / 2, pitchOf(root + uni(0, 7), octave + 1), v());
        break;
      default:  // octave bass, syncopated chords
        note(piano, 1, t0, q, pitchOf(chord[0], octave - 2), v());
        note(piano, 1, t0, q, pitchOf(chord[0], octave - 1), v());
        for (std::uint32_t on : {q / 2 * 3, q / 2 * 5, q / 2 * 7})
          for (int k = 0; k < 3; ++k) note(piano, 1, t0 + on, q / 2 - 10, pitchOf(chord[k], octave), v() - 5);
        break;
    }
    // The violin: notes of 1-4 beats or rests, in its range.
    for (std::uint32_t beat = 0; beat < 4;) {
      const std::uint32_t len = static_cast<std::uint32_t>(uni(1, 4 - static_cast<int>(beat)));
      if (uni(0, 4) > 0) note(violin, 0, t0 + beat * q, len * q - 30, pitchOf(root + uni(0, 9), 4 + uni(0, 1)), dyn + uni(-5, 15));
      beat += len;
    }
  }
  return d.finish();
}

fs::path g_work;  // where recorded pianos are built

struct Condition {
  std::string soundfont;     // piano
  double rt60 = 0, noiseDb = -200;
  double leakDb = std::nan("");  // violin under the piano's RMS; NaN: none
  std::string violinFont = "fluid";
  unsigned seed = 1;
  // The piano's colour (its brightness, a microphone, a hall's walls): biquads in series on
  // the piano, {kind 0 low shelf / 1 peak / 2 high shelf, Hz, dB}. Empty: none.
  std::vector<std::array<double, 3>> eq;
  std::string describe() const {
    std::ostringstream o;
    o << soundfont << " rt60 " << rt60 << " noise " << noiseDb;
    if (!std::isnan(leakDb)) o << " leak " << leakDb << " dB (" << violinFont << ")";
    for (const auto& [kind, hz, db] : eq) o << (kind == 0 ? " low" : kind == 1 ? " peak" : " high") << " " << hz << " Hz " << db << " dB";
    return o.str();
  }
};

// RBJ's cookbook biquads (shelves with slope 1, peaks with Q 1), on interleaved audio.
void equalise(audio::Buffer& b, const std::vector<std::array<double, 3>>& eq) {
  for (const auto& [kind, hz, db] : eq) {
    const double A = std::pow(10.0, db / 40), w0 = 2 * M_PI * hz / b.sampleRate, cw = std::cos(w0), sw = std::sin(w0);
    double b0, b1, b2, a0, a1, a2;
    if (kind == 1) {
      const double alpha = sw / 2;
      b0 = 1 + alpha * A, b1 = -2 * cw, b2 = 1 - alpha * A, a0 = 1 + alpha / A, a1 = -2 * cw, a2 = 1 - alpha / A;
    } else {
      const double alpha = sw / 2 * std::sqrt(2.0), r = 2 * std::sqrt(A) * alpha, s = kind == 0 ? 1 : -1;
      b0 = A * ((A + 1) - s * (A - 1) * cw + r);
      b1 = s * 2 * A * ((A - 1) - s * (A + 1) * cw);
      b2 = A * ((A + 1) - s * (A - 1) * cw - r);
      a0 = (A + 1) + s * (A - 1) * cw + r;
      a1 = -s * 2 * ((A - 1) + s * (A + 1) * cw);
      a2 = (A + 1) + s * (A - 1) * cw - r;
    }
    for (int ch = 0; ch < b.channels; ++ch) {
      double x1 = 0, x2 = 0, y1 = 0, y2 = 0;
      for (std::size_t i = static_cast<std::size_t>(ch); i < b.samples.size(); i += static_cast<std::size_t>(b.channels)) {
        const double x = b.samples[i];
        const double y = (b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2) / a0;
        x2 = x1, x1 = x, y2 = y1, y1 = y;
        b.samples[i] = static_cast<float>(y);
      }
    }
  }
}

std::vector<float> renderCondition(const midi::File& f, const Condition& c) {
  tools::RenderOptions ro;
  ro.tracks = {2};
  ro.soundfont = bench::pianoSound(g_work, c.soundfont);
  ro.tailSeconds = 0.5;
  auto piano = tools::renderMidi(f, ro);
  equalise(piano.audio, c.eq);
  if (!std::isnan(c.leakDb)) {
    tools::RenderOptions vo = ro;
    vo.tracks = {1};
    vo.soundfont = bench::pianoSound(g_work, c.violinFont);
    tools::mixUnder(piano.audio.samples, tools::renderMidi(f, vo).audio.samples, c.leakDb);
  }
  tools::RoomOptions room;
  room.rt60Seconds = c.rt60;
  room.noiseDb = c.noiseDb;
  room.seed = c.seed;
  tools::applyRoom(piano.audio, room);
  return audio::resample(audio::mixToMono(piano.audio), piano.audio.sampleRate, kRate);
}

// Per frame: the base feature vector and the embedding's input.
struct Frames {
  std::size_t count = 0;
  int dims = 0, inDims = 0;
  std::vector<float> feat, x;
};

Frames frames(const std::vector<float>& mono, const tracker::FeatureConfig& fc, const std::vector<int>& lags, bool onsets) {
  tracker::FeatureExtractor fx(fc);
  tracker::EmbeddingInput in(fx.bins() + 1, lags, onsets);
  Frames f;
  f.dims = fx.dimensions();
  f.inDims = in.dims();
  const auto hop = static_cast<std::size_t>(fc.hopSamples);
  f.count = mono.size() / hop;
  f.feat.resize(f.count * static_cast<std::size_t>(f.dims));
  f.x.resize(f.count * static_cast<std::size_t>(f.inDims));
  const int part = fx.bins() + 1;
  const double ws = std::sqrt(fc.spectrumWeight()), wo = std::sqrt(fc.onsetWeight);
  std::vector<float> us(static_cast<std::size_t>(part)), uo(us.size());
  for (std::size_t t = 0; t < f.count; ++t) {
    float* v = f.feat.data() + t * static_cast<std::size_t>(f.dims);
    fx.process(mono.data() + t * hop, v);
    for (int i = 0; i < part; ++i) {
      us[static_cast<std::size_t>(i)] = static_cast<float>(v[i] / ws);
      uo[static_cast<std::size_t>(i)] = static_cast<float>(v[part + i] / wo);
    }
    in.push(us.data(), uo.data(), f.x.data() + t * static_cast<std::size_t>(f.inDims));
  }
  return f;
}

std::vector<int> parseLags(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(std::stoi(item));
  if (out.empty()) throw Error("--lags: give at least one lag, e.g. 0,3,8");
  return out;
}

}  // namespace

int main(int argc, char** argv) try {
  fs::path out;
  int textures = 24, evalTextures = 4, dims = 48;
  double seconds = 50, reg = 1e-3;
  std::string lagList = "0,3,8";
  std::string pianoList = "fluid,timgm,musescore,/usr/share/sounds/sf3/FluidR3Mono_GM.sf3", evalPiano = "csound";
  fs::path work = fs::temp_directory_path() / "duet-train-embedding";
  bool eq = false;  // the random conditions also colour the piano (Condition::eq)
  double perform = 0;  // the share of the random renderings played as another performance
  fs::path exportPath;  // the training inputs, for scripts/train_embedding.py
  fs::path evaluate;  // a weight file to check on the held-out textures instead of training one
  bool onsets = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(a + " needs a value");
      return argv[++i];
    };
    if (a == "--out") out = next();
    else if (a == "--textures") textures = std::stoi(next());
    else if (a == "--eval-textures") evalTextures = std::stoi(next());
    else if (a == "--seconds") seconds = std::stod(next());
    else if (a == "--dims") dims = std::stoi(next());
    else if (a == "--lags") lagList = next();
    else if (a == "--no-onsets") onsets = false;
    else if (a == "--pianos") pianoList = next();
    else if (a == "--eval-piano") evalPiano = next();
    else if (a == "--work") work = next();
    else if (a == "--evaluate") evaluate = next();
    else if (a == "--eq") eq = true;
    else if (a == "--perform") perform = std::stod(next());
    else if (a == "--export") exportPath = next();
    else if (a == "--regularisation") reg = std::stod(next());
    else throw Error("unknown option " + a + " (see the comment at the top of bench/train_embedding.cpp)");
  }
  const auto lags = parseLags(lagList);
  // The features without an embedding (the weights of the parts it replaces a share of; the
  // unit parts it is trained on do not depend on them).
  tracker::FeatureConfig fc;
  fc.embeddingWeight = 0;
  fc.onsetWeight = 0.6;
  fc.chromaWeight = 0.3;
  std::vector<std::string> pianos;
  for (std::size_t at = 0; at <= pianoList.size();) {
    const auto comma = std::min(pianoList.find(',', at), pianoList.size());
    if (comma > at) pianos.push_back(pianoList.substr(at, comma - at));
    at = comma + 1;
  }
  if (pianos.empty()) throw Error("--pianos names no piano");
  // The violin leaks in through the GM soundfonts among them (a recorded piano has no violin).
  std::vector<std::string> violins;
  for (const auto& p : pianos)
    if (p.rfind("recorded:", 0) != 0) violins.push_back(p);
  if (violins.empty()) violins.push_back("fluid");
  g_work = work;
  std::mt19937 rng(2026);
  auto randomCondition = [&](unsigned seed) {
    Condition c;
    c.soundfont = pianos[rng() % pianos.size()];
    c.rt60 = std::uniform_real_distribution<double>(0, 1) (rng) < 0.2 ? 0 : std::uniform_real_distribution<double>(0.2, 2.2)(rng);
    c.noiseDb = std::uniform_real_distribution<double>(0, 1)(rng) < 0.3 ? -200 : std::uniform_real_distribution<double>(-66, -42)(rng);
    if (std::uniform_real_distribution<double>(0, 1)(rng) < 0.5) {
      c.leakDb = std::uniform_real_distribution<double>(-2, 13)(rng);
      c.violinFont = violins[rng() % violins.size()];
    }
    if (eq) {
      auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
      c.eq.push_back({0, u(100, 400), u(-6, 6)});
      c.eq.push_back({1, std::exp(u(std::log(200.0), std::log(4000.0))), u(-6, 6)});
      c.eq.push_back({2, u(1500, 5000), u(-12, 6)});
    }
    c.seed = seed;
    return c;
  };

  tracker::EmbeddingModel model;
  if (!evaluate.empty()) {
    model = tracker::EmbeddingModel::read(tracker::EmbeddingModel::resolve(evaluate.string()));
    onsets = model.onsets;
    if (model.specLags != lags) throw Error(evaluate.string() + ": its lags differ from --lags");
  } else {
    std::unique_ptr<FILE, int (*)(FILE*)> exportOwner(nullptr, &std::fclose);
    FILE* exportFile = nullptr;
    if (!exportPath.empty()) {
      exportOwner.reset(std::fopen(exportPath.string().c_str(), "wb"));
      if (!exportOwner) throw Error(exportPath.string() + ": cannot write");
      exportFile = exportOwner.get();
      std::fwrite("DUETEMBX", 8, 1, exportFile);
    }
    tracker::EmbeddingTrainer trainer(0);
    bool trainerMade = false;
    const int conditionsPerTexture = 6;
    for (int t = 0; t < textures; ++t) {
      const auto f = randomTexture(1000 + static_cast<unsigned>(t), seconds);
      std::vector<Frames> r;
      std::vector<Condition> conds;
      conds.push_back({pianos[static_cast<std::size_t>(t) % pianos.size()], 0, -200, std::nan(""), "fluid", 1});
      for (int k = 1; k < conditionsPerTexture; ++k) conds.push_back(randomCondition(static_cast<unsigned>(100 * t + k)));
      std::vector<midi::File> played{f};
      for (int k = 1; k < conditionsPerTexture; ++k)
        played.push_back(perform > 0 && std::uniform_real_distribution<double>(0, 1)(rng) < perform
                             ? randomTexture(1000 + static_cast<unsigned>(t), seconds, {static_cast<unsigned>(7000 + 100 * t + k)})
                             : f);
      for (std::size_t k = 0; k < conds.size(); ++k) r.push_back(frames(renderCondition(played[k], conds[k]), fc, lags, onsets));
      if (!trainerMade) {
        model.bins = (r[0].dims - 13) / 2 - 1;
        trainer = tracker::EmbeddingTrainer(r[0].inDims);
        trainerMade = true;
      }
      std::size_t n = r[0].count;
      for (const auto& x : r) n = std::min(n, x.count);
      const auto in = static_cast<std::size_t>(r[0].inDims);
      if (exportFile) {  // texture: frames, renderings, then each rendering's n x inDims inputs
        const std::uint32_t head[3] = {static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(r.size()),
                                       static_cast<std::uint32_t>(in)};
        std::fwrite(head, sizeof head, 1, exportFile);
        for (const auto& x : r) std::fwrite(x.x.data(), sizeof(float), n * in, exportFile);
        if (std::ferror(exportFile)) throw Error(exportPath.string() + ": write failed (disk full?)");
      }
      std::uniform_int_distribution<std::size_t> pick(0, r.size() - 1);
      std::uniform_int_distribution<int> off(5, 100);
      for (std::size_t i = 0; i < n; i += 2) {
        for (int p = 0; p < 3; ++p) {
          const std::size_t a = pick(rng);
          std::size_t b = pick(rng);
          if (b == a) b = (a + 1) % r.size();
          trainer.addSame(r[a].x.data() + i * in, r[b].x.data() + i * in);
          const int d = off(rng) * (rng() % 2 ? 1 : -1);
          const auto j = static_cast<std::ptrdiff_t>(i) + d;
          if (j >= 0 && static_cast<std::size_t>(j) < n) trainer.addDifferent(r[a].x.data() + i * in, r[b].x.data() + static_cast<std::size_t>(j) * in);
        }
      }
      std::fprintf(stderr, "texture %d/%d: %zu frames, %zu same / %zu different pairs so far\n", t + 1, textures, n,
                   trainer.samePairs(), trainer.differentPairs());
    }
    if (exportFile && (std::fflush(exportFile) != 0 || std::ferror(exportFile)))
      throw Error(exportPath.string() + ": write failed (disk full?)");
    model.specLags = lags;
    model.sampleRate = fc.sampleRate;
    model.hopSamples = fc.hopSamples;
    model.windowSamples = fc.windowSamples;
    model.onsets = onsets;
    trainer.solve(dims, reg, model);
    std::fprintf(stderr, "eigenvalues: first %.2f, 8th %.2f, last %.2f\n", model.eigenvalues.front(),
                 model.eigenvalues[std::min<std::size_t>(7, model.eigenvalues.size() - 1)], model.eigenvalues.back());
    if (!out.empty()) {
      model.write(out);
      std::fprintf(stderr, "wrote %s\n", out.string().c_str());
    }
  }

  // Held out: other textures, the csound piano in a hall with the violin leaking, against a dry FluidR3.
  std::printf("%-40s %8s %8s %8s\n", "representation", "top1%", "margin", "costTrue");
  // [m]: the same performance live; [5 + m]: another performance of the same notes.
  std::vector<std::vector<double>> top(10), margin(10), costTrue(10);
  const double mixes[] = {0.0, 0.25, 0.5, 0.75, 1.0};
  const fs::path tmp = fs::temp_directory_path() / ("duet-embedding-" + std::to_string(::getpid()) + ".bin");
  model.write(tmp);
  for (int t = 0; t < evalTextures; ++t) {
    const auto f = randomTexture(900000 + static_cast<unsigned>(t), seconds);
    const Condition ref{"fluid", 0, -200, std::nan(""), "fluid", 1};
    const Condition live{evalPiano, 1.8, -45, 6, "fluid", 7};
    const auto refAudio = renderCondition(f, ref);
    const std::vector<float> lives[2] = {renderCondition(f, live),
                                         renderCondition(randomTexture(900000 + static_cast<unsigned>(t), seconds, {990000 + static_cast<unsigned>(t)}), live)};
    for (int share5 = 0; share5 < 5; ++share5) {
      tracker::FeatureConfig c = fc;
      c.embedding = tmp.string();
      // The embedding takes that share from every part alike (all but a trace at 1).
      const double share = std::min(mixes[share5], 0.999);
      c.embeddingWeight = share;
      c.onsetWeight = fc.onsetWeight * (1 - share);
      c.chromaWeight = fc.chromaWeight * (1 - share);
      const auto a = frames(refAudio, c, lags, onsets);  // the reference once, for both lives
      for (int which = 0; which < 2; ++which) {
        const int m = 5 * which + share5;
        const auto b = frames(lives[which], c, lags, onsets);
        const std::size_t n = std::min(a.count, b.count);
        const auto d = static_cast<std::size_t>(a.dims);
        for (std::size_t i = 60; i + 60 < n; i += 3) {
          const float* lv = b.feat.data() + i * d;
          const double ct = tracker::frameCost(lv, a.feat.data() + i * d, a.dims);
          double best = 1e9;
          for (int k = -50; k <= 50; ++k) {
            if (std::abs(k) <= 2) continue;
            best = std::min(best, double(tracker::frameCost(lv, a.feat.data() + (i + k) * d, a.dims)));
          }
          top[m].push_back(ct < best ? 1 : 0);
          margin[m].push_back(best - ct);
          costTrue[m].push_back(ct);
        }
      }
    }
  }
  fs::remove(tmp);
  for (int m = 0; m < 10; ++m) {
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? 0 : s / v.size();
    };
    char name[64];
    std::snprintf(name, sizeof name, "embedding share %.2f, %s", mixes[m % 5], m < 5 ? "same performance" : "another");
    std::printf("%-40s %8.1f %8.4f %8.4f\n", name, 100 * mean(top[m]), mean(margin[m]), mean(costTrue[m]));
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "duet-train-embedding: %s\n", e.what());
  return 1;
}
