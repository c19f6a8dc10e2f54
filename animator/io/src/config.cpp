#include "animator/io/config.hpp"

namespace animator::io {

void fields(duet::config::Visitor& r, Config& c) {
  r.section("follower", [&](duet::config::Visitor& v) { animator::fields(v, c.follower); });
  r.section("player", [&](duet::config::Visitor& p) {
    p.number("maxGapSeconds", c.player.maxGapSeconds, {0.01, 60}, "a forward move larger than this is a seek, not playback (skipped notes are not played)");
  });
  r.section("synth", [&](duet::config::Visitor& s) {
    s.integer("sampleRate", c.synth.sampleRate, 8000, 192000, "FluidSynth and file rate without `--device` (with a device, the device's rate)");
    s.number("gain", c.synth.gain, {0, 10}, "FluidSynth master gain");
    s.boolean("reverb", c.synth.reverb, "FluidSynth's reverb");
    s.string("soundfont", c.soundfont, "a path, or `fluid`, `timgm`, `musescore`; \"\" = the first installed of Debian's GM "
            "soundfonts");
    s.number("tailSeconds", c.tailSeconds, {0, 30}, "after a stop, every note is released and the tails ring this long before the output closes");
  });
  r.section("output", [&](duet::config::Visitor& e) {
    e.number("subBlockSeconds", c.engine.subBlockSeconds, {0.0005, 0.005}, "a device buffer is rendered in sub-blocks this long: the timing resolution of violin "
            "events");
    e.number("extraLeadSeconds", c.engine.extraLeadSeconds, {-1, 1}, "added to the measured lead (output latency + the tracker's reported latency); e.g. a "
            "known one-way network delay between two laptops, or the distance from the speakers");
    e.number("clockGain", c.engine.clockGain, {0, 1}, "how fast the output's live clock follows the measured time per buffer (the sample count "
            "carries it in between)");
    e.number("clockResyncSeconds", c.engine.clockResyncSeconds, {0.001, 1}, "a measured time further off than this re-bases the output clock (a stalled device, a new "
            "tracker session)");
    e.number("pacedPeriodSeconds", c.pacedPeriodSeconds, {0.001, 0.1}, "without `--device`: the buffer a paced thread renders, heard one buffer later, as from a "
            "device");
  });
  r.section("gate", [&](duet::config::Visitor& v) { protocol::v1::fields(v, c.gate); });
  r.check(c.gate.positionJumpSeconds < c.follower.resyncSeconds,
          "animator.gate.positionJumpSeconds = " + std::to_string(c.gate.positionJumpSeconds) +
          ": must be below animator.follower.resyncSeconds (" + std::to_string(c.follower.resyncSeconds) +
          "), or one packet the gate lets through can make the violin seek");
}

void readConfig(duet::config::Reader& r, Config& c) {
  fields(r, c);
  r.finish();
}

nlohmann::json toJson(const Config& c) { return {{"animator", duet::config::write(c)}}; }

}  // namespace animator::io
