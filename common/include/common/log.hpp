#pragma once
#include <cstdio>
#include <string_view>

namespace duet::log {

// Thread-safe (one write per line); NOT realtime-safe: never call from an audio callback.
enum class Level { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };
void setLevel(Level level);
void setProgramName(std::string_view name);
void write(Level level, std::string_view message);
inline void info(std::string_view m) { write(Level::kInfo, m); }
inline void warn(std::string_view m) { write(Level::kWarn, m); }
inline void error(std::string_view m) { write(Level::kError, m); }
inline void debug(std::string_view m) { write(Level::kDebug, m); }

// The status line (common/app.hpp's StatusLine): on a terminal, `status` redraws one line in
// place and any log line first clears it; `plain` writes one whole line ("program: text").
void status(std::string_view line, std::FILE* out);
void endStatus(std::FILE* out);
void plain(std::string_view line, std::FILE* out);

}  // namespace duet::log
