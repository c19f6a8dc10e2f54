#pragma once
// What every Duet program shares around its own wiring: the command line (CLI11) with one
// policy, the main() error wrapper, and the status line.
//
// The command line: `-h`/`--help` everywhere (subcommands too), `--version`; an option given
// twice is an error unless it is declared repeatable (a vector option such as --send); values
// are range-checked where declared. Bad usage prints one message and exits 2; help exits 0.
#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <string>

namespace duet::app {

// An App with the project's policy (see above); `footer` goes under the option list.
void configure(CLI::App& app, const std::string& versionLine);
// Marks every option and flag of `app` and its subcommands that is not a vector non-repeatable.
void forbidRepeats(CLI::App& app);

// Validators that keep the help's value names clean (the range goes in the help text).
inline CLI::Validator inRange(double lo, double hi) { return CLI::Range(lo, hi).description(""); }
inline CLI::Validator existingFile() { return CLI::Validator(CLI::ExistingFile).description(""); }

// Runs `body`: duet::UsageError -> its message, exit 2; Exit -> its code; any other exception ->
// its message, exit 1.
int runMain(const char* program, const std::function<int()>& body);
// Thrown to end the program at once with a code (help and version were printed).
struct Exit {
  int code = 0;
};
// Parses: help and version are printed and throw Exit{0}; a parse error throws duet::UsageError.
void parse(CLI::App& app, int argc, char** argv);

// "WxH" with both sides in [minSide, maxSide] (and even if `even`); throws UsageError naming `what`.
std::pair<int, int> parseSize(const std::string& text, const std::string& what, int minSide, int maxSide,
                              bool even = false);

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
  void update(const std::string& text);
  void finish();  // ends a terminal line (a newline) so what follows starts clean
  Mode mode() const { return m_mode; }

 private:
  Mode m_mode;
  double m_period;
  std::FILE* m_out;
  std::chrono::steady_clock::time_point m_last{};
  bool m_any = false;
};

}  // namespace duet::app
