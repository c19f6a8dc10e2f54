#pragma once
// The violinist's sound for one output stream: follower -> score player -> FluidSynth, rendered
// block by block on the live timeline. Pure of threads and devices: the caller passes the live
// time of each block (a paced thread for files, a device callback for PortAudio).
// renderBlock() is realtime-safe.
#include <memory>

#include "animator/follower.hpp"
#include "animator/score_player.hpp"
#include "animator/synth/synth.hpp"

namespace animator::synth {

class Performer : public EventSink {
 public:
  Performer(const FollowerConfig& follow, const ScorePlayerConfig& play, std::vector<ScoreEvent> events,
            Synth& synth);
  void onPacket(const protocol::v1::Position& p) noexcept { m_follower.onPacket(p); }
  // Advances the score to where the follower puts live time `liveS`, then renders `frames`.
  void renderBlock(double liveS, float* interleavedStereo, int frames) noexcept;
  // Releases every note (end of the run).
  void stop() noexcept { m_player.stop(*this); }

  const ScorePlayer& player() const { return m_player; }
  const PositionFollower& follower() const { return m_follower; }

  void send(const duet::midi::Event& e) noexcept override { m_synth.send(e); }
  void allNotesOff() noexcept override { m_synth.allNotesOff(); }

 private:
  PositionFollower m_follower;
  ScorePlayer m_player;
  Synth& m_synth;
  bool m_wasPlaying = false;
};

}  // namespace animator::synth
