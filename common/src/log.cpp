#include "common/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>
#include <string>

namespace duet::log {
namespace {
std::atomic<int> g_level{static_cast<int>(Level::kInfo)};
std::mutex g_mutex;
std::string g_program = "duet";
std::FILE* g_statusOut = nullptr;  // a status line is drawn there (no newline yet)
}  // namespace

void setLevel(Level level) { g_level = static_cast<int>(level); }

void setProgramName(std::string_view name) {
  std::lock_guard lock(g_mutex);
  g_program = std::string(name);
}

void write(Level level, std::string_view message) {
  if (static_cast<int>(level) < g_level) return;
  static constexpr const char* kNames[] = {"debug", "info", "warning", "error"};
  std::lock_guard lock(g_mutex);
  if (g_statusOut) {
    std::fputs("\r\033[K", g_statusOut);  // the next status update redraws it
    g_statusOut = nullptr;
  }
  std::fprintf(stderr, "%s: %s: %.*s\n", g_program.c_str(), kNames[static_cast<int>(level)],
               static_cast<int>(message.size()), message.data());
}

void status(std::string_view line, std::FILE* out) {
  std::lock_guard lock(g_mutex);
  std::fprintf(out, "\r\033[K%s: %.*s", g_program.c_str(), static_cast<int>(line.size()), line.data());
  std::fflush(out);
  g_statusOut = out;
}

void endStatus(std::FILE* out) {
  std::lock_guard lock(g_mutex);
  if (g_statusOut == out) {
    std::fputs("\n", out);
    g_statusOut = nullptr;
  }
}

void plain(std::string_view line, std::FILE* out) {
  std::lock_guard lock(g_mutex);
  std::fprintf(out, "%s: %.*s\n", g_program.c_str(), static_cast<int>(line.size()), line.data());
  std::fflush(out);
}

}  // namespace duet::log
