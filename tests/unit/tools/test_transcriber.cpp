// The transcription front end (basic-pitch's weights run in Eigen): on piano notes rendered by
// two different soundfonts it names the keys that sound, when they start, and nothing in the
// silence; a model folder that is missing or damaged is refused by name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "animator/synth/synth.hpp"
#include "common/audio_file.hpp"
#include "common/error.hpp"
#include "common/midi.hpp"
#include "duet/render.hpp"
#include "midi_builder.hpp"
#include "temp_dir.hpp"
#include "tracker/transcriber.hpp"

namespace fs = std::filesystem;
using namespace duet;
using tracker::NoteActivations;
using tracker::TranscriberModel;

namespace {
using duet::test::TempDir;

struct Played {
  std::vector<int> keys;  // MIDI pitches
  double on, off;         // seconds
};

// At 120 bpm (0.5 s a beat, 480 ticks): single notes across the keyboard, then a chord.
const std::vector<Played> kPlayed = {
    {{60}, 1.0, 1.5}, {{64}, 1.75, 2.25}, {{67}, 2.5, 3.0}, {{72}, 3.25, 3.75}, {{43}, 4.0, 4.75}, {{84}, 5.0, 5.5},
    {{48, 55, 64}, 6.0, 7.0}, {{62}, 7.5, 8.0}};

midi::File score() {
  test::TrackBuilder t;
  t.tempo(0, 500000).program(0, 0, 0);
  double now = 0;
  for (const auto& p : kPlayed) {
    const auto onTick = static_cast<int>((p.on - now) * 960);
    for (std::size_t i = 0; i < p.keys.size(); ++i) t.on(i == 0 ? onTick : 0, 0, p.keys[i], 90);
    const auto len = static_cast<int>((p.off - p.on) * 960);
    for (std::size_t i = 0; i < p.keys.size(); ++i) t.off(i == 0 ? len : 0, 0, p.keys[i]);
    now = p.off;
  }
  t.end(480);
  return midi::parse(test::buildSmf(0, 480, {t}));
}

std::vector<float> render(const std::string& soundfont) {
  tools::RenderOptions ro;
  ro.soundfont = animator::synth::resolveSoundfont(soundfont);
  ro.tailSeconds = 1.0;
  const auto r = tools::renderMidi(score(), ro);
  return audio::resample(audio::mixToMono(r.audio), r.audio.sampleRate, TranscriberModel::kSampleRate);
}

NoteActivations transcribe(const std::string& soundfont) {
  const auto mono = render(soundfont);
  tracker::NoteTranscriber tr(TranscriberModel::shared(TranscriberModel::defaultDir()));
  return tr.transcribe(mono.data(), mono.size());
}

float meanNote(const NoteActivations& a, int key, double from, double to) {
  double s = 0;
  int n = 0;
  for (double t = from; t < to; t += NoteActivations::kHopSeconds, ++n) s += a.noteAt(key, t);
  return n ? static_cast<float>(s / n) : 0.f;
}

// bassSlack: how late a bass key's (below C3) onset may peak. The stream takes a frame's CQT
// with only cqtLookaheadFrames of audio after it (reflected beyond), and a bass kernel reaches
// 0.2-1.5 s ahead, so its onsets come up later than the window's.
void checkActivations(const NoteActivations& a, double bassSlack = 0.035) {
  ASSERT_GT(a.frames, 8.5 / NoteActivations::kHopSeconds);
  for (const auto& p : kPlayed) {
    SCOPED_TRACE(p.keys.front());
    const double from = p.on + 0.1, to = p.off - 0.05;
    for (int k : p.keys) {
      EXPECT_GT(meanNote(a, k - 21, from, to), 0.5);
      // The onset activation of the key peaks within 35 ms of the key's onset.
      const auto lo = static_cast<std::size_t>((p.on - 0.2) / NoteActivations::kHopSeconds);
      const auto hi = static_cast<std::size_t>((p.on + 0.2) / NoteActivations::kHopSeconds);
      std::size_t best = lo;
      for (std::size_t i = lo; i <= hi; ++i)
        if (a.onset[i * 88 + std::size_t(k - 21)] > a.onset[best * 88 + std::size_t(k - 21)]) best = i;
      EXPECT_GT(a.onset[best * 88 + std::size_t(k - 21)], 0.5);
      EXPECT_NEAR(double(best) * NoteActivations::kHopSeconds, p.on, k < 48 ? bassSlack : 0.035);
    }
    // No key that is not played is as active as the quietest played one.
    float weakest = 1.f, strongestOther = 0.f;
    for (int k : p.keys) weakest = std::min(weakest, meanNote(a, k - 21, from, to));
    for (int k = 0; k < 88; ++k)
      if (std::find(p.keys.begin(), p.keys.end(), k + 21) == p.keys.end())
        strongestOther = std::max(strongestOther, meanNote(a, k, from, to));
    EXPECT_LT(strongestOther, weakest);
  }
  // Silence before the first note: nothing is active.
  float most = 0.f;
  for (std::size_t i = 0; i < static_cast<std::size_t>(0.8 / NoteActivations::kHopSeconds); ++i)
    for (int k = 0; k < 88; ++k) most = std::max(most, a.note[i * 88 + std::size_t(k)]);
  EXPECT_LT(most, 0.2f);
}


}  // namespace

TEST(Transcriber, NamesTheKeysThatSoundAndWhenTheyStartOnTwoPianos) {
  for (const char* sf : {"fluid", "timgm"}) {
    SCOPED_TRACE(sf);
    checkActivations(transcribe(sf));
  }
}

// The streaming form (its own normalisation, only a few frames of audio ahead) finds the same
// notes on both pianos; a bass key's onset may come up to 70 ms late.
TEST(Transcriber, TheStreamNamesTheSameKeys) {
  tracker::StreamingTranscriber st(TranscriberModel::shared(TranscriberModel::defaultDir()));
  for (const char* sf : {"fluid", "timgm"}) {
    SCOPED_TRACE(sf);
    const auto mono = render(sf);
    checkActivations(st.transcribe(mono.data(), mono.size()), 0.07);
  }
}

// Each frame once, as the input arrives: any chunking gives the same frames bit for bit, frame
// k comes out when the input reaches 256 (k + latency) + 1 samples and depends on nothing later.
TEST(Transcriber, TheStreamIsCausalAndIndependentOfHowTheInputIsCut) {
  auto mono = render("fluid");
  mono.resize(4 * TranscriberModel::kSampleRate);
  const auto model = TranscriberModel::shared(TranscriberModel::defaultDir());
  tracker::StreamingTranscriber whole(model), bits(model);
  const auto a = whole.transcribe(mono.data(), mono.size());
  const int latency = bits.latencyFrames();
  EXPECT_EQ(latency, tracker::StreamingTranscriberConfig{}.cqtLookaheadFrames + 10);
  std::vector<float> note(88), onset(88);
  long long frame = -1, expect = 0;
  std::size_t at = 0;
  for (std::size_t chunk : {1u, 7u, 256u, 300u, 5000u, 1u}) {
    for (std::size_t i = 0; i < 3 && at < mono.size(); ++i) {
      const std::size_t n = std::min(chunk, mono.size() - at);
      bits.push(&mono[at], n);
      at += n;
      while (bits.pop(frame, note.data(), onset.data())) {
        ASSERT_EQ(frame, expect++);
        EXPECT_LE(256 * (frame + latency) + 1, static_cast<long long>(at)) << "frame " << frame << " came out early";
        for (int k = 0; k < 88; ++k) {
          ASSERT_EQ(note[std::size_t(k)], a.note[std::size_t(frame) * 88 + std::size_t(k)]) << frame;
          ASSERT_EQ(onset[std::size_t(k)], a.onset[std::size_t(frame) * 88 + std::size_t(k)]) << frame;
        }
      }
      // Every frame the input completes is out.
      EXPECT_EQ(expect, std::max<long long>(0, (static_cast<long long>(at) - 1) / 256 - latency + 1));
    }
  }
  ASSERT_GT(expect, 40);
  // Noise from 2 s on changes nothing the stream had given out before it arrived.
  auto changed = mono;
  const std::size_t cut = 2 * TranscriberModel::kSampleRate;
  for (std::size_t i = cut; i < changed.size(); ++i) changed[i] = 0.3f * std::sin(0.37f * float(i)) * std::sin(0.011f * float(i));
  const auto b = whole.transcribe(changed.data(), changed.size());
  const std::size_t safe = (cut - 1) / 256 - std::size_t(latency) + 1;
  for (std::size_t i = 0; i < safe * 88; ++i) ASSERT_EQ(a.note[i], b.note[i]) << "frame " << i / 88;
  bool differs = false;
  for (std::size_t i = safe * 88; i < (safe + 30) * 88; ++i) differs |= a.onset[i] != b.onset[i];
  EXPECT_TRUE(differs);
}

// As a streaming front end would see it: a frame depends on nothing later than its look-ahead
// (and half the CQT's kernel), and with 20 frames (232 ms) of it the notes are still found.
TEST(Transcriber, TheCausalFormLooksNoFurtherAheadThanItsLookAhead) {
  auto mono = render("fluid");
  tracker::NoteTranscriber tr(TranscriberModel::shared(TranscriberModel::defaultDir()));
  constexpr int kLook = 20, kBlock = 40;
  const auto a = tr.transcribeCausal(mono.data(), mono.size(), kLook, kBlock);
  // Everything from 5 s on replaced by noise: the blocks that end a look-ahead before 5 s are
  // unchanged, bit for bit.
  auto changed = mono;
  const std::size_t cut = 5 * TranscriberModel::kSampleRate;
  for (std::size_t i = cut; i < changed.size(); ++i) changed[i] = 0.3f * std::sin(0.37f * float(i)) * std::sin(0.011f * float(i));
  const auto b = tr.transcribeCausal(changed.data(), changed.size(), kLook, kBlock);
  ASSERT_EQ(a.frames, b.frames);
  const std::size_t safe = (cut - TranscriberModel::kHop) / TranscriberModel::kHop - kLook - kBlock;
  for (std::size_t i = 0; i < safe * 88; ++i) ASSERT_EQ(a.note[i], b.note[i]) << "frame " << i / 88;
  bool differs = false;
  for (std::size_t i = safe * 88; i < b.note.size(); ++i) differs |= a.note[i] != b.note[i];
  EXPECT_TRUE(differs);  // and the later frames do see the change
  // The notes, from the causal form: each played key's onset peak within 35 ms, above 0.5.
  for (const auto& p : kPlayed)
    for (int k : p.keys) {
      const auto lo = static_cast<std::size_t>((p.on - 0.2) / NoteActivations::kHopSeconds);
      std::size_t best = lo;
      for (std::size_t i = lo; i <= lo + 35; ++i)
        if (a.onset[i * 88 + std::size_t(k - 21)] > a.onset[best * 88 + std::size_t(k - 21)]) best = i;
      EXPECT_GT(a.onset[best * 88 + std::size_t(k - 21)], 0.5) << k;
      EXPECT_NEAR(double(best) * NoteActivations::kHopSeconds, p.on, 0.035) << k;
    }
  EXPECT_THROW(tr.transcribeCausal(mono.data(), mono.size(), 170, 16), duet::Error);
  EXPECT_THROW(tr.transcribeCausal(mono.data(), mono.size(), 0, 0), duet::Error);
}

TEST(Transcriber, AMissingOrDamagedModelIsRefusedByName) {
  TempDir dir("duet-transcriber");
  try {
    TranscriberModel::read(dir.path);
    FAIL() << "an empty folder was read";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("model.json"), std::string::npos) << e.what();
  }
  const fs::path src = TranscriberModel::defaultDir();
  fs::copy_file(src / "model.json", dir.path / "model.json");
  {  // the shard cut short
    std::ifstream in(src / "group1-shard1of1.bin", std::ios::binary);
    std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream out(dir.path / "group1-shard1of1.bin", std::ios::binary);
    out.write(b.data(), static_cast<std::streamsize>(b.size() / 2));
  }
  try {
    TranscriberModel::read(dir.path);
    FAIL() << "a truncated shard was read";
  } catch (const duet::Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("group1-shard1of1.bin"), std::string::npos) << e.what();
  }
  {  // not JSON
    std::ofstream out(dir.path / "model.json");
    out << "{\"weightsManifest\": [";
  }
  EXPECT_THROW(TranscriberModel::read(dir.path), duet::Error);
}
