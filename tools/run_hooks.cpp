#include "run_hooks.hpp"

#include <cstdio>

#include "alight/engine/reporter.hpp"

namespace alight::tools {

std::string collect_run_reports(engine::Graph& graph, bool json_mode) {
  std::string json;
  for (auto& n : graph.nodes()) {
    const auto* r = dynamic_cast<const engine::Reporter*>(n->stage.get());
    if (!r) continue;
    if (!json_mode) std::printf("%s", r->report_text().c_str());
    json += (json.empty() ? "{" : ", ") + std::string("\"") + n->name + "\": " + r->report_json();
  }
  return json.empty() ? json : json + "}";
}

}  // namespace alight::tools
