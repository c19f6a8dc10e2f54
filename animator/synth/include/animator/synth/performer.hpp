#pragma once
// The violinist's sound for one output stream: follower -> score player -> FluidSynth, rendered
// block by block on the live timeline. Pure of threads and devices: the caller passes the live
// time at which each block will be heard (AudioEngine derives it from a device callback or a
// paced thread). renderBlock() is realtime-safe.
#include <cstdint>
#include <memory>

#include "animator/follower.hpp"
#include "animator/score_player.hpp"
#include "animator/synth/controls.hpp"
#include "animator/synth/synth.hpp"
#include "common/spsc_ring.hpp"

namespace animator::synth {

// A note as it sounded: when (live time, as heard), where in the score, which key.
struct SoundedNote {
  double liveS = 0;
  double refS = 0;
  std::uint8_t channel = 0, key = 0, velocity = 0;
};

// A violin MIDI event as it is sent to the synth, for an external one (duet-animator
// --midi-out): the live time its block is heard at and its bytes. size 0 is "release everything
// sounding" (a seek, a hold, a stop, a panic), which the MIDI side turns into note-offs.
struct MidiOutEvent {
  double liveS = 0;
  std::uint8_t size = 0;
  std::uint8_t data[3] = {0, 0, 0};
};

class Performer : public EventSink {
 public:
  Performer(const FollowerConfig& follow, const ScorePlayerConfig& play, std::vector<ScoreEvent> events,
            Synth& synth, const ControlsConfig& controls = {});
  void onPacket(const protocol::v1::Position& p) noexcept { m_follower.onPacket(p); }
  // Advances the score to where the follower puts live time `liveS`, then renders `frames`.
  void renderBlock(double liveS, float* interleavedStereo, int frames) noexcept;
  // Releases every note (end of the run, or a stop request).
  void stop() noexcept { m_player.stop(*this); }
  // An operator's control (controls.hpp); kLead is the engine's and is only counted here.
  // Realtime-safe.
  void apply(const Control& c) noexcept;
  const ControlState& controls() const { return m_controls; }
  // Every note-on is also pushed here (if set) with the live time of its block; a full ring
  // drops the entry and counts it.
  void setNoteLog(duet::SpscRing<SoundedNote>* ring) { m_notes = ring; }
  std::uint64_t notesDropped() const { return m_notesDropped; }
  // Every channel event, and every release of all notes, is also pushed here (if set); a full
  // ring drops it and counts it.
  void setMidiTap(duet::SpscRing<MidiOutEvent>* ring) { m_midi = ring; }
  std::uint64_t midiDropped() const { return m_midiDropped; }

  const ScorePlayer& player() const { return m_player; }
  const PositionFollower& follower() const { return m_follower; }

  void send(const duet::midi::Event& e) noexcept override;
  void allNotesOff() noexcept override;

 private:
  PositionFollower m_follower;
  ScorePlayer m_player;
  Synth& m_synth;
  void applyGain(float* stereo, int frames) noexcept;
  ControlsConfig m_controlsCfg;
  ControlState m_controls;
  bool m_holdReleased = false;  // hold: the notes were released
  bool m_seekOnPlay = false;    // resume: the next playing block seeks (nothing in a burst)
  double m_lastOut = -1;        // the followed position at the last block (a jump's crossing)
  double m_gain = 1;            // the applied output gain, ramped toward the target
  bool m_wasPlaying = false;
  double m_blockLive = 0;
  duet::SpscRing<SoundedNote>* m_notes = nullptr;
  std::uint64_t m_notesDropped = 0;
  duet::SpscRing<MidiOutEvent>* m_midi = nullptr;
  std::uint64_t m_midiDropped = 0;
};

}  // namespace animator::synth
