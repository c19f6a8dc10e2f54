#include "animator/io/config.hpp"

namespace animator::io {

void fields(duet::config::Visitor& r, Config& c) {
  r.section("follower", [&](duet::config::Visitor& v) { animator::fields(v, c.follower); });
  r.section("player", [&](duet::config::Visitor& v) { fields(v, c.player); });
  r.section("synth", [&](duet::config::Visitor& s) {
    fields(s, c.synth);
    s.string("soundfont", c.soundfont, "a path, or `fluid`, `timgm`, `musescore`; \"\" = the first installed of Debian's GM "
            "soundfonts");
    s.number("tailSeconds", c.tailSeconds, {0, 30}, "after a stop, every note is released and the tails ring this long before the output closes");
  });
  r.section("output", [&](duet::config::Visitor& e) {
    fields(e, c.engine);
    e.number("pacedPeriodSeconds", c.pacedPeriodSeconds, {0.001, 0.1}, "without `--device`: the buffer a paced thread renders, heard one buffer later, as from a "
            "device");
  });
  r.section("gate", [&](duet::config::Visitor& v) { protocol::v1::fields(v, c.gate); });
  r.section("controls", [&](duet::config::Visitor& v) { animator::synth::fields(v, c.controls); });
  r.section("console", [&](duet::config::Visitor& v) { animator::console::fields(v, c.console); });
  r.section("stage", [&](duet::config::Visitor& v) { animator::render::fields(v, c.stage); });
  r.section("hands", [&](duet::config::Visitor& v) { animator::motion::fields(v, c.hands); });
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
