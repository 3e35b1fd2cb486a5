// The real-time heap that serves allocations inside process(), against glibc's malloc, in the
// same run: one malloc/free pair of a given size, and a frame-like burst (1000 blocks of mixed
// sizes taken, then all given back, as cv::dnn does in one forward pass).
//
//   build/bench/engine/bench_rt_heap --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true
//
// Both run on a thread marked as inside process(); `rt:0` turns the heap off, so the very same
// calls go to glibc.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include "alight/engine/alloc_counter.hpp"

namespace {

struct InProcess {
  explicit InProcess(bool rt_heap) {
    alight::engine::alloc_use_rt_heap(rt_heap);
    alight::engine::alloc_mark_process(true);
  }
  ~InProcess() {
    alight::engine::alloc_mark_process(false);
    alight::engine::alloc_use_rt_heap(true);
  }
};

// Args: block size in bytes, real-time heap on (1) or off (0).
void BM_MallocFreePair(benchmark::State& state) {
  const auto size = static_cast<std::size_t>(state.range(0));
  InProcess in(state.range(1) != 0);
  for (auto _ : state) {
    void* p = std::malloc(size);
    benchmark::DoNotOptimize(p);
    static_cast<volatile char*>(p)[0] = 1;  // touch it, as a user does
    std::free(p);
  }
  state.SetLabel(state.range(1) ? "rt heap" : "glibc");
}
BENCHMARK(BM_MallocFreePair)
    ->ArgsProduct({{64, 4096, 256 << 10, 4 << 20}, {1, 0}})
    ->ArgNames({"bytes", "rt"});

// 1000 blocks, sizes log-uniform between 16 B and 1 MiB (fixed seed), all allocated and then
// all freed in reverse order: one "frame" per iteration.
void BM_FrameBurst(benchmark::State& state) {
  std::mt19937 rng(7);
  std::vector<std::size_t> sizes(1000);
  for (auto& s : sizes)
    s = static_cast<std::size_t>(16.0 * std::exp2(std::uniform_real_distribution<>(0, 16)(rng)));
  std::vector<void*> blocks(sizes.size());
  InProcess in(state.range(0) != 0);
  for (auto _ : state) {
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      blocks[i] = std::malloc(sizes[i]);
      static_cast<volatile char*>(blocks[i])[0] = 1;
    }
    for (std::size_t i = sizes.size(); i-- > 0;) std::free(blocks[i]);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * sizes.size()));
  state.SetLabel(state.range(0) ? "rt heap" : "glibc");
}
BENCHMARK(BM_FrameBurst)->Arg(1)->Arg(0)->ArgName("rt");

}  // namespace

BENCHMARK_MAIN();
