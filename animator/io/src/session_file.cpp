#include "animator/io/session_file.hpp"

#include "common/config.hpp"
#include "common/error.hpp"

namespace animator::io {
namespace fs = std::filesystem;
using duet::config::configValue;
using duet::config::path;
using duet::config::text;

void readSessionFile(const fs::path& file, SessionOptions& o) {
  const auto json = duet::config::loadJsonFile(file);
  const fs::path base = file.parent_path();
  duet::config::Errors errors;
  duet::config::Reader root(&json, "", errors.sink());
  int version = 1;
  root.integer("session", version, 1, 1);
  std::optional<fs::path> bundle = o.bundle.empty() ? std::nullopt : std::optional<fs::path>(o.bundle);
  path(root, "bundle", bundle, base);
  if (bundle) o.bundle = *bundle;
  path(root, "key", o.key, base);
  (void)root.raw("tracker");  // the tracker's to check
  auto a = root.child("animator");
  configValue(a, "config", base, [&o](duet::config::Reader& cr) {
    auto section = cr.child("animator");
    readConfig(section, o.config);
  });
  a.string("listen", o.listen);
  text(a, "multicastIf", o.multicastIf);
  a.boolean("allowNetwork", o.allowNetwork);
  path(a, "portFile", o.portFile, base);
  a.number("idleExit", o.idleExitSeconds, 0, 1e6);
  text(a, "device", o.device);
  path(a, "audioOut", o.audioOut, base);
  path(a, "record", o.record, base);
  path(a, "recordPiano", o.recordPiano, base);
  path(a, "notes", o.notes, base);
  a.string("soundfont", o.config.soundfont);
  a.boolean("window", o.window);
  a.integer("windowWidth", o.windowWidth, 16, 7680);
  a.integer("windowHeight", o.windowHeight, 16, 4320);
  text(a, "vmc", o.vmc);
  a.number("vmcFps", o.vmcFps, 1, 240);
  path(a, "avatar", o.avatar, base);
  path(a, "boneMap", o.boneMap, base);
  text(a, "console", o.console);
  text(a, "consoleToken", o.consoleToken);
  path(a, "consoleUrlFile", o.consoleUrlFile, base);
  text(a, "oscControl", o.oscControl);
  text(a, "trackerControl", o.trackerControl);
  text(a, "midiOut", o.midiOut);
  a.boolean("jack", o.jack);
  a.strings("connect", o.connect);
  a.finish();
  root.finish();
  errors.throwIfErrors(file.string());
}

nlohmann::json sessionJson(const SessionOptions& o) {
  auto p = [](const std::optional<fs::path>& v) { return v ? nlohmann::json(v->string()) : nlohmann::json(""); };
  auto t = [](const std::optional<std::string>& v) { return nlohmann::json(v.value_or("")); };
  nlohmann::json config = toJson(o.config);
  return {{"session", 1},
          {"bundle", o.bundle.string()},
          {"key", p(o.key)},
          {"animator",
           {{"config", config},
            {"listen", o.listen},
            {"multicastIf", t(o.multicastIf)},
            {"allowNetwork", o.allowNetwork},
            {"portFile", p(o.portFile)},
            {"idleExit", o.idleExitSeconds},
            {"device", t(o.device)},
            {"audioOut", p(o.audioOut)},
            {"record", p(o.record)},
            {"recordPiano", p(o.recordPiano)},
            {"notes", p(o.notes)},
            {"window", o.window},
            {"windowWidth", o.windowWidth},
            {"windowHeight", o.windowHeight},
            {"vmc", t(o.vmc)},
            {"vmcFps", o.vmcFps},
            {"avatar", p(o.avatar)},
            {"boneMap", p(o.boneMap)},
            {"console", t(o.console)},
            {"consoleToken", t(o.consoleToken)},
            {"consoleUrlFile", p(o.consoleUrlFile)},
            {"oscControl", t(o.oscControl)},
            {"trackerControl", t(o.trackerControl)},
            {"midiOut", t(o.midiOut)},
            {"jack", o.jack},
            {"connect", o.connect}}}};
}

}  // namespace animator::io
