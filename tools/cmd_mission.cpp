// alight mission SCENARIO — flies one closed-loop landing mission in the simulator
// (graphs/mission.yaml) and judges it on the truth: outcome, touchdown point and its verdict
// on the true surface, time to land, distance flown, aborts with their reasons, map accuracy.
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/sim_flight.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/map_stages.hpp"
#include "alight/stages/mission_stage.hpp"
#include "alight/vision/map_image.hpp"
#include "cli.hpp"
#include "command.hpp"
#include "run_hooks.hpp"

namespace alight::tools {
namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop.store(true);
}

template <class S>
S* find_stage(engine::Graph& g, std::string* name = nullptr) {
  for (auto& n : g.nodes())
    if (auto* s = dynamic_cast<S*>(n->stage.get())) {
      if (name) *name = n->name;
      return s;
    }
  return nullptr;
}

// Outcome codes, in the JSON and the exit status.
const char* outcome_name(const drivers::SimFlightStage::Outcome& f, stages::MissionState m) {
  if (f.crashed) return "crashed";
  if (f.touched_down) return "landed";
  if (m == stages::MissionState::kGiveUp) return "gave_up";
  return "failed";
}

int mission_main(int argc, char** argv) {
  std::string scenario, graph_path = "graphs/mission.yaml", out_dir;
  std::vector<std::string> sets;
  std::int64_t seed = 1;
  bool json = false, deterministic = false, single_thread = false;
  Args a("alight mission",
         "Flies one closed-loop landing mission in the simulator: take-off, survey, site "
         "selection, min-snap approach, descent with re-assessment, touchdown (or abort and "
         "re-plan, or give up). The touchdown is judged on the true surface under the "
         "footprint (slope, roughness, obstacles, unsafe classes).\n"
         "Exit status: 0 landed safely or gave up safely; 1 setup error; 2 usage error; "
         "4 the touchdown was unsafe, the vehicle crashed, or the mission failed to end.");
  a.positional("SCENARIO", "a scenario YAML, random:SEED or hazard:SEED", &scenario);
  a.option("--seed", "N", "vehicle noise and wind gusts", &seed);
  a.option("--graph", "FILE", "the mission graph", &graph_path);
  a.option("--set", "NODE.PARAM=VALUE", "override a stage parameter (repeatable)", &sets);
  a.option("--out", "DIR", "write the map (PNG with the flown path, YAML) and the trace here",
           &out_dir);
  a.flag("--deterministic", "replay clock: the same mission, digest and JSON on every run",
         &deterministic);
  a.flag("--single-thread", "run every stage on one thread", &single_thread);
  a.flag("--json", "print the outcome as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;

  std::vector<std::string> all_sets = {"driver.scenario=" + scenario,
                                       "driver.seed=" + std::to_string(seed)};
  if (!out_dir.empty()) all_sets.push_back("map_report.out_dir=" + out_dir);
  all_sets.insert(all_sets.end(), sets.begin(), sets.end());
  std::unique_ptr<engine::Graph> graph;
  Status s = build_graph_file(graph_path, all_sets, &graph);
  if (!s.is_ok()) {
    std::fprintf(stderr, "alight mission: %s\n", s.message());
    return 1;
  }
  auto* flight = find_stage<drivers::SimFlightStage>(*graph);
  auto* mission = find_stage<stages::MissionStage>(*graph);
  auto* map_report = find_stage<stages::MapReportStage>(*graph);
  if (!flight || !mission) {
    std::fprintf(stderr, "alight mission: %s: needs a sim_flight and a mission node\n",
                 graph_path.c_str());
    return 1;
  }
  if (!out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  engine::RunOptions opt;
  opt.deterministic = deterministic;
  opt.single_thread = single_thread;
  opt.quiet = json;
  if (!out_dir.empty()) opt.trace_path = out_dir + "/trace.json";
  engine::Runtime runtime(*graph);
  if (!json)
    std::fprintf(stderr, "alight mission: flying %s (seed %lld)...\n", scenario.c_str(),
                 static_cast<long long>(seed));
  s = runtime.run(opt, &g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (!s.is_ok()) {
    std::fprintf(stderr, "alight mission: %s\n", s.message());
    return 1;
  }
  const auto& summary = runtime.summary();
  const auto& f = flight->outcome();
  const stages::MissionState state = mission->state();
  const char* outcome = outcome_name(f, state);
  const bool touchdown_safe = f.touched_down && f.touchdown_safe;
  double error_m = -1.0;
  if (f.touched_down && mission->target().found)
    error_m = (f.touchdown_W - mission->target().position_W).head<2>().norm();
  std::uint64_t failures = 0, misses = 0, allocs = 0;
  double map_p50 = 0, map_p99 = 0;
  std::uint64_t grid_calls = 0;  // map updates: how often the map the mission reads was renewed
  for (const auto& n : summary.nodes) {
    failures += n.failures;
    misses += n.deadline_misses;
    allocs += n.allocs_after_warmup;
    if (n.type == "grid") {
      map_p50 = n.p50_ms;
      map_p99 = n.p99_ms;
      grid_calls = n.calls;
    }
  }
  const double map_rate_hz = f.time_s > 0 ? grid_calls / std::max(f.time_s, 1e-9) : 0.0;
  const bool scored = map_report && map_report->scored();

  // The map picture again, with the mission drawn on it: the final site, the flown path, the
  // abandoned sites and the touchdown (green safe, red unsafe).
  std::vector<Eigen::Vector2d> aborted;
  for (int i = 0; i < mission->transitions(); ++i)
    if (mission->transition(i).to == stages::MissionState::kAbort)
      aborted.push_back(mission->transition(i).site_W.head<2>());
  if (!out_dir.empty() && map_report && map_report->map()) {
    vision::MapImageOptions o;
    o.scale = map_report->scale();
    o.site = &mission->target();
    o.path_W = &map_report->path();
    o.aborted_W = &aborted;
    o.touchdown_W = f.touched_down ? &f.touchdown_W : nullptr;
    o.touchdown_safe = touchdown_safe;
    const cv::Mat img = vision::render_map_image(*map_report->map(), o);
    const std::string png = out_dir + "/map.png";
    if (!img.empty() && !cv::imwrite(png, img))
      std::fprintf(stderr, "alight mission: %s: cannot write\n", png.c_str());
  }
  const std::string reports = collect_run_reports(*graph, json);
  if (json) {
    std::ostringstream os;
    os.precision(6);
    os << "{\n  \"scenario\": \"" << scenario << "\", \"seed\": " << seed
       << ", \"deterministic\": " << (deterministic ? "true" : "false") << ",\n  \"outcome\": \""
       << outcome << "\", \"touchdown_safe\": " << (touchdown_safe ? "true" : "false")
       << ", \"touchdown_error_m\": ";
    if (error_m >= 0)
      os << error_m;
    else
      os << "null";
    os << ", \"time_to_land_s\": ";
    if (f.touched_down)
      os << f.time_s;
    else
      os << "null";
    os << ", \"distance_m\": " << f.distance_m << ", \"aborts\": " << mission->aborts()
       << ", \"mission_state\": \"" << stages::to_string(state) << "\""
       << ",\n  \"map_accuracy\": ";
    if (scored)
      os << map_report->score().accuracy;
    else
      os << "null";
    os << ", \"map_updates_hz\": " << map_rate_hz << ", \"map_update_p50_ms\": " << map_p50
       << ", \"map_update_p99_ms\": " << map_p99 << ", \"deadline_misses\": " << misses
       << ", \"stage_failures\": " << failures << ", \"allocs_in_process_after_warmup\": " << allocs
       << ", \"digest\": \"" << std::hex << summary.digest << std::dec << "\""
       << ",\n  \"nodes\": {";
    for (std::size_t i = 0; i < summary.nodes.size(); ++i) {
      const auto& n = summary.nodes[i];
      os << (i ? ", " : "") << "\"" << n.name << "\": {\"calls\": " << n.calls
         << ", \"deadline_misses\": " << n.deadline_misses << ", \"failures\": " << n.failures
         << ", \"p50_ms\": " << n.p50_ms << ", \"p99_ms\": " << n.p99_ms << "}";
    }
    os << "},\n  \"reports\": " << (reports.empty() ? "{}" : reports) << "\n}\n";
    std::printf("%s", os.str().c_str());
  } else {
    std::printf("outcome: %s", outcome);
    if (f.touched_down)
      std::printf(", touchdown %s at (%.2f, %.2f) m, %.3f m from the planned point, after %.1f s",
                  touchdown_safe ? "SAFE" : "UNSAFE", f.touchdown_W.x(), f.touchdown_W.y(), error_m,
                  f.time_s);
    std::printf("; %.1f m flown, %d aborts", f.distance_m, mission->aborts());
    if (scored) std::printf(", map accuracy %.2f%%", 100.0 * map_report->score().accuracy);
    std::printf("\nmap updates: %.1f Hz, p50 %.2f ms, p99 %.2f ms; %llu deadline misses\n",
                map_rate_hz, map_p50, map_p99, static_cast<unsigned long long>(misses));
    if (deterministic)
      std::printf("digest: %016llx\n", static_cast<unsigned long long>(summary.digest));
  }
  const bool good = (f.touched_down && touchdown_safe && !f.crashed) ||
                    (!f.touched_down && !f.crashed && state == stages::MissionState::kGiveUp);
  return good ? 0 : 4;
}

}  // namespace

ALIGHT_COMMAND("mission",
               "fly one closed-loop landing mission in the simulator, judged on the truth",
               mission_main);

}  // namespace alight::tools
