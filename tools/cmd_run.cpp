// alight run GRAPH.yaml — builds a graph, runs it in real time or deterministic replay, and
// prints the run summary. Exit status: 0 a clean run, 1 the graph did not load, build or
// start (or the summary could not be written), 2 a usage error, 3 the run completed but a
// stage's process() returned an error.
#include <csignal>
#include <cstdio>
#include <fstream>

#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "cli.hpp"
#include "command.hpp"
#include "run_hooks.hpp"

namespace alight::tools {
namespace {

// Distinct from 1 (nothing ran) so that scripts can tell a broken setup from a run whose
// output exists but cannot be trusted.
constexpr int kExitStageFailed = 3;

std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop.store(true);
}

int run_main(int argc, char** argv) {
  std::string graph_path, trace_path, summary_path;
  std::vector<std::string> sets;
  bool json = false, deterministic = false, single_thread = false, lock_memory = false,
       no_rt_heap = false;
  std::int64_t frames = 0;
  double duration_s = 0, idle_spin_us = 0;
  Args a("alight run",
         "Runs a dataflow graph and prints per-stage latency, deadline misses, "
         "drops and end-to-end latency.\nCtrl-C stops it cleanly: the sources stop, "
         "the graph drains, and every output file is flushed.\n"
         "Exit status: 0 the run completed without errors; 1 the graph did not load, build "
         "or start, or the summary could not be written; 2 a usage error; 3 the run completed "
         "but a stage's process() returned an error (counted as failures in the summary; the "
         "first one is printed on stderr).");
  a.positional("GRAPH.yaml", "the graph to run (see graphs/)", &graph_path);
  a.option("--set", "NODE.PARAM=VALUE", "override a stage parameter (repeatable)", &sets);
  a.option("--trace", "FILE", "write a Chrome trace-event JSON (open it in Perfetto)", &trace_path);
  a.option("--frames", "N", "stop the sources after N frames", &frames);
  a.option("--duration", "S", "stop after S seconds", &duration_s);
  a.flag("--deterministic", "replay clock, back-pressure instead of drops, output digest",
         &deterministic);
  a.flag("--single-thread", "run every stage on one thread (overrides the graph's layout)",
         &single_thread);
  a.flag("--mlock", "lock all memory (mlockall); warns when not permitted", &lock_memory);
  a.flag("--no-rt-heap",
         "serve allocations inside process() from glibc instead of the real-time heap "
         "(then every one is counted)",
         &no_rt_heap);
  a.option("--idle-spin-us", "US",
           "idle threads spin this long before sleeping (lower latency, more CPU)", &idle_spin_us);
  a.option("--summary-out", "FILE", "also write the JSON summary to FILE", &summary_path);
  a.flag("--json", "print the summary as JSON instead of a table", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;

  std::unique_ptr<engine::Graph> graph;
  Status s = build_graph_file(graph_path, sets, &graph);
  if (!s.is_ok()) {
    std::fprintf(stderr, "alight run: %s\n", s.message());
    return 1;
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  engine::RunOptions opt;
  opt.deterministic = deterministic;
  opt.max_frames = frames;
  opt.duration_s = duration_s;
  opt.trace_path = trace_path;
  opt.single_thread = single_thread;
  opt.rt_heap = !no_rt_heap;
  opt.lock_memory = lock_memory;
  opt.idle_spin_us = idle_spin_us;
  engine::Runtime runtime(*graph);
  s = runtime.run(opt, &g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (!s.is_ok()) {
    std::fprintf(stderr, "alight run: %s\n", s.message());
    return 1;
  }
  const auto& summary = runtime.summary();
  if (!json) std::printf("%s", summary.to_table().c_str());
  // Graph-specific reports (landing site, map accuracy) from stages that have them.
  const std::string extra_json = collect_run_reports(*graph, json);
  if (json) {
    std::string out = summary.to_json();
    if (!extra_json.empty())
      out = out.substr(0, out.rfind('}')) + ",\n  \"reports\": " + extra_json + "\n}";
    std::printf("%s\n", out.c_str());
  }
  if (!summary_path.empty()) {
    std::ofstream f(summary_path);
    f << summary.to_json() << "\n";
    if (!f) {
      std::fprintf(stderr, "alight run: %s: cannot write the summary\n", summary_path.c_str());
      return 1;
    }
  }
  // Every output is written before this, so a failed run still leaves its evidence.
  const engine::NodeSummary* failed = nullptr;
  int failed_nodes = 0;
  for (const auto& n : summary.nodes) {
    if (n.failures == 0) continue;
    if (!failed) failed = &n;
    ++failed_nodes;
  }
  if (failed) {
    std::fprintf(stderr, "alight run: node '%s' failed %llu of %llu calls, first error: %s",
                 failed->name.c_str(), static_cast<unsigned long long>(failed->failures),
                 static_cast<unsigned long long>(failed->calls), failed->first_error.c_str());
    if (failed_nodes > 1) std::fprintf(stderr, " (and %d more nodes failed)", failed_nodes - 1);
    std::fprintf(stderr, "\n");
    return kExitStageFailed;
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("run", "run a dataflow graph (real time or deterministic replay)", run_main);

}  // namespace alight::tools
