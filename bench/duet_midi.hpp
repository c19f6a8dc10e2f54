#pragma once
// Building the benchmarks' own duets (a violin part over a piano part) event by event: the
// tracking benchmark's generated pieces and the embedding trainer's random textures.
#include <algorithm>
#include <cstdint>

#include "common/midi.hpp"

namespace duet::bench {

inline midi::Event event(std::uint32_t tick, midi::EventKind k, int channel, int a, int b) {
  midi::Event e;
  e.tick = tick;
  e.kind = k;
  e.channel = static_cast<std::uint8_t>(channel);
  e.a = static_cast<std::uint8_t>(a);
  e.b = static_cast<std::uint8_t>(b);
  return e;
}

// A duet's three tracks at a fixed tempo: conductor, violin (channel 0, program 40) and piano
// (channel 1, program 0); fill violin and piano, then finish().
struct DuetTracks {
  midi::Track conductor, violin, piano;
  explicit DuetTracks(double bpm) {
    midi::Event tempo;
    tempo.kind = midi::EventKind::kTempo;
    tempo.value = static_cast<std::int32_t>(60e6 / bpm);
    conductor.events.push_back(tempo);
    violin.name = "Violin";
    piano.name = "Piano";
    violin.events.push_back(event(0, midi::EventKind::kProgramChange, 0, 40, 0));
    piano.events.push_back(event(0, midi::EventKind::kProgramChange, 1, 0, 0));
  }
  // Sorted, finalised, and through the file format, as a user's file would be.
  midi::File finish() {
    for (auto* t : {&violin, &piano})
      std::stable_sort(t->events.begin(), t->events.end(), [](auto& a, auto& b) { return a.tick < b.tick; });
    midi::File f;
    f.ticksPerQuarter = 480;
    f.tracks = {conductor, violin, piano};
    midi::finalize(f);
    return midi::parse(midi::serialize(f));
  }
};

}  // namespace duet::bench
