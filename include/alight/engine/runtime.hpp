// Runs a built Graph: one thread per thread group, pinned and optionally real-time, with
// per-stage deadlines, a watchdog, tracing, a run summary and deterministic replay.
//
// Idle threads sleep on their group's futex event count. A group with idle_spin_us spins
// first: at once (idle_spin_mode: immediate), or, with idle_spin_mode: predicted, it sleeps
// until shortly before the arrival it expects from the last ones and spins only around it
// (ArrivalPredictor), which keeps most of the latency win at a fraction of the CPU.
//
// Deterministic mode (RunOptions::deterministic, with the replay clock): every edge applies
// back-pressure instead of dropping, sources run as fast as consumers allow, optional inputs
// wait for their producer to have handled the frame, and each output keeps a 64-bit digest
// of everything it published. The combined digest is the same from run to run and from one
// thread layout to another. Deadline misses are still counted, but on_miss policies
// (skip_next, degrade) are not applied, since whether a call misses depends on timing.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "alight/engine/clock.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/trace.hpp"

namespace alight::engine {

struct RunOptions {
  bool deterministic = false;
  std::int64_t max_frames = 0;      // sources stop after this many frames; 0 = end of stream
  double duration_s = 0.0;          // stop after this long; 0 = no limit
  std::string trace_path;           // empty = tracing off
  std::int64_t warmup_frames = 10;  // allocation counting starts once a sink saw this frame
  bool lock_memory = false;         // lock_process_memory() before start()
  bool rt_heap = true;              // allocations inside process() go to the real-time heap
  bool single_thread = false;       // run every node on one thread (overrides thread groups)
  double watchdog_factor = 10.0;    // a call longer than factor x deadline is reported as stuck
  bool quiet = false;               // no warnings on stderr
  double idle_spin_us = 0.0;        // every idle thread spins at least this long before it
                                    // sleeps (the graph's idle_spin_us sets it per thread)
};

struct NodeSummary {
  std::string name, type, thread;
  std::uint64_t calls = 0, failures = 0, deadline_misses = 0, skipped = 0, missed_ticks = 0,
                degraded_calls = 0, stuck_reports = 0, pool_exhausted = 0, allocs_after_warmup = 0,
                rt_heap_reuses_after_warmup = 0;
  std::uint64_t digest = 0;  // deterministic mode: of everything this stage published
  double p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0, mean_ms = 0, deadline_ms = 0;
  std::string first_error;
};

struct EdgeSummary {
  std::string label;
  std::string policy;
  std::uint64_t capacity = 0, pushed = 0, dropped_overflow = 0, dropped_unmatched = 0,
                max_depth = 0;
};

// One thread (or thread group) of the run. Spin stalls are counted only while it spins
// (idle_spin_us > 0): see SpinStalls in notifier.hpp.
struct ThreadSummary {
  std::string name;
  int core = -1;
  double spin_s = 0;              // time spent spinning while idle
  std::uint64_t spin_stalls = 0;  // gaps over 50 µs in its spin: its core was taken away
  double longest_stall_ms = 0;
  double stall_excess_ms = 0;       // sum of (stall - 50 µs)
  std::uint64_t spin_timeouts = 0;  // spins that ended without work (then it slept; with a
                                    // source in the group, also those its own tick ended)
};

struct RunSummary {
  std::string graph;
  bool deterministic = false;
  double wall_s = 0;
  std::uint64_t frames = 0;  // frames emitted by the sources
  std::vector<NodeSummary> nodes;
  std::vector<EdgeSummary> edges;
  std::vector<ThreadSummary> threads;
  // End to end, from source emission to the end of a sink's call, over all sinks.
  std::uint64_t e2e_count = 0;
  double e2e_p50_ms = 0, e2e_p90_ms = 0, e2e_p99_ms = 0, e2e_max_ms = 0;
  bool alloc_counted = false;                        // the allocation counter was linked
  bool warmed_up = false;                            // a sink reached warmup_frames
  std::uint64_t allocs_after_warmup = 0;             // whole process
  std::uint64_t allocs_in_process_after_warmup = 0;  // inside stages' process()
  // Allocations inside process() that the real-time heap served from its free lists (not
  // heap allocations: no glibc call, no lock), and the bytes its blocks hold.
  bool rt_heap_on = false;
  std::uint64_t rt_heap_reuses_after_warmup = 0;
  std::uint64_t rt_heap_bytes = 0;
  std::uint64_t digest = 0;  // deterministic mode only
  std::uint64_t trace_events = 0, trace_dropped = 0;
  std::string trace_path;
  std::vector<std::string> warnings;
  bool stopped_by_signal = false;

  std::string to_table() const;
  std::string to_json() const;
};

// Locks the process's memory in RAM, now and for every later mapping, page by page as each
// is first touched: mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT). Without MCL_ONFAULT the
// kernel would commit and lock every page of a mapping when it is made, and the real-time
// heap's address-space reservation (tens of GiB, MAP_NORESERVE, mapped on the first
// allocation inside process()) would be committed whole. The pages the warm-up frames touch
// are then resident and never paged out; untouched address space costs nothing. Returns
// false and says why (no CAP_IPC_LOCK, RLIMIT_MEMLOCK, a kernel before 4.4) when it cannot.
bool lock_process_memory(std::string* why);

class Runtime {
 public:
  explicit Runtime(Graph& graph) : graph_(graph) {}
  ~Runtime();

  // Starts the stages and threads, runs until every source ended (or max_frames, duration,
  // or a stop request), drains, stops the stages and flushes the trace. `stop` may be set by
  // a signal handler. A stage that fails in start() stops the run with its error.
  Status run(const RunOptions& options, const std::atomic<bool>* stop = nullptr);

  void request_stop() { stop_requested_.store(true, std::memory_order_release); }
  const RunSummary& summary() const { return summary_; }
  const Clock& clock() const { return *clock_; }
  const Blackboard& board() const { return board_; }

 private:
  struct ThreadState {
    ThreadGroup group;
    Context ctx;
    SpinStalls stalls;  // written by the thread only; read after it joined
  };
  void thread_main(int group_index);
  bool step(Node& node, ThreadState& ts, TimeNs* next_wake);
  bool step_source(Node& node, ThreadState& ts, TimeNs* next_wake);
  bool gather_inputs(Node& node, bool* finished);
  // A delayed (feedback) input at `frame`: stages what the frame may see; false while
  // deterministic replay must wait for its producer.
  bool take_delayed(InputBase& in, std::int64_t frame);
  // Deterministic replay: moves the node's progress past frames it can no longer receive.
  void advance_passed(Node& node);
  void call(Node& node, ThreadState& ts, const MsgHeader& header);
  void finish(Node& node);
  void watchdog_main();
  void build_summary(TimeNs wall_ns);
  void warn(const std::string& w);

  Graph& graph_;
  RunOptions options_;
  std::unique_ptr<Clock> clock_;
  std::unique_ptr<Trace> trace_;
  std::vector<std::thread> threads_;
  std::vector<std::unique_ptr<ThreadState>> thread_states_;
  std::thread watchdog_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> watchdog_stop_{false};
  std::atomic<int> threads_running_{0};
  std::atomic<bool> warmed_{false};
  std::atomic<std::uint64_t> alloc_mark_total_{0};
  std::atomic<std::uint64_t> alloc_mark_in_process_{0};
  std::atomic<std::uint64_t> alloc_mark_reused_{0};
  std::atomic<std::uint64_t> stuck_reports_{0};
  std::vector<std::atomic<std::uint64_t>> stuck_per_node_;
  std::atomic<std::uint64_t> frames_{0};
  RunSummary summary_;
  Blackboard board_;
  std::vector<std::string> warnings_;
  std::mutex warn_mutex_;
  std::atomic<bool> warned_privilege_{false};
  bool started_ = false;
};

}  // namespace alight::engine
