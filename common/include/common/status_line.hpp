#pragma once
// What a program says while it works, on stderr: a status line while it plays, progress while it
// renders. On a terminal one line is redrawn in place; otherwise (a log file, a pipe) plain
// lines, a few of them, so logs do not fill with carriage returns. Not for audio callbacks.
#include <chrono>
#include <cstdio>
#include <string>

namespace duet {

// One status line while a program plays. On a terminal: one line redrawn in place (at most 4
// times a second), cleared before any log line. Otherwise: one plain line every
// `plainPeriodS`. Disabled (--quiet): nothing. Not for audio callbacks.
class StatusLine {
 public:
  enum class Mode { kOff, kTerminal, kPlain };
  explicit StatusLine(bool enabled, double plainPeriodS = 5.0);
  // Mode decided by the caller (tests): kTerminal writes \r-lines, kPlain whole lines.
  StatusLine(Mode mode, double plainPeriodS, std::FILE* out);
  ~StatusLine();
  void update(const std::string& text);  // throttled as above
  void force(const std::string& text);   // now, whatever the throttle
  void finish();  // ends a terminal line (a newline) so what follows starts clean
  Mode mode() const { return m_mode; }

 private:
  Mode m_mode;
  double m_period;
  std::FILE* m_out;
  std::chrono::steady_clock::time_point m_last{};
  bool m_any = false;
};

// Progress of one long step ("render: synthesizing 40%"): on a terminal redrawn in place; else a
// plain line at 0, 25, 50, 75 and 100%.
class Progress {
 public:
  explicit Progress(std::string what, bool enabled = true);
  Progress(std::string what, StatusLine::Mode mode, std::FILE* out);
  void update(double fraction);  // 0..1; 1 ends the line
 private:
  std::string m_what;
  StatusLine m_line;
  int m_lastQuarter = -1;
};

}  // namespace duet
