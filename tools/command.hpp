// Subcommands of the `alight` binary. Each cmd_*.cpp registers itself with ALIGHT_COMMAND,
// so adding a command touches no shared file.
#pragma once

#include <string_view>
#include <vector>

namespace alight::tools {

// argv[0] is the last word of the command's name (e.g. "map" for "eval map"); the rest are
// its arguments.
using CommandMain = int (*)(int argc, char** argv);

struct Command {
  std::string_view name;     // one or more words: "run", "eval map"
  std::string_view summary;  // one line for `alight --help`
  CommandMain main;
};

std::vector<Command>& command_table();

struct CommandRegistrar {
  explicit CommandRegistrar(Command c) { command_table().push_back(c); }
};

}  // namespace alight::tools

#define ALIGHT_CONCAT_INNER(a, b) a##b
#define ALIGHT_CONCAT(a, b) ALIGHT_CONCAT_INNER(a, b)
#define ALIGHT_COMMAND(name, summary, fn)                       \
  static const ::alight::tools::CommandRegistrar ALIGHT_CONCAT( \
      alight_cmd_, __LINE__)(::alight::tools::Command{name, summary, fn})
