#include "common/app.hpp"

#include <cstdio>
#include <iostream>

#include "common/error.hpp"
#include "common/log.hpp"

namespace duet::app {

void configure(CLI::App& app, const std::string& versionLine) {
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::Throw);
  if (!versionLine.empty()) app.set_version_flag("--version", versionLine, "print the version and the protocol version");
  app.set_help_flag("-h,--help", "show this help and exit");
  app.get_formatter()->column_width(30);
}

void forbidRepeats(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_items_expected_max() <= 1) o->multi_option_policy(CLI::MultiOptionPolicy::Throw);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) forbidRepeats(*sub);
}

namespace {
// One message for a parse error: the unknown option or argument, the repeated option, or
// CLI11's own words; `see` names the help to read.
duet::UsageError usageFrom(const CLI::ParseError& e, const CLI::App& app, const std::string& see) {
  if (dynamic_cast<const CLI::ExtrasError*>(&e)) {
    const auto rest = app.remaining();
    for (const auto& r : rest)
      if (r.size() > 1 && r[0] == '-') return duet::UsageError("unknown option '" + r + "' (see " + see + ")");
    return duet::UsageError("unexpected argument '" + (rest.empty() ? std::string() : rest.front()) + "' (see " + see + ")");
  }
  const std::string what = e.what();
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&e) && what.find("At Most 1") != std::string::npos) {
    const auto colon = what.find(':');
    return duet::UsageError((colon == std::string::npos ? what : what.substr(0, colon)) +
                            " was given more than once (it takes one value; see " + see + ")");
  }
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&e) && what.find("missing") != std::string::npos) {
    const auto colon = what.find(':');
    return duet::UsageError("option '" + (colon == std::string::npos ? what : what.substr(0, colon)) +
                            "' needs a value (see " + see + ")");
  }
  return duet::UsageError(what + " (see " + see + ")");
}
}  // namespace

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
  } catch (const CLI::ParseError& e) {
    throw usageFrom(e, app, "--help");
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

duet::cli::Args parseTable(const std::string& name, const std::string& synopsis,
                           const std::vector<duet::cli::Option>& options, int argc, char** argv, int firstArg) {
  CLI::App app{synopsis, name};
  configure(app, "");  // (the tool's --version is its own, before any command)
  std::multimap<std::string, std::string> values;
  for (const auto& o : options) {
    if (o.name == "--help" || o.name == "-h") continue;  // CLI11's own
    const std::string key = o.name;
    if (o.valueName.empty()) {
      app.add_flag_callback(o.name, [&values, key] { values.emplace(key, ""); }, o.help)
          ->multi_option_policy(CLI::MultiOptionPolicy::Throw);
      continue;
    }
    const std::string names = o.positional.empty() ? o.name : o.positional + "," + o.name;
    if (o.repeatable) {
      app.add_option_function<std::vector<std::string>>(
             names, [&values, key](const std::vector<std::string>& vs) { for (const auto& v : vs) values.emplace(key, v); },
             o.help)
          ->type_name(o.valueName)
          ->allow_extra_args(false);
    } else {
      app.add_option_function<std::string>(names, [&values, key](const std::string& v) { values.emplace(key, v); }, o.help)
          ->type_name(o.valueName);
    }
  }
  // CLI11 parses argv[0] as the program: hand it the command's arguments only.
  std::vector<std::string> args;
  for (int i = argc - 1; i >= firstArg; --i) args.emplace_back(argv[i]);  // CLI11 wants them reversed
  try {
    app.parse(args);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    throw Exit{0};
  } catch (const CLI::ParseError& e) {
    throw usageFrom(e, app, name + " --help");
  }
  return duet::cli::Args(std::move(values), {});  // a positional is stored under its option's name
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

}  // namespace duet::app
