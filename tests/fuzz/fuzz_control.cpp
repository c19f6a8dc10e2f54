// Fuzz target: what an operator's side may send: a cue (duet/1.2, the tracker's --control), a
// console command (the HTTP API's body) and an OSC control message (--osc-control).
// Properties: nothing throws; a cue is accepted only valid, re-encodes and decodes to itself; a
// command is accepted only with a known kind and values in range, a refusal always names why.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "animator/console/command.hpp"
#include "animator/console/osc_control.hpp"
#include "fuzz_check.hpp"
#include "protocol/v1/codec.hpp"

namespace {
const animator::console::Bars& bars() {
  static const duet::midi::File score = [] {
    duet::midi::File f;
    f.timeSignatures = {duet::midi::TimeSignature{}};  // 4/4 at 120 bpm: 30 bars in 60 s
    f.durationSeconds = 60;
    return f;
  }();
  static const animator::console::Bars b(score);
  return b;
}

void checkCommand(const animator::console::Parsed& p) {
  using animator::synth::ControlKind;
  FUZZ_CHECK(p.ok == p.error.empty());
  if (!p.ok) return;
  const auto& c = p.command.control;
  FUZZ_CHECK(c.kind < ControlKind::kCount && std::isfinite(c.value));
  if (c.kind == ControlKind::kJump) FUZZ_CHECK(p.command.bar >= 1 && p.command.bar <= bars().count() && c.value >= 0);
  if (c.kind == ControlKind::kVolume) FUZZ_CHECK(c.value >= 0 && c.value <= 2);
  if (c.kind == ControlKind::kLead) FUZZ_CHECK(std::abs(c.value) <= 0.5);
  FUZZ_CHECK(!p.command.describe().empty());
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace protocol::v1;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const CueResult r = decodeCue(text);
  FUZZ_CHECK(r.ok() == r.message.empty());
  if (r.ok()) {
    FUZZ_CHECK(validate(r.cue).empty());
    const std::string again = encode(r.cue);
    const CueResult back = decodeCue(again);
    FUZZ_CHECK(back.ok() && back.cue.seq == r.cue.seq && back.cue.bar == r.cue.bar);
    FUZZ_CHECK(encode(back.cue) == again);
  }
  checkCommand(animator::console::parseCommand(text, bars()));
  checkCommand(animator::console::OscControl::parse(data, size, bars()));
  return 0;
}
