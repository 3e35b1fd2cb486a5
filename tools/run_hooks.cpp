#include "run_hooks.hpp"

#include <cstdio>

#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/stages/builtin.hpp"
#if ALIGHT_ENGINE_TEST_STAGES
#include "alight/engine/testing_stages.hpp"
#endif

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

void register_cli_stages(engine::StageRegistry& registry) {
  stages::register_builtin_stages(registry);
  drivers::register_driver_stages(registry);
#if ALIGHT_ENGINE_TEST_STAGES
  engine::testing::register_testing_stages(registry);
#endif
}

Status build_graph_file(const std::string& path, const std::vector<std::string>& overrides,
                        std::unique_ptr<engine::Graph>* out) {
  engine::GraphSpec spec;
  ALIGHT_RETURN_IF_ERROR(engine::load_graph_file(path, &spec));
  for (const auto& kv : overrides) ALIGHT_RETURN_IF_ERROR(engine::apply_param_override(spec, kv));
  engine::StageRegistry registry;
  register_cli_stages(registry);
  return engine::Graph::build(std::move(spec), registry, out);
}

}  // namespace alight::tools
