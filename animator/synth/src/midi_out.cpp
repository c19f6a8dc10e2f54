#include "animator/synth/midi_out.hpp"

#include <cmath>

namespace animator::synth {

std::uint64_t MidiScheduler::due(double liveS, double liveNow, std::uint64_t frameNow, double rate) const noexcept {
  const double ahead = liveS - liveNow - m_latency;
  if (!(ahead > 0)) {
    if (ahead < -0.0005) ++m_late;
    return frameNow;
  }
  return frameNow + static_cast<std::uint64_t>(std::llround(std::min(ahead, 60.0) * rate));
}

int MidiScheduler::sounding() const noexcept {
  int n = 0;
  for (auto c : m_sounding) n += c;
  return n;
}

}  // namespace animator::synth
