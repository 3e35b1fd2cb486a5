// One hop through the engine (source -> stage -> sink, in several thread layouts), the cost of
// one trace event, and how often the machine itself takes a core away from a spinning thread
// (BM_PlatformHiccups: the floor under any hop's tail on this machine).
//
//   build/bench/engine/bench_engine_hop --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include "alight/engine/runtime.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

// Thread layouts for the hop. The hop itself is the same in all of them: a 2 kHz counter
// source emits, the frame crosses a real engine edge to the pass-through stage on another
// thread, then a second edge to the sink; latency runs from the source's emission to the end
// of the sink's call (the engine's own end-to-end figure).
enum Layout : int {
  kThreeThreadsPinned = 0,  // source and sink on core 0, stage on core 1: two futex wake-ups
  kThreeThreadsUnpinned = 1,
  kGroupedOnCore1 = 2,  // source alone on core 0; stage and sink one thread group on core 1
};

// Latency of a frame through the engine, reported as p50/p99 counters in microseconds.
// Args: layout, idle spin of the consumer threads in microseconds (YAML idle_spin_us),
// SCHED_FIFO priority of all threads (YAML priority; 0 = normal scheduling), and whether the
// spin is placed around the predicted arrival (YAML idle_spin_mode: predicted) or starts as
// soon as the thread is idle (immediate). spin_us 100000 (200 periods at 2 kHz) is a consumer
// that never sleeps between frames: with 600 µs, a source tick more than 100 µs late ends the
// spin, the consumers sleep, and that frame pays a futex wake-up (spin_timeouts counts them).
// The never-sleeping layout is the one that holds p99 <= 50 µs here (docs/benchmarks.md).
void BM_OneHopLatency(benchmark::State& state) {
  const auto layout = static_cast<Layout>(state.range(0));
  const double spin_us = static_cast<double>(state.range(1));
  const int priority = static_cast<int>(state.range(2));
  const bool predicted = state.range(3) != 0;
  double p50 = 0, p99 = 0, frames = 0, stalls = 0, stall_excess_ms = 0, spun_s = 0, timeouts = 0;
  bool fifo_refused = false;
  for (auto _ : state) {
    GraphSpec spec;
    auto src = std::make_unique<testing::CounterSource>();
    (void)src->configure({2000, 1.0});
    spec.add_node("src", std::move(src));
    spec.add_node("stage", std::make_unique<testing::BusyStage>());
    spec.add_node("sink", std::make_unique<testing::SeqCheckSink>());
    // add_node returns a reference into a std::vector, which the next add_node may move:
    // take the references only once every node is in (an earlier version of this benchmark
    // wrote the source's and the stage's core through dangling references, so its "pinned"
    // layout pinned only the sink).
    NodeSpec& s = spec.nodes[0];
    NodeSpec& w = spec.nodes[1];
    NodeSpec& k = spec.nodes[2];
    s.rate_hz = 2000;
    for (NodeSpec* n : {&s, &w, &k}) n->priority = priority;
    // The source sleeps on its absolute-deadline tick; only the consumers spin.
    w.idle_spin_us = spin_us;
    k.idle_spin_us = spin_us;
    w.idle_spin_predicted = predicted;
    k.idle_spin_predicted = predicted;
    switch (layout) {
      case kThreeThreadsPinned:
        s.core = 0;
        w.core = 1;
        k.core = 0;
        break;
      case kThreeThreadsUnpinned:
        break;
      case kGroupedOnCore1:
        s.core = 0;
        w.thread = k.thread = "consumers";
        w.core = k.core = 1;
        break;
    }
    spec.connect("src.out", "stage.in", 4);
    spec.connect("stage.out", "sink.in", 4);
    StageRegistry r;
    std::unique_ptr<Graph> g;
    if (!Graph::build(std::move(spec), r, &g).is_ok()) state.SkipWithError("build failed");
    Runtime rt(*g);
    RunOptions o;
    o.quiet = true;
    if (!rt.run(o).is_ok()) state.SkipWithError("run failed");
    p50 = rt.summary().e2e_p50_ms * 1e3;
    p99 = rt.summary().e2e_p99_ms * 1e3;
    frames = static_cast<double>(rt.summary().e2e_count);
    stalls = stall_excess_ms = spun_s = timeouts = 0;
    for (const auto& t : rt.summary().threads) {
      stalls += static_cast<double>(t.spin_stalls);
      stall_excess_ms += t.stall_excess_ms;
      spun_s += t.spin_s;
      timeouts += static_cast<double>(t.spin_timeouts);
    }
    for (const auto& warning : rt.summary().warnings)
      fifo_refused |= warning.find("SCHED_FIFO") != std::string::npos;
  }
  state.counters["p50_us"] = p50;
  state.counters["p99_us"] = p99;
  state.counters["frames"] = frames;
  if (spun_s > 0) {
    // What the spinning consumers saw of their core during this run (SpinStalls): the
    // in-run counterpart of BM_PlatformHiccups' late50_pct.
    state.counters["spin_stalls"] = stalls;
    state.counters["spin_late50_pct"] = 100.0 * stall_excess_ms * 1e-3 / spun_s;
    state.counters["spin_timeouts"] = timeouts;
  }
  if (priority > 0) state.SetLabel(fifo_refused ? "SCHED_FIFO refused" : "SCHED_FIFO");
}
BENCHMARK(BM_OneHopLatency)
    ->ArgNames({"layout", "spin_us", "prio", "predicted"})
    ->Args({kThreeThreadsPinned, 0, 0, 0})
    ->Args({kThreeThreadsUnpinned, 0, 0, 0})
    ->Args({kThreeThreadsPinned, 50, 0, 0})
    ->Args({kGroupedOnCore1, 0, 0, 0})
    ->Args({kGroupedOnCore1, 0, 10, 0})
    ->Args({kGroupedOnCore1, 600, 0, 0})
    ->Args({kGroupedOnCore1, 600, 10, 0})
    ->Args({kGroupedOnCore1, 100000, 0, 0})
    ->Args({kGroupedOnCore1, 200, 0, 1})
    ->Args({kGroupedOnCore1, 200, 10, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

void BM_TraceEventOn(benchmark::State& state) {
  Trace trace;
  if (!trace.open("/dev/null").is_ok()) state.SkipWithError("cannot open /dev/null");
  trace.attach_this_thread("bench");
  std::int64_t i = 0;
  for (auto _ : state) {
    trace_emit('i', "bench_event", ++i);
    // Keep the ring from filling: the writer drains it every 10 ms, far slower than this loop.
    if ((i & 4095) == 0) {
      state.PauseTiming();
      while (t_thread_trace->ring.size_approx() > 1024) std::this_thread::yield();
      state.ResumeTiming();
    }
  }
  Trace::detach_this_thread();
  trace.close();
}
BENCHMARK(BM_TraceEventOn);

void BM_TraceEventOff(benchmark::State& state) {
  std::int64_t i = 0;
  for (auto _ : state) {
    trace_emit('i', "bench_event", ++i);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_TraceEventOff);

// A thread pinned to one core (Arg; core 1 is the consumers' core above) reads CLOCK_MONOTONIC in a
// tight loop for one second and records every gap between two reads longer than 5 µs: time the core
// was not running it (an interrupt, the kernel, or, in a VM, the hypervisor running something
// else). A frame that arrives during a gap g waits until the gap ends, so even a consumer that
// spins and costs nothing is late by more than 50 µs for a fraction sum(max(0, g - 50 µs)) / 1 s
// of the arrival times: late50_pct. When it reaches 1 %, no layout can hold a hop's p99 at
// 50 µs on that core. Counters: gaps over 10 and 50 µs, the largest gap, late50_pct.
void BM_PlatformHiccups(benchmark::State& state) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<int>(state.range(0)), &set);
  cpu_set_t old;
  pthread_getaffinity_np(pthread_self(), sizeof(old), &old);
  if (pthread_setaffinity_np(pthread_self(), sizeof(set), &set) != 0)
    state.SkipWithError("cannot pin to the core");
  std::vector<double> gaps_us;
  gaps_us.reserve(1 << 20);
  double span_s = 0;
  for (auto _ : state) {
    gaps_us.clear();
    const TimeNs start = monotonic_now_ns();
    TimeNs prev = start, t = start;
    while ((t = monotonic_now_ns()) - start < 1000000000) {
      if (t - prev > 5000 && gaps_us.size() < gaps_us.capacity())
        gaps_us.push_back(static_cast<double>(t - prev) * 1e-3);
      prev = t;
    }
    span_s = static_cast<double>(t - start) * 1e-9;
  }
  pthread_setaffinity_np(pthread_self(), sizeof(old), &old);
  double late_us = 0, longest = 0;
  int over10 = 0, over50 = 0;
  for (double g : gaps_us) {
    late_us += std::max(0.0, g - 50.0);
    longest = std::max(longest, g);
    over10 += g > 10.0;
    over50 += g > 50.0;
  }
  state.counters["gaps_10us"] = over10;
  state.counters["gaps_50us"] = over50;
  state.counters["max_gap_us"] = longest;
  state.counters["late50_pct"] = span_s > 0 ? 100.0 * late_us * 1e-6 / span_s : 0.0;
}
BENCHMARK(BM_PlatformHiccups)
    ->ArgName("core")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace
}  // namespace alight::engine

BENCHMARK_MAIN();
