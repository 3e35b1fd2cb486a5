// The `alight` command line: dispatches to the subcommands registered in cmd_*.cpp.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>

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
    std::printf("  %-10.*s %.*s\n", static_cast<int>(c.name.size()), c.name.data(),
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
  for (const auto& c : alight::tools::command_table())
    if (c.name == argv[1]) return c.main(argc - 1, argv + 1);
  std::fprintf(stderr, "alight: unknown command '%s' (see alight --help)\n", argv[1]);
  return 2;
}
