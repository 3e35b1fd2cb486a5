// alight stages — lists every registered stage type with its parameters.
#include <cstdio>

#include "cli.hpp"
#include "command.hpp"
#include "run_hooks.hpp"

namespace alight::tools {
namespace {

int stages_main(int argc, char** argv) {
  std::string only;
  Args a("alight stages", "Lists the stage types a graph can use, with their parameters.");
  a.positional("TYPE", "show only this stage type", &only, false);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  engine::StageRegistry registry;
  register_cli_stages(registry);
  bool found = false;
  for (const auto& [type, info] : registry.all()) {
    if (!only.empty() && type != only) continue;
    found = true;
    std::printf("%s — %s\n", type.c_str(), info.summary.c_str());
    for (const auto& p : info.params())
      std::printf("    %-24s %-8s default %-10s range %-18s %s\n", p.key.c_str(), p.unit.c_str(),
                  p.default_text.c_str(), p.range_text.c_str(), p.help.c_str());
  }
  if (!found) {
    std::fprintf(stderr, "alight stages: no stage type '%s'\n", only.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("stages", "list the stage types and their parameters", stages_main);

}  // namespace alight::tools
