#include "animator/synth/synth.hpp"

#include <fluidsynth.h>

#include <algorithm>
#include <vector>

#include "common/error.hpp"

namespace animator::synth {

void fields(duet::config::Visitor& v, SynthConfig& c) {
  v.integer("sampleRate", c.sampleRate, 8000, 192000, "FluidSynth and file rate without `--device` (with a device, the device's rate)");
  v.number("gain", c.gain, {0, 10}, "FluidSynth master gain");
  v.boolean("reverb", c.reverb, "FluidSynth's reverb");
}
namespace fs = std::filesystem;

fs::path defaultSoundfont() {
  for (const char* p : {"/usr/share/sounds/sf2/FluidR3_GM.sf2", "/usr/share/sounds/sf2/TimGM6mb.sf2",
                        "/usr/share/sounds/sf3/MuseScore_General.sf3", "/usr/share/sounds/sf3/MuseScore_General_Lite.sf3",
                        "/usr/share/sounds/sf2/default-GM.sf2"})
    if (fs::exists(p)) return p;
  return {};
}

fs::path resolveSoundfont(const std::string& choice) {
  if (choice.empty()) {
    auto d = defaultSoundfont();
    if (d.empty())
      throw duet::Error("no General MIDI soundfont found; install fluid-soundfont-gm or pass --soundfont FILE");
    return d;
  }
  // Each name: its Debian package's file(s), the first installed one wins (musescore-general-
  // soundfont-small installs the Lite file, musescore-general-soundfont the full one).
  const std::pair<const char*, std::vector<const char*>> names[] = {
      {"fluid", {"/usr/share/sounds/sf2/FluidR3_GM.sf2"}},
      {"timgm", {"/usr/share/sounds/sf2/TimGM6mb.sf2"}},
      {"musescore", {"/usr/share/sounds/sf3/MuseScore_General.sf3", "/usr/share/sounds/sf3/MuseScore_General_Lite.sf3"}},
      {"csound", {"/usr/share/sounds/sf2/sf_GMbank.sf2"}}};
  for (const auto& [name, paths] : names)
    if (choice == name) {
      std::string tried;
      for (const char* path : paths) {
        if (fs::exists(path)) return path;
        tried += (tried.empty() ? "" : " or ") + std::string(path);
      }
      throw duet::Error(std::string("soundfont '") + name + "' is not installed (" + tried + ")");
    }
  if (!fs::exists(choice)) throw duet::Error(choice + ": soundfont not found");
  return choice;
}

namespace {
// FluidSynth logs through its own handler; route warnings to nowhere, errors to stderr once.
void quietLog(int, const char*, void*) {}
}  // namespace

Synth::Synth(const SynthConfig& cfg, const fs::path& soundfont) : m_cfg(cfg) {
  fluid_set_log_function(FLUID_WARN, quietLog, nullptr);
  fluid_set_log_function(FLUID_INFO, quietLog, nullptr);
  fluid_set_log_function(FLUID_DBG, quietLog, nullptr);
  fluid_set_log_function(FLUID_ERR, quietLog, nullptr);
  auto* settings = new_fluid_settings();
  if (!settings) throw duet::Error("FluidSynth: cannot create settings");
  fluid_settings_setnum(settings, "synth.sample-rate", cfg.sampleRate);
  fluid_settings_setnum(settings, "synth.gain", cfg.gain);
  fluid_settings_setint(settings, "synth.reverb.active", cfg.reverb ? 1 : 0);
  fluid_settings_setint(settings, "synth.chorus.active", cfg.chorus ? 1 : 0);
  fluid_settings_setint(settings, "synth.polyphony", cfg.polyphony);
  fluid_settings_setint(settings, "synth.threadsafe-api", 0);
  auto* synth = new_fluid_synth(settings);
  if (!synth) {
    delete_fluid_settings(settings);
    throw duet::Error("FluidSynth: cannot create a synthesizer");
  }
  m_settings = settings;
  m_synth = synth;
  if (fluid_synth_sfload(synth, soundfont.c_str(), 1) == FLUID_FAILED) {
    delete_fluid_synth(synth);
    delete_fluid_settings(settings);
    throw duet::Error(soundfont.string() + ": FluidSynth cannot load this soundfont");
  }
  m_left.resize(4096);
  m_right.resize(4096);
}

Synth::~Synth() {
  if (m_synth) delete_fluid_synth(static_cast<fluid_synth_t*>(m_synth));
  if (m_settings) delete_fluid_settings(static_cast<fluid_settings_t*>(m_settings));
}

void Synth::send(const duet::midi::Event& e) noexcept {
  auto* s = static_cast<fluid_synth_t*>(m_synth);
  using K = duet::midi::EventKind;
  switch (e.kind) {
    case K::kNoteOn: fluid_synth_noteon(s, e.channel, e.a, e.b); break;
    case K::kNoteOff: fluid_synth_noteoff(s, e.channel, e.a); break;
    case K::kControlChange: fluid_synth_cc(s, e.channel, e.a, e.b); break;
    case K::kProgramChange: fluid_synth_program_change(s, e.channel, e.a); break;
    case K::kPitchBend: fluid_synth_pitch_bend(s, e.channel, e.value + 8192); break;
    case K::kChannelPressure: fluid_synth_channel_pressure(s, e.channel, e.a); break;
    case K::kPolyPressure: fluid_synth_key_pressure(s, e.channel, e.a, e.b); break;
    default: break;
  }
}

void Synth::allNotesOff() noexcept {
  auto* s = static_cast<fluid_synth_t*>(m_synth);
  for (int ch = 0; ch < 16; ++ch) {
    fluid_synth_cc(s, ch, 64, 0);  // pedal up first, or held notes keep sounding
    fluid_synth_all_notes_off(s, ch);
  }
}

void Synth::allSoundOff() noexcept {
  auto* s = static_cast<fluid_synth_t*>(m_synth);
  for (int ch = 0; ch < 16; ++ch) fluid_synth_all_sounds_off(s, ch);
}

void Synth::render(float* out, int frames) noexcept {
  auto* s = static_cast<fluid_synth_t*>(m_synth);
  while (frames > 0) {
    const int n = std::min<int>(frames, static_cast<int>(m_left.size()));
    fluid_synth_write_float(s, n, m_left.data(), 0, 1, m_right.data(), 0, 1);
    for (int i = 0; i < n; ++i) {
      out[2 * i] = m_left[i];
      out[2 * i + 1] = m_right[i];
    }
    out += 2 * n;
    frames -= n;
  }
}

int Synth::activeVoices() const noexcept {
  return fluid_synth_get_active_voice_count(static_cast<fluid_synth_t*>(m_synth));
}

}  // namespace animator::synth
