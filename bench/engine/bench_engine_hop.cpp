// One hop through the engine (source -> stage -> sink, each on its own pinned thread) and
// the cost of one trace event.
//
//   build/bench/engine/bench_engine_hop --benchmark_repetitions=5 \
//       --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cstdio>

#include "alight/engine/runtime.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

// Latency of a frame from the source's emission to the end of the sink's call, with the
// threads asleep between frames (the realistic case at a camera's rate): this includes the
// futex wake-ups of two threads. Reported as p50/p99 counters in microseconds.
void BM_OneHopLatency(benchmark::State& state) {
  const bool pinned = state.range(0) != 0;
  const double spin_us = static_cast<double>(state.range(1));
  double p50 = 0, p99 = 0, frames = 0;
  for (auto _ : state) {
    GraphSpec spec;
    auto src = std::make_unique<testing::CounterSource>();
    (void)src->configure({2000, 1.0});
    auto& s = spec.add_node("src", std::move(src));
    s.rate_hz = 2000;
    auto& w = spec.add_node("stage", std::make_unique<testing::BusyStage>());
    auto& k = spec.add_node("sink", std::make_unique<testing::SeqCheckSink>());
    if (pinned) {
      s.core = 0;
      w.core = 1;
      k.core = 0;
    }
    spec.connect("src.out", "stage.in", 4);
    spec.connect("stage.out", "sink.in", 4);
    StageRegistry r;
    std::unique_ptr<Graph> g;
    if (!Graph::build(std::move(spec), r, &g).is_ok()) state.SkipWithError("build failed");
    Runtime rt(*g);
    RunOptions o;
    o.quiet = true;
    o.idle_spin_us = spin_us;
    if (!rt.run(o).is_ok()) state.SkipWithError("run failed");
    p50 = rt.summary().e2e_p50_ms * 1e3;
    p99 = rt.summary().e2e_p99_ms * 1e3;
    frames = static_cast<double>(rt.summary().e2e_count);
  }
  state.counters["p50_us"] = p50;
  state.counters["p99_us"] = p99;
  state.counters["frames"] = frames;
}
// Args: pinned (1/0), idle spin in microseconds before sleeping.
BENCHMARK(BM_OneHopLatency)
    ->Args({1, 0})
    ->Args({0, 0})
    ->Args({1, 50})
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

}  // namespace
}  // namespace alight::engine

BENCHMARK_MAIN();
