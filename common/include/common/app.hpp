#pragma once
// What every Duet program shares around its own wiring: the command line (CLI11) with one
// policy, session-file layering, and the main() error wrapper (the status line:
// common/status_line.hpp).
//
// The command line: `-h`/`--help` everywhere (subcommands too), `--version`; an option given
// twice is an error unless it is declared repeatable (a vector option such as --send); values
// are range-checked where declared. Bad usage prints one message and exits 2; help exits 0.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "common/cli.hpp"
#include "common/status_line.hpp"

namespace duet::app {

// An App with the project's policy (see above); `versionLine` is what --version prints (none
// if empty).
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

// A command given as an option table (the `duet` tool's subcommands): parsed by CLI11 with the
// policy above (`-h`/`--help` prints `synopsis` and the options, then throws Exit{0}; a repeated
// option that is not `repeatable` is an error; a table entry with a `positional` name may be
// given as that positional). Arguments argv[firstArg..] are parsed; `name` is the command line
// the help names ("duet eval trace").
duet::cli::Args parseTable(const std::string& name, const std::string& synopsis,
                           const std::vector<duet::cli::Option>& options, int argc, char** argv, int firstArg);

// Parses, and when a session file was named (`sessionPath`, bound to --session, is set by the
// first parse) reads it with `readFile` into fresh options and parses again on top of them:
// the flags given override the file.
template <class Options, class ReadFile>
void parseWithSession(CLI::App& app, int argc, char** argv, Options& options, const std::string& sessionPath,
                      ReadFile readFile) {
  parse(app, argc, argv);
  if (sessionPath.empty()) return;
  Options fromFile;
  readFile(sessionPath, fromFile);
  options = fromFile;
  parse(app, argc, argv);
}

// "WxH" with both sides in [minSide, maxSide] (and even if `even`); throws UsageError naming `what`.
std::pair<int, int> parseSize(const std::string& text, const std::string& what, int minSide, int maxSide,
                              bool even = false);

}  // namespace duet::app
