// The run summary as a table for people and as JSON for tools.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "alight/engine/runtime.hpp"

namespace alight::engine {

std::string RunSummary::to_table() const {
  std::ostringstream os;
  char line[512];
  std::snprintf(line, sizeof(line), "graph %s: %llu frames in %.2f s%s%s\n", graph.c_str(),
                static_cast<unsigned long long>(frames), wall_s,
                deterministic ? " (deterministic)" : "", stopped_by_signal ? " (stopped)" : "");
  os << line;
  std::snprintf(line, sizeof(line), "%-14s %-8s %7s %8s %8s %8s %8s %6s %6s %6s %6s\n", "stage",
                "thread", "calls", "p50 ms", "p90 ms", "p99 ms", "max ms", "miss", "fail", "skip",
                "alloc");
  os << line;
  for (const auto& n : nodes) {
    std::snprintf(
        line, sizeof(line), "%-14s %-8s %7llu %8.3f %8.3f %8.3f %8.3f %6llu %6llu %6llu %6llu\n",
        n.name.c_str(), n.thread.substr(0, 8).c_str(), static_cast<unsigned long long>(n.calls),
        n.p50_ms, n.p90_ms, n.p99_ms, n.max_ms, static_cast<unsigned long long>(n.deadline_misses),
        static_cast<unsigned long long>(n.failures), static_cast<unsigned long long>(n.skipped),
        static_cast<unsigned long long>(n.allocs_after_warmup));
    os << line;
    if (n.missed_ticks) os << "  " << n.name << ": " << n.missed_ticks << " source ticks missed\n";
    if (!n.first_error.empty()) os << "  " << n.name << ": first error: " << n.first_error << "\n";
  }
  os << "edges (pushed / dropped on overflow / dropped unmatched / max depth of capacity):\n";
  for (const auto& e : edges) {
    std::snprintf(line, sizeof(line), "  %-40s %8llu %6llu %6llu %4llu/%llu %s\n", e.label.c_str(),
                  static_cast<unsigned long long>(e.pushed),
                  static_cast<unsigned long long>(e.dropped_overflow),
                  static_cast<unsigned long long>(e.dropped_unmatched),
                  static_cast<unsigned long long>(e.max_depth),
                  static_cast<unsigned long long>(e.capacity), e.policy.c_str());
    os << line;
  }
  for (const auto& t : threads) {
    if (t.spin_s <= 0) continue;
    std::snprintf(line, sizeof(line),
                  "thread %s spun %.2f s: %llu stalls over 50 us (longest %.3f ms, %.3f ms past "
                  "50 us in all); %llu spins ended without work\n",
                  t.name.c_str(), t.spin_s, static_cast<unsigned long long>(t.spin_stalls),
                  t.longest_stall_ms, t.stall_excess_ms,
                  static_cast<unsigned long long>(t.spin_timeouts));
    os << line;
  }
  std::snprintf(line, sizeof(line),
                "end to end: %llu frames, p50 %.3f ms, p90 %.3f ms, p99 %.3f ms, max %.3f ms\n",
                static_cast<unsigned long long>(e2e_count), e2e_p50_ms, e2e_p90_ms, e2e_p99_ms,
                e2e_max_ms);
  os << line;
  if (!alloc_counted)
    os << "heap allocations: not counted (counter not linked)\n";
  else if (!warmed_up)
    os << "heap allocations: run too short to pass the warm-up\n";
  else
    os << "heap allocations after warm-up: " << allocs_in_process_after_warmup
       << " inside process(), " << allocs_after_warmup << " in the whole process\n";
  if (rt_heap_on)
    os << "real-time heap: " << rt_heap_reuses_after_warmup
       << " requests inside process() after warm-up served from its free lists, "
       << (rt_heap_bytes + 1023) / 1024 << " KiB of blocks\n";
  if (deterministic) {
    std::snprintf(line, sizeof(line), "digest: %016llx\n", static_cast<unsigned long long>(digest));
    os << line;
  }
  if (!trace_path.empty())
    os << "trace: " << trace_path << " (" << trace_events << " events, " << trace_dropped
       << " dropped)\n";
  return os.str();
}

std::string RunSummary::to_json() const {
  nlohmann::ordered_json j;
  j["graph"] = graph;
  j["deterministic"] = deterministic;
  j["stopped_by_signal"] = stopped_by_signal;
  j["wall_s"] = wall_s;
  j["frames"] = frames;
  for (const auto& n : nodes) {
    nlohmann::ordered_json s;
    s["name"] = n.name;
    s["stage"] = n.type;
    s["thread"] = n.thread;
    s["calls"] = n.calls;
    s["failures"] = n.failures;
    s["deadline_ms"] = n.deadline_ms;
    s["deadline_misses"] = n.deadline_misses;
    s["skipped"] = n.skipped;
    s["degraded_calls"] = n.degraded_calls;
    s["missed_ticks"] = n.missed_ticks;
    s["stuck_reports"] = n.stuck_reports;
    s["pool_exhausted"] = n.pool_exhausted;
    s["allocs_after_warmup"] = n.allocs_after_warmup;
    s["rt_heap_reuses_after_warmup"] = n.rt_heap_reuses_after_warmup;
    if (deterministic) {
      char hex[32];
      std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(n.digest));
      s["digest"] = hex;  // where two replays first differ
    }
    s["latency_ms"] = {{"p50", n.p50_ms},
                       {"p90", n.p90_ms},
                       {"p99", n.p99_ms},
                       {"max", n.max_ms},
                       {"mean", n.mean_ms}};
    if (!n.first_error.empty()) s["first_error"] = n.first_error;
    j["stages"].push_back(s);
  }
  j["edges"] = nlohmann::ordered_json::array();
  for (const auto& e : edges)
    j["edges"].push_back({{"edge", e.label},
                          {"policy", e.policy},
                          {"capacity", e.capacity},
                          {"pushed", e.pushed},
                          {"dropped_overflow", e.dropped_overflow},
                          {"dropped_unmatched", e.dropped_unmatched},
                          {"max_depth", e.max_depth}});
  j["threads"] = nlohmann::ordered_json::array();
  for (const auto& t : threads)
    j["threads"].push_back({{"thread", t.name},
                            {"core", t.core},
                            {"spin_s", t.spin_s},
                            {"spin_stalls_over_50us", t.spin_stalls},
                            {"longest_stall_ms", t.longest_stall_ms},
                            {"stall_excess_ms", t.stall_excess_ms},
                            {"spin_timeouts", t.spin_timeouts}});
  j["end_to_end_ms"] = {{"count", e2e_count},
                        {"p50", e2e_p50_ms},
                        {"p90", e2e_p90_ms},
                        {"p99", e2e_p99_ms},
                        {"max", e2e_max_ms}};
  nlohmann::ordered_json a;
  a["counted"] = alloc_counted;
  a["warmed_up"] = warmed_up;
  a["in_process_after_warmup"] = allocs_in_process_after_warmup;
  a["total_after_warmup"] = allocs_after_warmup;
  a["rt_heap_on"] = rt_heap_on;
  a["rt_heap_reuses_in_process_after_warmup"] = rt_heap_reuses_after_warmup;
  a["rt_heap_bytes"] = rt_heap_bytes;
  j["heap_allocations"] = a;
  if (deterministic) {
    char hex[32];
    std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(digest));
    j["digest"] = hex;
  }
  if (!trace_path.empty())
    j["trace"] = {{"path", trace_path}, {"events", trace_events}, {"dropped", trace_dropped}};
  j["warnings"] = warnings;
  return j.dump(2);
}

}  // namespace alight::engine
