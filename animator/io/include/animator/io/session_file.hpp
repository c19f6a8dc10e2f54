#pragma once
// Session files: one JSON file names everything of a performance, for both programs
// (`duet-tracker --session concert.json`, `duet-animator --session concert.json`):
//
//   {"session": 1,
//    "bundle": "bundle",  "key": "duet.key",                 <- shared by both programs
//    "tracker": {"input": ..., "send": ["127.0.0.1:9870"], ...},
//    "animator": {"listen": "127.0.0.1:9870", "audioOut": "violin.wav", "window": true, ...}}
//
// Relative paths are relative to the session file's folder. A program reads the shared keys and
// its own section (the other's is the other program's to check); an unknown key, a wrong type or
// a value out of range is an error naming its dotted path ("animator.vmcFps = 500: must be in
// [1, 240]"). A program's "config" is a config file's path or the config itself, inline
// (`{"animator": {...}}`, as configs/animator.json). Command-line flags override the file.
// The keys are listed in configs/README.md ("Session files").
#include <filesystem>
#include <nlohmann/json.hpp>

#include "animator/io/session.hpp"

namespace animator::io {

// The animator's options from a session file, on top of `o` (what the file does not name stays).
// Throws duet::Error listing every problem.
void readSessionFile(const std::filesystem::path& file, SessionOptions& o);
// The session as a file would hold it (the config inline, every key), for --dump-session.
nlohmann::json sessionJson(const SessionOptions& o);

}  // namespace animator::io
