#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "common/audio_file.hpp"
#include "common/bundle.hpp"
#include "common/config.hpp"
#include "common/csv.hpp"
#include "common/dot.hpp"
#include "common/error.hpp"
#include "common/monotone_map.hpp"
#include "common/spsc_ring.hpp"
#include "common/tempo_curve.hpp"
#include "common/triple_buffer.hpp"

using namespace duet;
namespace fs = std::filesystem;

namespace {
fs::path tmpDir() {
  auto d = fs::temp_directory_path() / ("duet-test-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
audio::Buffer sine(int rate, int channels, double hz, double seconds) {
  audio::Buffer b{rate, channels, {}};
  const auto n = static_cast<std::size_t>(rate * seconds);
  b.samples.resize(n * channels);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < channels; ++c) b.samples[i * channels + c] = 0.5f * std::sin(2 * M_PI * hz * i / rate);
  return b;
}
// Frequency by zero crossings.
double estimateHz(const std::vector<float>& x, int rate) {
  int crossings = 0;
  for (std::size_t i = 1; i < x.size(); ++i) crossings += (x[i - 1] < 0) != (x[i] < 0);
  return crossings / 2.0 / (double(x.size()) / rate);
}
}  // namespace

TEST(Audio, WavFlacOggRoundTripAnyRateAndChannels) {
  // Every channel its own tone and level (c: 220 (c + 1) Hz at 0.6 / (c + 1)), so a swapped,
  // dropped or duplicated channel shows.
  for (const char* ext : {".wav", ".flac", ".ogg"}) {
    for (int rate : {8000, 44100, 48000}) {
      for (int ch : {1, 2, 3}) {
        const auto path = tmpDir() / (std::string("t") + std::to_string(rate) + "_" + std::to_string(ch) + ext);
        audio::Buffer b{rate, ch, {}};
        const std::size_t n = static_cast<std::size_t>(rate / 2);
        b.samples.resize(n * ch);
        for (std::size_t i = 0; i < n; ++i)
          for (int c = 0; c < ch; ++c)
            b.samples[i * ch + c] = static_cast<float>(0.6 / (c + 1) * std::sin(2 * M_PI * 220 * (c + 1) * double(i) / rate));
        audio::write(path, b);
        const auto r = audio::read(path);
        EXPECT_EQ(r.sampleRate, rate);
        ASSERT_EQ(r.channels, ch);
        auto channel = [&](const audio::Buffer& x, int c) {
          std::vector<float> v;
          for (std::size_t i = 0; i < x.frames(); ++i) v.push_back(x.samples[i * x.channels + c]);
          return v;
        };
        if (std::string(ext) == ".ogg") {  // lossy: each channel's pitch and level, not its samples
          EXPECT_NEAR(double(r.frames()), double(b.frames()), b.frames() * 0.02) << path;
          for (int c = 0; c < ch; ++c) {
            const auto v = channel(r, c);
            EXPECT_NEAR(estimateHz(v, rate), 220.0 * (c + 1), 5) << path << " channel " << c;
            double peak = 0;
            for (float s : v) peak = std::max(peak, double(std::abs(s)));
            EXPECT_NEAR(peak, 0.6 / (c + 1), 0.06) << path << " channel " << c;
          }
          continue;
        }
        ASSERT_EQ(r.frames(), b.frames()) << path;
        double worst = 0;
        for (std::size_t i = 0; i < b.samples.size(); ++i) worst = std::max(worst, double(std::abs(r.samples[i] - b.samples[i])));
        EXPECT_LT(worst, 1e-4) << path << ": every sample of every channel (16-bit: 3e-5)";
      }
    }
  }
}

TEST(Audio, ResampleKeepsPitchAndDuration) {
  const auto b = sine(48000, 2, 440, 1.0);
  const auto mono = audio::mixToMono(b);
  const auto r = audio::resample(mono, 48000, 22050);
  EXPECT_NEAR(double(r.size()), 22050, 30);
  EXPECT_NEAR(estimateHz(r, 22050), 440, 2);
}

TEST(Audio, StreamWriterPadsSilence) {
  const auto path = tmpDir() / "stream.wav";
  {
    audio::StreamWriter w(path, 44100, 2);
    w.writeSilence(44100);
    std::vector<float> one(2 * 100, 0.25f);
    w.writeFrames(one.data(), 100);
    EXPECT_EQ(w.framesWritten(), 44200u);
  }
  const auto r = audio::read(path);
  EXPECT_EQ(r.frames(), 44200u);
  EXPECT_EQ(r.samples[0], 0.0f);
  EXPECT_NEAR(r.samples[2 * 44150], 0.25f, 1e-3);
}

TEST(Audio, MissingAndCorruptFilesGiveClearErrors) {
  EXPECT_THROW(
      {
        try {
          audio::read("/nonexistent/live.wav");
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos);
          throw;
        }
      },
      Error);
  const auto bad = tmpDir() / "corrupt.wav";
  std::ofstream(bad) << "RIFF\x10\x00\x00\x00WAVEfmt garbage that is not audio";
  try {
    audio::read(bad);
    FAIL() << "corrupt WAV accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt.wav"), std::string::npos);
  }
}

TEST(Audio, AWavWhoseListChunkOverflowsIsRefusedNotDecodedForEver) {
  // libsndfile 1.2.0 loops for ever on this header (the audio fuzzer found it): a LIST chunk of
  // 26 bytes holding an INFO subchunk that claims 4 GiB. Every way in refuses it by name.
  std::string wav("RIFF\x46\x02\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00\x01\x00\x40\x1f\x00\x00\x80\x3e\x00\x00"
                  "\x02\x00\x10\x00LIST\x1a\x00\x00\x00INFOIS\xff\xff\xff\xff\xff\xff",
                  56);
  wav += std::string(14, '\xff');
  wav += std::string("data\x08\x00\x00\x00", 8) + std::string(8, '\x01');
  const auto path = tmpDir() / "list-overflow.wav";
  std::ofstream(path, std::ios::binary) << wav;
  auto refused = [](auto&& open) {
    try {
      open();
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("LIST chunk"), std::string::npos) << e.what();
    }
  };
  // ... and one whose LIST chunk claims more than the file holds (the fuzzer's second find).
  std::string longList = wav;
  longList.replace(40, 4, std::string("\x1a\x46\xff\xff", 4));
  const auto longPath = tmpDir() / "list-long.wav";
  std::ofstream(longPath, std::ios::binary) << longList;
  refused([&] { audio::read(longPath); });
  refused([&] { audio::read(path); });
  refused([&] { audio::MonoReader(path, 22050); });
  refused([&] {
    audio::decode(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(wav.data()), wav.size()), "mem.wav");
  });
  // The same file with subchunks that fit is read: the first of 6 bytes, then an empty one.
  std::string ok = wav;
  ok.replace(52, 4, std::string("\x06\x00\x00\x00", 4));
  ok.replace(62, 8, std::string("ICMT\x00\x00\x00\x00", 8));
  const auto okPath = tmpDir() / "list-ok.wav";
  std::ofstream(okPath, std::ios::binary) << ok;
  const auto b = audio::read(okPath);
  EXPECT_EQ(b.channels, 1);
  EXPECT_EQ(b.sampleRate, 8000);
}

TEST(Config, ErrorsCarryDottedPathsTypesAndRanges) {
  const auto j = nlohmann::json::parse(R"({"tracker":{"odtw":{"backSeconds":-2,"aheadSecnds":3},"gateFrames":"x"}})");
  config::Errors errors;
  config::Reader root(&j, "", errors.sink());
  auto t = root.child("tracker");
  auto o = t.child("odtw");
  double back = 1, ahead = 5;
  int gate = 3;
  o.number("backSeconds", back, 0, 30);
  o.number("aheadSeconds", ahead, 0, 60, true);
  o.finish();
  t.integer("gateFrames", gate, 1, 100);
  t.finish();
  root.finish();
  ASSERT_EQ(errors.list().size(), 3u);
  EXPECT_EQ(errors.list()[0], "tracker.odtw.backSeconds = -2: must be in [0, 30]");
  EXPECT_EQ(errors.list()[1], "tracker.odtw.aheadSecnds: unknown key");
  EXPECT_EQ(errors.list()[2], "tracker.gateFrames: expected an integer, got string");
  EXPECT_EQ(back, 1);  // defaults kept on error
  EXPECT_THROW(errors.throwIfErrors("cfg.json"), Error);
}

TEST(Config, InvalidJsonNamesTheFile) {
  const auto p = tmpDir() / "bad.json";
  std::ofstream(p) << "{\"tracker\": ";
  try {
    config::loadJsonFile(p);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
}

TEST(TempoCurve, AccelerandoHasTheClosedFormDuration) {
  const auto c = TempoCurve::parse("beat,bpm\n0,80\n64,160\n", "test");
  midi::TempoMap tm(480, {});
  // 60/k * ln(160/80) with k = 80/64 bpm per beat.
  EXPECT_NEAR(c.secondsAtBeat(64, tm), 60.0 * 64 / 80 * std::log(2.0), 1e-9);
  EXPECT_NEAR(c.secondsAtBeat(74, tm), 60.0 * 64 / 80 * std::log(2.0) + 10 * 60.0 / 160, 1e-9);
  EXPECT_NEAR(c.secondsAtBeat(8, tm), 60.0 / 1.25 * std::log((80 + 1.25 * 8) / 80), 1e-9);
}

TEST(TempoCurve, RatioScalesTheMidiTempo) {
  const auto c = TempoCurve::parse("# half speed\nbeat,ratio\n0,0.5\n", "test");
  midi::TempoMap tm(480, {{0, 0, 500000}});  // 120 bpm
  EXPECT_NEAR(c.secondsAtBeat(4, tm), 4.0, 1e-9);
  const auto table = c.table(tm, 8, 0.5);
  EXPECT_NEAR(table.back().performanceSeconds, 8.0, 1e-6);
  EXPECT_NEAR(table.back().referenceSeconds, 4.0, 1e-6);
}

TEST(TempoCurve, BadFilesAreRejected) {
  EXPECT_THROW(TempoCurve::parse("beat,speed\n0,1\n", "t"), Error);
  EXPECT_THROW(TempoCurve::parse("beat,bpm\n0,-5\n", "t"), Error);
  EXPECT_THROW(TempoCurve::parse("beat,bpm\n0;100\n", "t"), Error);
  EXPECT_THROW(TempoCurve::parse("beat,bpm\n", "t"), Error);
}

TEST(MonotoneMap, EvaluatesInvertsAndExtends) {
  MonotoneMap m({{0, 0}, {1, 2}, {2, 2}, {3, 5}});
  EXPECT_DOUBLE_EQ(m(0.5), 1.0);
  EXPECT_DOUBLE_EQ(m(1.5), 2.0);
  EXPECT_DOUBLE_EQ(m(4), 8.0);
  EXPECT_DOUBLE_EQ(m.inverse(1.0), 0.5);
  EXPECT_DOUBLE_EQ(m.inverse(3.5), 2.5);
}

TEST(Lockfree, SpscRingPassesEverythingInOrderAcrossThreads) {
  SpscRing<int> ring(1000);
  constexpr int kCount = 200000;
  std::thread producer([&] {
    int i = 0;
    while (i < kCount)
      if (ring.push(i)) ++i;
  });
  int expected = 0;
  int buf[64];
  while (expected < kCount) {
    const auto n = ring.pop(buf, 64);
    for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(buf[k], expected++);
  }
  producer.join();
  EXPECT_EQ(ring.available(), 0u);
}

TEST(Lockfree, TripleBufferReaderSeesLatestAndNeverTorn) {
  struct Pair {
    long a, b;
  };
  TripleBuffer<Pair> tb;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (long i = 1; i <= 300000; ++i) tb.write({i, -i});
    done = true;
  });
  Pair p{0, 0};
  long last = 0;
  while (!done || tb.read(p)) {
    if (tb.read(p)) {
      ASSERT_EQ(p.a, -p.b);
      ASSERT_GE(p.a, last);
      last = p.a;
    }
  }
  writer.join();
  tb.read(p);
  EXPECT_EQ(p.a, 300000);
}

namespace {
// The message of the duet::Error `f` throws ("" when it throws none).
template <class F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Csv, ReadsHeaderAndRowsSkippingBlankLinesAndCarriageReturns) {
  const auto t = csv::Table::parse("live_s,ref_s,key\r\n0.5,1.25,60\r\n\r\n2,3e-1,61\n", "notes.csv");
  EXPECT_EQ(t.header(), (std::vector<std::string>{"live_s", "ref_s", "key"}));
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.column("ref_s"), 1u);
  EXPECT_DOUBLE_EQ(t.number(0, 1), 1.25);
  EXPECT_DOUBLE_EQ(t.number(1, 1), 0.3);
  EXPECT_EQ(t.integer(1, 2), 61);
  EXPECT_EQ(t.where(1), "notes.csv:4");  // the blank line counts
  EXPECT_EQ(csv::split("a,,b"), (std::vector<std::string>{"a", "", "b"}));
}

TEST(Csv, ErrorsNameTheFileTheLineAndTheColumn) {
  EXPECT_EQ(errorOf([] { csv::Table::parse("", "e.csv"); }), "e.csv: empty file (no header row)");
  EXPECT_EQ(errorOf([] { csv::Table::parse("a,b\n1,2\n3\n", "f.csv"); }), "f.csv:3: 1 columns, the header has 2");
  EXPECT_EQ(errorOf([] { csv::Table::parse("a,b\n1,2,3\n", "f.csv"); }), "f.csv:2: 3 columns, the header has 2");
  const auto t = csv::Table::parse("a,b\n1,x\n1,nan\n1,1e999\n1,\n1,7.5\n", "g.csv");
  EXPECT_EQ(errorOf([&] { t.column("c", "make it with duet-tracker --trace"); }),
            "g.csv: no column 'c' (make it with duet-tracker --trace)");
  EXPECT_EQ(errorOf([&] { t.number(0, 1); }), "g.csv:2: column 'b': 'x' is not a finite number");
  EXPECT_NE(errorOf([&] { t.number(1, 1); }), "");  // NaN
  EXPECT_NE(errorOf([&] { t.number(2, 1); }), "");  // overflows to infinity
  EXPECT_NE(errorOf([&] { t.number(3, 1); }), "");  // empty cell
  EXPECT_EQ(errorOf([&] { t.integer(4, 1); }), "g.csv:6: column 'b': '7.5' is not an integer");
  EXPECT_EQ(errorOf([] { csv::Table::read("/nonexistent/trace.csv", "trace"); }), "/nonexistent/trace.csv: cannot open the trace");
}

TEST(Manifest, TrackNumbersMustBeIntegersInRange) {
  // A manifest as prepare writes it, then with bad track numbers (found by the manifest fuzzer:
  // a number too large for an int used to be cast with undefined behaviour).
  bundle::Manifest m;
  m.midi = "reference.mid";
  m.referencePiano = "reference_piano.wav";
  m.rehearsal = "rehearsal.wav";
  m.features = "rehearsal.features";
  m.alignment = "alignment.csv";
  m.roles.pianoTracks = {2, 3};
  m.roles.violinTrack = 1;
  const auto good = bundle::toJson(m);
  EXPECT_EQ(bundle::manifestFromJson(good, "m.json").roles.pianoTracks, (std::vector<int>{2, 3}));
  auto withPiano = [&](const nlohmann::json& tracks) {
    auto j = good;
    j["roles"]["piano_tracks"] = tracks;
    return errorOf([&] { bundle::manifestFromJson(j, "m.json"); });
  };
  EXPECT_EQ(withPiano(nlohmann::json::array({5.5e300, 3})), "m.json: roles.piano_tracks must be an integer track number, not 5.5e+300");
  EXPECT_EQ(withPiano(nlohmann::json::array({2.5})), "m.json: roles.piano_tracks must be an integer track number, not 2.5");
  EXPECT_EQ(withPiano(nlohmann::json::array({70000})), "m.json: roles.piano_tracks 70000 is not a track number (0-65535)");
  EXPECT_EQ(withPiano(nlohmann::json::array({-1})), "m.json: roles.piano_tracks -1 is not a track number (0-65535)");
  EXPECT_EQ(withPiano(nlohmann::json::array({18446744073709551615ull})),
            "m.json: roles.piano_tracks 18446744073709551615 is not a track number (0-65535)");
  EXPECT_EQ(withPiano(3), "m.json: roles.piano_tracks must be an array of track numbers");
  auto j = good;
  j["roles"]["violin_track"] = -1;  // a tracking-only bundle
  EXPECT_EQ(bundle::manifestFromJson(j, "m.json").roles.violinTrack, -1);
  j["roles"]["violin_track"] = -2;
  EXPECT_NE(errorOf([&] { bundle::manifestFromJson(j, "m.json"); }), "");
}

TEST(Dot, QuantisedCostsAreExactOnEveryPathAndCloseToTheFloatCosts) {
  // The tracker's local costs from Q15 rows: the dispatched path (AVX2 or SSE2 here) must equal
  // the plain loop to the bit, at any dimension, and stay within quantisation error of 1 - dot.
  std::mt19937 rng(11);
  std::normal_distribution<float> g(0.f, 1.f);
  for (const int dims : {1, 13, 16, 17, 248, 300}) {
    const int stride = duet::quantStride(dims);
    ASSERT_EQ(stride % 16, 0);
    ASSERT_GE(stride, dims);
    const std::size_t rows = 64;
    std::vector<float> f((rows + 1) * static_cast<std::size_t>(dims));
    for (std::size_t r = 0; r <= rows; ++r) {
      double s = 0;
      float* v = &f[r * dims];
      // Some rows sparse (one strong component), most dense; all unit length.
      for (int i = 0; i < dims; ++i) v[i] = (r % 7 == 0 && i != int(r) % dims) ? 0.f : g(rng);
      for (int i = 0; i < dims; ++i) s += double(v[i]) * v[i];
      for (int i = 0; i < dims; ++i) v[i] = static_cast<float>(v[i] / std::sqrt(s));
    }
    std::vector<std::int16_t> q((rows + 1) * static_cast<std::size_t>(stride), 7);
    for (std::size_t r = 0; r <= rows; ++r) duet::quantize(&f[r * dims], dims, &q[r * stride]);
    for (std::size_t r = 0; r <= rows; ++r)
      for (int i = dims; i < stride; ++i) ASSERT_EQ(q[r * stride + i], 0) << "padding of row " << r;
    const std::int16_t* live = &q[rows * stride];
    std::vector<float> fast(rows, -1.f), plain(rows, -1.f);
    duet::quantCosts(live, q.data(), stride, 3, rows, fast.data());
    duet::quantCostsPlain(live, q.data(), stride, 3, rows, plain.data());
    for (std::size_t j = 0; j < rows; ++j) {
      EXPECT_EQ(fast[j], plain[j]) << "dims " << dims << " row " << j;
      if (j < 3) {
        EXPECT_EQ(fast[j], -1.f) << "written outside [lo, hi)";
        continue;
      }
      double d = 0;
      for (int i = 0; i < dims; ++i) d += double(f[rows * dims + i]) * f[j * dims + i];
      EXPECT_NEAR(fast[j], std::clamp(1.0 - d, 0.0, 1.0), 2e-4) << "dims " << dims << " row " << j;
    }
    // Two references in one pass (the tracker's rehearsal with and without the violin): rows b
    // are the rows a read backwards; the fused path equals the plain one to the bit and the
    // minimum of the single-reference costs (the second plus the penalty).
    std::vector<std::int16_t> back(rows * static_cast<std::size_t>(stride));
    for (std::size_t r = 0; r < rows; ++r)
      std::copy_n(&q[(rows - 1 - r) * stride], stride, &back[r * stride]);
    std::vector<float> fused(rows, -1.f), fusedPlain(rows, -1.f), second(rows, -1.f);
    duet::quantCostsMin(live, q.data(), back.data(), stride, 3, rows, 0.03f, fused.data());
    duet::quantCostsMinPlain(live, q.data(), back.data(), stride, 3, rows, 0.03f, fusedPlain.data());
    duet::quantCostsPlain(live, back.data(), stride, 3, rows, second.data());
    for (std::size_t j = 0; j < rows; ++j) {
      EXPECT_EQ(fused[j], fusedPlain[j]) << "dims " << dims << " row " << j;
      if (j < 3) {
        EXPECT_EQ(fused[j], -1.f) << "written outside [lo, hi)";
        continue;
      }
      EXPECT_EQ(fused[j], std::min(plain[j], second[j] + 0.03f)) << "dims " << dims << " row " << j;
    }
  }
  // The extremes: the same axis costs 0, the opposite one 1 (clamped), and components beyond
  // [-1, 1] (a vector not quite normalised) are clamped, not wrapped.
  const float a[3] = {1.f, 0.f, 0.f}, b[3] = {-1.f, 0.f, 0.f}, c[3] = {1.5f, -3.f, 0.f};
  std::int16_t qa[16], qb[16], qc[16];
  duet::quantize(a, 3, qa);
  duet::quantize(b, 3, qb);
  duet::quantize(c, 3, qc);
  EXPECT_EQ(qc[0], 32767);
  EXPECT_EQ(qc[1], -32767);
  float out[1];
  duet::quantCosts(qa, qa, 16, 0, 1, out);
  EXPECT_EQ(out[0], 0.f);
  duet::quantCosts(qa, qb, 16, 0, 1, out);
  EXPECT_EQ(out[0], 1.f);
}
