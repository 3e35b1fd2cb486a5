// Reports that particular stages add to `alight run`'s output (the chosen landing site, the
// map's accuracy, where files were written). Stages that have one implement engine::Reporter.
#pragma once

#include <string>

#include "alight/engine/graph.hpp"

namespace alight::tools {

// Prints each reporting stage's text (table mode) and returns a JSON object of all reports
// keyed by node name ("" when none).
std::string collect_run_reports(engine::Graph& graph, bool json_mode);

}  // namespace alight::tools
