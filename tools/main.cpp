// The `alight` command line: dispatches to the subcommands registered in cmd_*.cpp.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "command.hpp"

namespace alight::tools {
std::vector<Command>& command_table() {
  static std::vector<Command> table;
  return table;
}
}  // namespace alight::tools

namespace {
void print_help() {
  auto table = alight::tools::command_table();
  std::sort(table.begin(), table.end(), [](auto& a, auto& b) { return a.name < b.name; });
  std::printf(
      "usage: alight COMMAND [ARGS...]\n\n"
      "alight finds a safe landing site for a quadrotor from stereo, RGB and odometry,\n"
      "as a real-time dataflow graph.\n\ncommands:\n");
  for (const auto& c : table)
    std::printf("  %-18.*s %.*s\n", static_cast<int>(c.name.size()), c.name.data(),
                static_cast<int>(c.summary.size()), c.summary.data());
  std::printf("\nRun 'alight COMMAND --help' for a command's options.\n");
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") ||
      !std::strcmp(argv[1], "help")) {
    print_help();
    return argc < 2 ? 2 : 0;
  }
  // A command's name may have several words ("eval map"): the longest match wins, and the
  // command sees its last word as argv[0].
  const alight::tools::Command* best = nullptr;
  int best_words = 0;
  for (const auto& c : alight::tools::command_table()) {
    int words = 0;
    std::string_view rest = c.name;
    bool match = true;
    while (match && !rest.empty()) {
      const auto space = rest.find(' ');
      const std::string_view word = rest.substr(0, space);
      match = 1 + words < argc && word == argv[1 + words];
      ++words;
      rest = space == std::string_view::npos ? std::string_view() : rest.substr(space + 1);
    }
    if (match && words > best_words) {
      best = &c;
      best_words = words;
    }
  }
  if (best) return best->main(argc - best_words, argv + best_words);
  std::string group = argv[1];
  bool is_group = false;
  for (const auto& c : alight::tools::command_table()) {
    if (c.name.starts_with(group + " ")) {
      if (!is_group) std::fprintf(stderr, "alight %s: choose one of:\n", argv[1]);
      is_group = true;
      std::fprintf(stderr, "  alight %.*s  %.*s\n", static_cast<int>(c.name.size()), c.name.data(),
                   static_cast<int>(c.summary.size()), c.summary.data());
    }
  }
  if (is_group) return (argc > 2 && (!std::strcmp(argv[2], "--help"))) ? 0 : 2;
  std::fprintf(stderr, "alight: unknown command '%s' (see alight --help)\n", argv[1]);
  return 2;
}
