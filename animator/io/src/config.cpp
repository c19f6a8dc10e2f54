#include "animator/io/config.hpp"

namespace animator::io {

void readConfig(duet::config::Reader& r, Config& c) {
  auto f = r.child("follower");
  animator::readConfig(f, c.follower);
  auto p = r.child("player");
  p.number("maxGapSeconds", c.player.maxGapSeconds, 0.01, 60);
  p.finish();
  auto s = r.child("synth");
  s.integer("sampleRate", c.synth.sampleRate, 8000, 192000);
  s.number("gain", c.synth.gain, 0, 10);
  s.boolean("reverb", c.synth.reverb);
  s.string("soundfont", c.soundfont);
  s.number("tailSeconds", c.tailSeconds, 0, 30);
  s.finish();
  auto e = r.child("output");
  e.number("subBlockSeconds", c.engine.subBlockSeconds, 0.0005, 0.005);
  e.number("extraLeadSeconds", c.engine.extraLeadSeconds, -1, 1);
  e.number("clockGain", c.engine.clockGain, 0, 1);
  e.number("clockResyncSeconds", c.engine.clockResyncSeconds, 0.001, 1);
  e.number("pacedPeriodSeconds", c.pacedPeriodSeconds, 0.001, 0.1);
  e.finish();
  auto g = r.child("gate");
  protocol::v1::readConfig(g, c.gate);
  if (c.gate.positionJumpSeconds >= c.follower.resyncSeconds)
    r.error("animator.gate.positionJumpSeconds = " + std::to_string(c.gate.positionJumpSeconds) +
            ": must be below animator.follower.resyncSeconds (" + std::to_string(c.follower.resyncSeconds) +
            "), or one packet the gate lets through can make the violin seek");
  r.finish();
}

nlohmann::json toJson(const Config& c) {
  return {{"animator",
           {{"follower",
             {{"correctionSeconds", c.follower.correctionSeconds},
              {"integralSeconds", c.follower.integralSeconds},
              {"maxBiasRatio", c.follower.maxBiasRatio},
              {"integralAfterSeconds", c.follower.integralAfterSeconds},
              {"resyncSeconds", c.follower.resyncSeconds},
              {"holdSeconds", c.follower.holdSeconds},
              {"maxRateRatio", c.follower.maxRateRatio},
              {"relockAfterSeconds", c.follower.relockAfterSeconds},
              {"relockToleranceSeconds", c.follower.relockToleranceSeconds}}},
            {"gate", protocol::v1::toJson(c.gate)},
            {"player", {{"maxGapSeconds", c.player.maxGapSeconds}}},
            {"synth",
             {{"sampleRate", c.synth.sampleRate},
              {"gain", c.synth.gain},
              {"reverb", c.synth.reverb},
              {"soundfont", c.soundfont},
              {"tailSeconds", c.tailSeconds}}},
            {"output",
             {{"subBlockSeconds", c.engine.subBlockSeconds},
              {"extraLeadSeconds", c.engine.extraLeadSeconds},
              {"clockGain", c.engine.clockGain},
              {"clockResyncSeconds", c.engine.clockResyncSeconds},
              {"pacedPeriodSeconds", c.pacedPeriodSeconds}}}}}};
}

}  // namespace animator::io
