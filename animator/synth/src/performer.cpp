#include "animator/synth/performer.hpp"

namespace animator::synth {

Performer::Performer(const FollowerConfig& follow, const ScorePlayerConfig& play,
                     std::vector<ScoreEvent> events, Synth& synth)
    : m_follower(follow), m_player(play, std::move(events)), m_synth(synth) {}

void Performer::send(const duet::midi::Event& e) noexcept {
  m_synth.send(e);
  if (m_notes && e.kind == duet::midi::EventKind::kNoteOn && e.b > 0) {
    const SoundedNote n{m_blockLive, e.seconds, static_cast<std::uint8_t>(e.channel),
                        static_cast<std::uint8_t>(e.a), static_cast<std::uint8_t>(e.b)};
    if (!m_notes->push(n)) ++m_notesDropped;
  }
}

void Performer::renderBlock(double liveS, float* out, int frames) noexcept {
  m_blockLive = liveS;
  const auto o = m_follower.at(liveS);
  if (o.playing) {
    if (o.jumped) m_player.seek(o.refS, *this);
    else m_player.advance(o.refS, *this);
  } else if (m_wasPlaying) {
    m_player.stop(*this);  // waiting or held too long: release, do not hang
  }
  m_wasPlaying = o.playing;
  m_synth.render(out, frames);
}

}  // namespace animator::synth
