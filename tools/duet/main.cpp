// duet: the offline tool. Dispatches to its commands (tools/duet/cmd_*.cpp); each parses its own
// options with CLI11 (duet::app::parseTable): `duet COMMAND --help` lists them.
#include <iostream>
#include <string>

#include "commands.hpp"
#include "common/app.hpp"
#include "common/error.hpp"
#include "common/log.hpp"
#include "common/version.hpp"
#include "protocol/v1/messages.hpp"

namespace {
const char* kTopUsage =
    "duet: offline tool of the Duet system.\n\n"
    "Usage: duet COMMAND [options]   (duet COMMAND --help for its options)\n\n"
    "Commands:\n"
    "  render    render a MIDI file (all or some tracks) to audio with FluidSynth, optionally on a\n"
    "            tempo curve and in a simulated room, with the exact timing written alongside\n"
    "  prepare   make a piece bundle: roles, reference piano, rehearsal alignment, features\n"
    "  mix       mix audio files into one stereo WAV (sample 0 of each at time 0)\n"
    "  excerpt   cut a self-contained excerpt [start, end) in bars out of a MIDI file\n"
    "  inspect   list a MIDI file's tracks, programs, notes and the roles prepare would give\n"
    "  eval      eval trace: tracking error of a trace against a render's known truth\n"
    "            eval onsets: when the violin's notes sounded against the pianist's timing\n"
    "            eval motion: L1 and bowing-attack F1 of a pose sequence against another\n"
    "            eval tracking: the paper's latency assessment of a duet recording\n"
    "  play      play an audio file to an output device (the speakers, or a JACK port)\n"
    "  motion    the violinist's body motion (pose CSV) from the violin part, or from its sound\n"
    "  motion-data  training data for the audio-to-body model (random parts, sound, motion)\n"
    "  pose      the violinist's pose from a rehearsal video (2-D keypoints, optional 3-D lifting)\n"
    "  relay     a fault-injecting UDP relay (loss, bursts, gaps, delay, jitter, duplicates)\n"
    "  avatar    write the project's own avatar as glTF, or render one frame of an avatar playing\n\n"
    "Options: --help, --version\n";

int run(int argc, char** argv) {
  using namespace duet::commands;
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cout << kTopUsage;
    return argc < 2 ? 2 : 0;
  }
  const std::string cmd = argv[1];
  if (cmd == "--version") {
    std::cout << "duet " << duet::kVersion << " (protocol " << protocol::v1::kVersion << ")\n";
    return 0;
  }
  duet::log::setProgramName("duet " + cmd);
  if (cmd == "render") return cmdRender(argc, argv);
  if (cmd == "prepare") return cmdPrepare(argc, argv);
  if (cmd == "mix") return cmdMix(argc, argv);
  if (cmd == "excerpt") return cmdExcerpt(argc, argv);
  if (cmd == "inspect") return cmdInspect(argc, argv);
  if (cmd == "eval") return cmdEval(argc, argv);
  if (cmd == "play") return cmdPlay(argc, argv);
  if (cmd == "relay") return cmdRelay(argc, argv);
  if (cmd == "motion") return cmdMotion(argc, argv);
  if (cmd == "motion-data") return cmdMotionData(argc, argv);
  if (cmd == "pose") return cmdPose(argc, argv);
  if (cmd == "avatar") return cmdAvatar(argc, argv);
  throw duet::UsageError("unknown command '" + cmd + "' (see duet --help)");
}
}  // namespace

int main(int argc, char** argv) {
  return duet::app::runMain("duet", [&] { return run(argc, argv); });
}
