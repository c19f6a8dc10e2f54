#include "common/app.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>

#include "common/error.hpp"
#include "common/log.hpp"

namespace duet::app {

void configure(CLI::App& app, const std::string& versionLine) {
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::Throw);
  app.set_version_flag("--version", versionLine, "print the version and the protocol version");
  app.set_help_flag("-h,--help", "show this help and exit");
  app.get_formatter()->column_width(30);
}

void forbidRepeats(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_items_expected_max() <= 1) o->multi_option_policy(CLI::MultiOptionPolicy::Throw);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) forbidRepeats(*sub);
}

void parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    throw Exit{0};
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    throw Exit{0};
  } catch (const CLI::CallForVersion& e) {
    std::cout << e.what() << "\n";
    throw Exit{0};
  } catch (const CLI::ExtrasError& e) {
    // Name the first stranger: an unknown option, else an unexpected argument.
    const auto rest = app.remaining();
    for (const auto& r : rest)
      if (r.size() > 1 && r[0] == '-') throw duet::UsageError("unknown option '" + r + "' (see --help)");
    throw duet::UsageError("unexpected argument '" + (rest.empty() ? std::string() : rest.front()) + "' (see --help)");
  } catch (const CLI::ParseError& e) {
    throw duet::UsageError(std::string(e.what()) + " (see --help)");
  }
}

int runMain(const char* program, const std::function<int()>& body) {
  duet::log::setProgramName(program);
  try {
    return body();
  } catch (const Exit& e) {
    return e.code;
  } catch (const duet::UsageError& e) {
    duet::log::error(e.what());
    return 2;
  } catch (const std::exception& e) {
    duet::log::error(e.what());
    return 1;
  }
}

std::pair<int, int> parseSize(const std::string& text, const std::string& what, int minSide, int maxSide, bool even) {
  int w = 0, h = 0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < minSide || h < minSide || w > maxSide ||
      h > maxSide || (even && (w % 2 || h % 2)))
    throw duet::UsageError(what + " '" + text + "' must be WxH" + (even ? " with even sides" : "") + " within " +
                           std::to_string(minSide) + " .. " + std::to_string(maxSide) + ", e.g. 1280x720");
  return {w, h};
}

StatusLine::StatusLine(bool enabled, double plainPeriodS)
    : StatusLine(!enabled ? Mode::kOff : ::isatty(STDERR_FILENO) ? Mode::kTerminal : Mode::kPlain, plainPeriodS,
                 stderr) {}

StatusLine::StatusLine(Mode mode, double plainPeriodS, std::FILE* out) : m_mode(mode), m_period(plainPeriodS), m_out(out) {}

StatusLine::~StatusLine() { finish(); }

void StatusLine::update(const std::string& text) {
  if (m_mode == Mode::kOff) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - m_last).count();
  if (m_any && since < (m_mode == Mode::kTerminal ? 0.25 : m_period)) return;
  m_last = now;
  m_any = true;
  if (m_mode == Mode::kTerminal) duet::log::status(text, m_out);
  else duet::log::plain(text, m_out);
}

void StatusLine::finish() {
  if (m_mode == Mode::kTerminal && m_any) duet::log::endStatus(m_out);
  m_any = false;
}

}  // namespace duet::app
