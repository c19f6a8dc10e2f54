#include "animator/synth/performer.hpp"

#include <algorithm>
#include <cmath>

namespace animator::synth {

std::string_view toString(ControlKind k) {
  switch (k) {
    case ControlKind::kHold: return "hold";
    case ControlKind::kResume: return "resume";
    case ControlKind::kJump: return "jump";
    case ControlKind::kMute: return "mute";
    case ControlKind::kUnmute: return "unmute";
    case ControlKind::kVolume: return "volume";
    case ControlKind::kLead: return "lead";
    case ControlKind::kPanic: return "panic";
    case ControlKind::kCount: break;
  }
  return "?";
}

void fields(duet::config::Visitor& v, ControlsConfig& c) {
  v.number("arriveSeconds", c.arriveSeconds, {0, 5}, "after a jump the violin waits at the place; it plays again once the followed position is "
          "this close before it (or has passed it)");
  v.number("windowSeconds", c.windowSeconds, {0, 30}, "a followed position that lands up to this far beyond the jump's place also ends the wait "
          "(a tracker cued there, or a pianist who started a little later in the bar)");
  v.number("rampSeconds", c.rampSeconds, {0.001, 1}, "mute, unmute and volume changes are ramped over this long (no click)");
  v.number("maxLeadNudgeSeconds", c.maxLeadNudgeSeconds, {0, 2}, "the operator's lead nudges add up to at most this, either way");
}

Performer::Performer(const FollowerConfig& follow, const ScorePlayerConfig& play,
                     std::vector<ScoreEvent> events, Synth& synth, const ControlsConfig& controls)
    : m_follower(follow), m_player(play, std::move(events)), m_synth(synth), m_controlsCfg(controls) {}

void Performer::send(const duet::midi::Event& e) noexcept {
  m_synth.send(e);
  if (m_midi) {
    MidiOutEvent m;
    m.liveS = m_blockLive;
    m.size = static_cast<std::uint8_t>(duet::midi::channelBytes(e, m.data));
    if (m.size > 0 && !m_midi->push(m)) ++m_midiDropped;
  }
  if (m_notes && e.kind == duet::midi::EventKind::kNoteOn && e.b > 0) {
    const SoundedNote n{m_blockLive, e.seconds, static_cast<std::uint8_t>(e.channel),
                        static_cast<std::uint8_t>(e.a), static_cast<std::uint8_t>(e.b)};
    if (!m_notes->push(n)) ++m_notesDropped;
  }
}

void Performer::allNotesOff() noexcept {
  m_synth.allNotesOff();
  if (m_midi) {
    MidiOutEvent m;
    m.liveS = m_blockLive;
    if (!m_midi->push(m)) ++m_midiDropped;
  }
}

void Performer::apply(const Control& c) noexcept {
  auto& s = m_controls;
  ++s.applied[static_cast<std::size_t>(c.kind)];
  switch (c.kind) {
    case ControlKind::kHold:
      s.held = true;
      break;
    case ControlKind::kResume:
      if (s.held || s.waiting) m_seekOnPlay = true;
      s.held = false;
      s.waiting = false;
      m_holdReleased = false;
      break;
    case ControlKind::kJump:
      // A jump replaces a hold: the violin waits there for the pianist.
      s.held = false;
      m_holdReleased = false;
      s.waiting = true;
      s.jumpRefS = std::max(0.0, c.value);
      m_player.seek(s.jumpRefS, *this);  // there, silent, until the pianist arrives
      break;
    case ControlKind::kMute: s.muted = true; break;
    case ControlKind::kUnmute: s.muted = false; break;
    case ControlKind::kVolume: s.volume = std::clamp(c.value, 0.0, 2.0); break;
    case ControlKind::kLead:
      s.leadNudgeS = std::clamp(s.leadNudgeS + c.value, -m_controlsCfg.maxLeadNudgeSeconds, m_controlsCfg.maxLeadNudgeSeconds);
      break;
    case ControlKind::kPanic:
      m_player.stop(*this);
      m_synth.allSoundOff();
      break;
    case ControlKind::kCount: break;
  }
}

void Performer::applyGain(float* out, int frames) noexcept {
  const double target = m_controls.muted ? 0.0 : m_controls.volume;
  if (m_gain == target && target == 1.0) return;
  const double step = 1.0 / std::max(1.0, m_controlsCfg.rampSeconds * m_synth.sampleRate());
  for (int i = 0; i < frames; ++i) {
    if (m_gain < target) m_gain = std::min(target, m_gain + step);
    else if (m_gain > target) m_gain = std::max(target, m_gain - step);
    out[2 * i] *= static_cast<float>(m_gain);
    out[2 * i + 1] *= static_cast<float>(m_gain);
  }
}

void Performer::renderBlock(double liveS, float* out, int frames) noexcept {
  m_blockLive = liveS;
  const auto o = m_follower.at(liveS);
  auto& s = m_controls;
  if (s.held) {
    if (!m_holdReleased) m_player.stop(*this);
    m_holdReleased = true;
  } else if (s.waiting) {
    // The violin waits at the jump's place for the followed position to arrive there.
    const double place = s.jumpRefS;
    const bool crossed = m_lastOut >= 0 && m_lastOut < place && o.refS >= place;
    const bool arrived = o.refS >= place - m_controlsCfg.arriveSeconds && o.refS <= place + m_controlsCfg.windowSeconds;
    if (o.playing && (arrived || crossed)) {
      s.waiting = false;
      // Up to the player's gap from the place: play what lies between; further: go there.
      if (o.refS > place) m_player.advance(o.refS, *this);
      m_wasPlaying = true;
    }
  } else if (o.playing) {
    if (o.jumped || m_seekOnPlay) m_player.seek(o.refS, *this);
    else m_player.advance(o.refS, *this);
    m_seekOnPlay = false;
  } else if (m_wasPlaying) {
    m_player.stop(*this);  // waiting or held too long: release, do not hang
  }
  if (!s.held && !s.waiting) m_wasPlaying = o.playing;
  m_lastOut = o.playing ? o.refS : m_lastOut;
  m_synth.render(out, frames);
  applyGain(out, frames);
}

}  // namespace animator::synth
