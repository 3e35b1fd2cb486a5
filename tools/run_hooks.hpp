// Reports that particular stages add to `alight run`'s output (the chosen landing site, the
// map's accuracy, where files were written). Stages that have one implement engine::Reporter.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "alight/engine/graph.hpp"

namespace alight::tools {

// Prints each reporting stage's text (table mode) and returns a JSON object of all reports
// keyed by node name ("" when none).
std::string collect_run_reports(engine::Graph& graph, bool json_mode);

// The stage types the CLI offers: every built-in and driver stage; in the test build of the
// CLI (alight_test_cli, ALIGHT_ENGINE_TEST_STAGES) the engine's testing stages too.
void register_cli_stages(engine::StageRegistry& registry);

// Loads a graph file, applies "node.param=value" overrides in order, and builds it with the
// CLI's stage types (register_cli_stages).
Status build_graph_file(const std::string& path, const std::vector<std::string>& overrides,
                        std::unique_ptr<engine::Graph>* out);

}  // namespace alight::tools
