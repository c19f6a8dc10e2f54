#include "midi_builder.hpp"

namespace duet::test {

std::vector<std::uint8_t> smallDuet(int bars, int bpm) {
  const int tpq = 480;
  TrackBuilder conductor;
  conductor.name("duet test").tempo(0, static_cast<std::uint32_t>(60000000 / bpm)).timeSig(0, 4, 2).end(0);
  TrackBuilder violin;
  violin.name("Violin").program(0, 0, 40);
  TrackBuilder piano;
  piano.name("Piano").program(0, 1, 0);
  // A simple progression so every bar sounds different: C F G Am Dm E ...
  const int roots[] = {48, 53, 55, 57, 50, 52, 45, 47};
  const int melody[] = {72, 74, 76, 77, 79, 77, 76, 74, 72, 71, 69, 71, 72, 76, 79, 84};
  int m = 0;
  for (int bar = 0; bar < bars; ++bar) {
    const int r = roots[bar % 8];
    for (int beat = 0; beat < 4; ++beat) {
      const int p = beat % 2 == 0 ? r : r + 12;
      piano.on(0, 1, p, 90).on(0, 1, p + 4, 80).on(0, 1, p + 7, 80);
      piano.off(tpq - 20, 1, p).off(0, 1, p + 4).off(0, 1, p + 7);
      piano.delta(20).raw({0xB0 | 1, 1, 0});  // a harmless controller to keep deltas exact
    }
    for (int half = 0; half < 2; ++half) {
      const int p = melody[m++ % 16];
      violin.on(0, 0, p, 85).off(2 * tpq, 0, p);
    }
  }
  violin.end(0);
  piano.end(0);
  return buildSmf(1, tpq, {conductor, violin, piano});
}

}  // namespace duet::test
