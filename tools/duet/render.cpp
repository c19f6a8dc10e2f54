#include "duet/render.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "animator/synth/synth.hpp"
#include "common/error.hpp"

namespace duet::tools {

RenderResult renderMidi(const midi::File& file, const RenderOptions& opt,
                        const std::function<void(double)>& progress) {
  std::vector<int> tracks = opt.tracks;
  if (tracks.empty())
    for (int i = 0; i < static_cast<int>(file.tracks.size()); ++i) tracks.push_back(i);
  for (int t : tracks)
    if (t < 0 || t >= static_cast<int>(file.tracks.size()))
      throw Error("render: track " + std::to_string(t) + " does not exist (the file has " +
                  std::to_string(file.tracks.size()) + " tracks)");
  struct Item {
    double seconds;
    const midi::Event* event;
  };
  const auto timing = performanceTiming(file, opt);
  const double endBeat = timing.endBeat;
  const MonotoneMap& perfAt = timing.beatToPerformance;
  std::vector<Item> items;
  for (int t : tracks)
    for (const auto& e : file.tracks[static_cast<std::size_t>(t)].events)
      if (e.kind <= midi::EventKind::kPitchBend) items.push_back({perfAt(e.beats), &e});
  std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    if (a.seconds != b.seconds) return a.seconds < b.seconds;
    return a.event->kind == midi::EventKind::kNoteOff && b.event->kind != midi::EventKind::kNoteOff;
  });
  const double end = (items.empty() ? opt.leadInSeconds : items.back().seconds) + opt.tailSeconds;

  animator::synth::SynthConfig sc;
  sc.sampleRate = opt.sampleRate;
  sc.gain = opt.gain;
  sc.reverb = opt.reverb;
  sc.polyphony = 256;
  animator::synth::Synth synth(sc, opt.soundfont);
  RenderResult r;
  r.endBeat = endBeat;
  r.audio.sampleRate = opt.sampleRate;
  r.audio.channels = 2;
  const std::size_t total = static_cast<std::size_t>(std::ceil(end * opt.sampleRate));
  r.audio.samples.assign(total * 2, 0.0f);
  std::size_t pos = 0;
  std::size_t next = 0;
  double lastReport = -1;
  while (pos < total) {
    // Render up to the next event (sample-accurate).
    std::size_t until = total;
    if (next < items.size())
      until = std::min(total, static_cast<std::size_t>(std::llround(items[next].seconds * opt.sampleRate)));
    if (until > pos) {
      synth.render(&r.audio.samples[pos * 2], static_cast<int>(until - pos));
      pos = until;
    }
    while (next < items.size() &&
           static_cast<std::size_t>(std::llround(items[next].seconds * opt.sampleRate)) <= pos)
      synth.send(*items[next++].event);
    if (next >= items.size() && pos < total) {
      synth.render(&r.audio.samples[pos * 2], static_cast<int>(total - pos));
      pos = total;
    }
    const double frac = double(pos) / total;
    if (progress && frac - lastReport >= 0.1) {
      progress(frac);
      lastReport = frac;
    }
  }
  r.liveToReference = timing.performanceToReference;
  return r;
}

PerformanceTiming performanceTiming(const midi::File& file, const RenderOptions& opt) {
  PerformanceTiming t;
  for (const auto& tr : file.tracks)
    for (const auto& e : tr.events) t.endBeat = std::max(t.endBeat, e.beats);
  // Beat -> performance seconds, tabulated every 1/32 beat and interpolated.
  const auto table = opt.curve.table(file.tempo, t.endBeat + 1, 1.0 / 32);
  std::vector<std::pair<double, double>> beatToPerf, perfToRef;
  for (const auto& s : table) {
    const double perf = opt.beatToSeconds.empty() ? s.performanceSeconds : opt.beatToSeconds(s.beat);
    beatToPerf.emplace_back(s.beat, perf + opt.leadInSeconds);
    perfToRef.emplace_back(perf + opt.leadInSeconds, s.referenceSeconds);
  }
  if (opt.leadInSeconds > 0) perfToRef.insert(perfToRef.begin(), {0.0, 0.0});
  t.beatToPerformance = MonotoneMap(beatToPerf);
  t.performanceToReference = MonotoneMap(perfToRef);
  return t;
}

midi::File performedMidi(const midi::File& file, const RenderOptions& opt) {
  const auto timing = performanceTiming(file, opt);
  std::vector<int> tracks = opt.tracks;
  if (tracks.empty())
    for (int i = 0; i < static_cast<int>(file.tracks.size()); ++i) tracks.push_back(i);
  // 120 bpm at 960 ticks a quarter: a tick is 1/1920 s, the performance's times to half a ms.
  midi::File out;
  out.ticksPerQuarter = 960;
  midi::Track conductor;
  midi::Event tempo;
  tempo.kind = midi::EventKind::kTempo;
  tempo.value = 500000;
  conductor.events.push_back(tempo);
  out.tracks.push_back(conductor);
  for (int ti : tracks) {
    const auto& src = file.tracks.at(static_cast<std::size_t>(ti));
    midi::Track t;
    t.name = src.name;
    for (const auto& e : src.events) {
      if (e.kind > midi::EventKind::kPitchBend) continue;
      midi::Event c = e;
      c.tick = static_cast<std::uint32_t>(std::llround(timing.beatToPerformance(e.beats) * 1920.0));
      t.events.push_back(c);
    }
    std::stable_sort(t.events.begin(), t.events.end(), [](const midi::Event& a, const midi::Event& b) { return a.tick < b.tick; });
    out.tracks.push_back(std::move(t));
  }
  midi::finalize(out);
  return out;
}

void writeTruth(const std::filesystem::path& path, const midi::File& file, const RenderResult& r) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error(path.string() + ": cannot write truth file");
  std::fputs("live_s,reference_s,reference_beats\n", f);
  const auto& xs = r.liveToReference.xs();
  const auto& ys = r.liveToReference.ys();
  for (std::size_t i = 0; i < xs.size(); ++i)
    std::fprintf(f, "%.5f,%.5f,%.5f\n", xs[i], ys[i], file.tempo.secondsToBeats(ys[i]));
  std::fclose(f);
}

}  // namespace duet::tools
