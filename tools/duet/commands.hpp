#pragma once
// The `duet` tool's commands (tools/duet/cmd_*.cpp), each parsing its own options
// (duet::app::parseTable) from argv[first..].
#include <string>
#include <vector>

#include "common/midi.hpp"

namespace duet::commands {

int cmdRender(int argc, char** argv);
int cmdPrepare(int argc, char** argv);
int cmdMix(int argc, char** argv);
int cmdExcerpt(int argc, char** argv);
int cmdInspect(int argc, char** argv);
int cmdMotion(int argc, char** argv);
int cmdMotionData(int argc, char** argv);
int cmdPose(int argc, char** argv);
int cmdAvatar(int argc, char** argv);
int cmdEval(int argc, char** argv);
int cmdRelay(int argc, char** argv);
int cmdPlay(int argc, char** argv);

// --tracks: "all" (empty), "piano", "violin", or a list like "2,3".
std::vector<int> tracksFor(const std::string& choice, const duet::midi::File& f);

}  // namespace duet::commands
