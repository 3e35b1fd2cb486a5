// A static dataflow graph: nodes (stage instances with scheduling options) joined by typed,
// bounded edges. Loaded from YAML (graphs/*.yaml) or assembled in C++ (tests). Validation
// happens entirely in Graph::build; a graph that fails it never starts.
//
// YAML schema:
//   name: landing                      # optional
//   clock: realtime | replay           # default realtime
//   nodes:
//     - name: src                      # unique
//       stage: counter_source          # a registered stage type (alight stages lists them)
//       params: {count: 100}           # the stage's Config fields
//       thread: io                     # thread group; default: a thread of its own
//       core: 0                        # CPU to pin the thread to; -1 = not pinned
//       priority: 0                    # SCHED_FIFO priority 1..99; 0 = normal scheduling
//       idle_spin_us: 0                # the thread spins this long for new work before it
//                                      # sleeps on its futex (per thread group; 0 = sleep)
//       idle_spin_mode: immediate      # immediate: spin as soon as the thread runs out of
//                                      # work; predicted: sleep until idle_spin_us / 2 before
//                                      # the next expected arrival (learnt from the last
//                                      # ones), spin until idle_spin_us / 2 after it, then sleep
//       deadline_ms: 5                 # budget per process() call; 0 = none
//       on_miss: continue              # continue | skip_next | degrade (degrade: only on a
//                                      # stage that has a degraded mode, Stage::can_degrade)
//       rate_hz: 30                    # sources only: tick rate; 0 = as fast as allowed
//   edges:
//     - from: src.out                  # node.port
//       to: sink.in
//       capacity: 4                    # rounded up to a power of two
//       overflow: drop_oldest          # drop_oldest | drop_newest | block
//       delay: 1                       # feedback: the consumer's frame N sees the producer's
//                                      # newest message of a frame <= N - delay (none before
//                                      # frame `delay`: its first frames get no message)
//
// Feedback. A cycle (controller -> vehicle -> camera -> ... -> controller) is legal only
// through a delayed edge, which must feed an optional input: the topological order, start()
// order and the single-thread layout ignore delayed edges, and a cycle without one is an
// error naming one of its edges. A node with no required input is a source; every input it
// has must come over a delayed edge (a simulator driven by the mission's commands).
// Deterministic replay waits for the producer to have passed frame N - delay, so the loop
// closes the same way in every run and thread layout; live runs take the newest message
// there is, as a vehicle takes its latest setpoint.
#pragma once

#include <yaml-cpp/yaml.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "alight/engine/clock.hpp"
#include "alight/engine/latency_histogram.hpp"
#include "alight/engine/params.hpp"
#include "alight/engine/port.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/stage.hpp"

namespace alight::engine {

enum class OnMiss { kContinue, kSkipNext, kDegrade };
const char* to_string(OnMiss m);
const char* to_string(Overflow o);

struct NodeSpec {
  std::string name;
  std::string type;
  YAML::Node params;   // null: all defaults
  std::string thread;  // empty: a thread of its own
  int core = -1;
  int priority = 0;
  double idle_spin_us = 0.0;
  bool idle_spin_predicted = false;  // idle_spin_mode: predicted
  double deadline_ms = 0.0;
  OnMiss on_miss = OnMiss::kContinue;
  double rate_hz = 0.0;
  std::unique_ptr<Stage> instance;  // C++ graphs: a configured stage (type is then a label)
  SourceLoc loc;
};

struct EdgeSpec {
  std::string from_node, from_port, to_node, to_port;
  std::size_t capacity = 4;
  Overflow overflow = Overflow::kDropOldest;
  int delay = 0;  // frames; > 0: a feedback edge (see the schema above)
  SourceLoc loc;
};

struct GraphSpec {
  std::string name = "graph";
  std::string file;  // for error messages
  ClockKind clock = ClockKind::kRealtime;
  std::vector<NodeSpec> nodes;
  std::vector<EdgeSpec> edges;

  // C++ construction helpers.
  NodeSpec& add_node(std::string name, std::unique_ptr<Stage> stage);
  NodeSpec& add_node(std::string name, std::string type, YAML::Node params = YAML::Node());
  EdgeSpec& connect(const std::string& from, const std::string& to, std::size_t capacity = 4,
                    Overflow overflow = Overflow::kDropOldest, int delay = 0);
};

Status parse_graph(const std::string& yaml_text, const std::string& file_label, GraphSpec* out);
Status load_graph_file(const std::string& path, GraphSpec* out);
// Applies "node.param=value" to the spec's params (before build).
Status apply_param_override(GraphSpec& spec, const std::string& assignment);

// Per-node accounting, written by the node's thread and read after the run.
struct NodeStats {
  std::uint64_t calls = 0;
  std::uint64_t failures = 0;
  std::uint64_t deadline_misses = 0;
  std::uint64_t skipped = 0;       // inputs dropped by on_miss: skip_next
  std::uint64_t missed_ticks = 0;  // sources: ticks that came and went while busy
  std::uint64_t degraded_calls = 0;
  std::uint64_t allocs_after_warmup = 0;          // heap allocations inside process()
  std::uint64_t rt_heap_reuses_after_warmup = 0;  // blocks reused from the real-time heap
  LatencyHistogram latency;
  LatencyHistogram end_to_end;  // sinks: source emission to the end of this call
  Status first_error;
};

struct Node {
  std::string name;
  std::string type;
  std::unique_ptr<Stage> stage;
  std::string thread;
  int core = -1;
  int priority = 0;
  double idle_spin_us = 0.0;
  bool idle_spin_predicted = false;
  TimeNs deadline_ns = 0;
  OnMiss on_miss = OnMiss::kContinue;
  double rate_hz = 0.0;
  int thread_index = -1;
  bool source = false;         // no required input: the engine ticks it (see step_source)
  std::vector<int> producers;  // nodes feeding this one through edges without delay
  bool is_sink() const { return stage->outputs().empty(); }

  // Runtime state.
  NodeStats stats;
  std::atomic<bool> finished{false};
  // The last frame this node handled, or (deterministic replay) the last one it can no
  // longer see because its producers passed it without sending anything.
  std::atomic<std::int64_t> progress_seq{-1};
  std::atomic<TimeNs> busy_since_ns{0};  // for the watchdog; 0 when idle
  std::atomic<std::uint64_t> call_id{0};
  std::uint64_t watchdog_reported_call = 0;
  // Scheduler state, touched only by the node's thread.
  TimeNs next_tick_ns = 0;
  std::int64_t emitted = 0;
  bool skip_pending = false;
  bool degraded = false;
  int on_time_streak = 0;
};

struct ThreadGroup {
  std::string name;
  int core = -1;
  int priority = 0;
  double idle_spin_us = 0.0;         // spin before sleeping when idle; the largest of its nodes'
  bool idle_spin_predicted = false;  // spin around the expected arrival (any node asks)
  std::vector<int> nodes;            // in topological order
  std::unique_ptr<Notifier> wake = std::make_unique<Notifier>();  // used by the Runtime
};

class Graph {
 public:
  // Instantiates stages through the registry (or takes C++ instances), connects the edges,
  // validates everything and groups nodes into threads.
  static Status build(GraphSpec spec, const StageRegistry& registry, std::unique_ptr<Graph>* out);

  const std::string& name() const { return name_; }
  ClockKind clock() const { return clock_; }
  std::vector<std::unique_ptr<Node>>& nodes() { return nodes_; }
  std::vector<std::unique_ptr<Edge>>& edges() { return edges_; }
  std::vector<ThreadGroup>& threads() { return threads_; }
  const std::vector<int>& topo_order() const { return topo_; }
  Node* find(const std::string& name);

 private:
  std::string name_;
  ClockKind clock_ = ClockKind::kRealtime;
  std::vector<std::unique_ptr<Node>> nodes_;
  std::vector<std::unique_ptr<Edge>> edges_;
  std::vector<ThreadGroup> threads_;
  std::vector<int> topo_;
};

}  // namespace alight::engine
