// Throughput and round-trip latency of alight::engine::SpscQueue between two pinned threads,
// side by side with boost::lockfree::spsc_queue (the anchor) in the same run. Every queue does
// one push per element and one pop per element (ours: try_pop(T&), like Boost's pop(T&); and
// front() + pop(), the engine's path); no bulk operations on either side.
//
//   Throughput  the benchmark thread (core 0) pushes batches of kBatchItems ints, a consumer
//               thread (core 1) pops them; items_per_second counts transferred ints.
//   Transfer    the classic harness: fresh queue and threads, N ints pushed with a busy retry
//               and busy-popped, the whole transfer timed (manual time).
//   Latency     ping-pong: one int goes out through queue A and comes back through queue B;
//               the time per iteration is one round trip (two one-way hand-offs).
//
// Run: build-queue/bench/engine/bench_engine_queue --benchmark_repetitions=5
//        --benchmark_report_aggregates_only=true
// Both threads busy-spin, so the figures mean something only with two otherwise idle cores.
// On a shared machine, run it under `chrt -f 1` (SCHED_FIFO) so that other processes cannot
// preempt the two threads (the kernel's RT throttling still leaves others 5% of the CPU).
#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <boost/lockfree/policies.hpp>
#include <boost/lockfree/spsc_queue.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <thread>

#include <benchmark/benchmark.h>

#include "alight/engine/spsc_queue.hpp"

namespace {

constexpr int kProducerCore = 0;
constexpr int kConsumerCore = 1;
constexpr std::int64_t kBatchItems = 1 << 20;

// Pins the calling thread; on failure (fewer cores, a restricted cpuset) warns once per core
// and carries on unpinned, so the benchmark still runs, just noisier.
bool pin_this_thread(int core) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(core, &set);
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
  if (rc != 0) {
    static std::atomic<bool> warned[2] = {false, false};
    if (!warned[core & 1].exchange(true)) {
      std::fprintf(stderr, "warning: cannot pin to core %d (%s); running unpinned\n", core,
                   std::strerror(rc));
    }
    return false;
  }
  return true;
}

// Waits, yielding, until the helper thread has pinned itself. Without this, under SCHED_FIFO
// the helper can sit runnable behind a spinning benchmark thread on the same core forever.
void wait_until_started(const std::atomic<bool>& started) {
  while (!started.load(std::memory_order_acquire)) std::this_thread::yield();
}

// Restores the benchmark thread's original affinity when a benchmark ends.
class ScopedPin {
 public:
  explicit ScopedPin(int core) {
    have_saved_ = pthread_getaffinity_np(pthread_self(), sizeof(saved_), &saved_) == 0;
    pinned_ = pin_this_thread(core);
  }
  ~ScopedPin() {
    if (have_saved_) pthread_setaffinity_np(pthread_self(), sizeof(saved_), &saved_);
  }
  ScopedPin(const ScopedPin&) = delete;
  ScopedPin& operator=(const ScopedPin&) = delete;
  bool pinned() const { return pinned_; }

 private:
  cpu_set_t saved_{};
  bool have_saved_ = false;
  bool pinned_ = false;
};

// Uniform push/pop over the queues, so all run exactly the same benchmark code. AlightQueue
// pops with the fused try_pop(T&), the same operation as Boost's pop(T&);
// AlightFrontPopQueue pops with front() + pop(), the path the engine's consumers use.
struct AlightQueue {
  explicit AlightQueue(std::size_t capacity) : queue(capacity) {}
  bool push(int value) { return queue.try_push(value); }
  bool pop(int& value) { return queue.try_pop(value); }
  alight::engine::SpscQueue<int> queue;
};

struct AlightFrontPopQueue {
  explicit AlightFrontPopQueue(std::size_t capacity) : queue(capacity) {}
  bool push(int value) { return queue.try_push(value); }
  bool pop(int& value) {
    int* front = queue.front();
    if (front == nullptr) return false;
    value = *front;
    queue.pop();
    return true;
  }
  alight::engine::SpscQueue<int> queue;
};

struct BoostQueue {
  explicit BoostQueue(std::size_t capacity) : queue(capacity) {}
  bool push(int value) { return queue.push(value); }
  bool pop(int& value) { return queue.pop(value); }
  boost::lockfree::spsc_queue<int> queue;  // run-time capacity, like ours
};

// Boost's compile-time-capacity variant, which saves it a load of the size per operation.
template <std::size_t kCapacity>
struct BoostFixedQueue {
  explicit BoostFixedQueue(std::size_t) {}
  bool push(int value) { return queue.push(value); }
  bool pop(int& value) { return queue.pop(value); }
  boost::lockfree::spsc_queue<int, boost::lockfree::capacity<kCapacity>> queue;
};

// Flags the two threads share, each on its own cache line, so that polling them does not
// false-share with the queue or with the benchmark thread's stack.
struct alignas(alight::engine::kCacheLineBytes) SharedFlag {
  std::atomic<std::int64_t> value{0};
};

template <typename Queue>
void BM_Throughput(benchmark::State& state) {
  const auto capacity = static_cast<std::size_t>(state.range(0));
  auto queue_owner = std::make_unique<Queue>(capacity);
  auto batches_done = std::make_unique<SharedFlag>();
  auto stop = std::make_unique<SharedFlag>();
  std::atomic<bool> consumer_pinned{false};
  std::atomic<bool> started{false};

  // The consumer captures raw pointers by value: capturing the owners by reference would make
  // it read the benchmark thread's stack on every call.
  std::thread consumer([queue = queue_owner.get(), done = batches_done.get(), stop = stop.get(),
                        &consumer_pinned, &started] {
    consumer_pinned = pin_this_thread(kConsumerCore);
    started.store(true, std::memory_order_release);
    std::int64_t sum = 0;
    std::int64_t batches = 0;
    int value = 0;
    while (true) {
      std::int64_t received = 0;
      while (received < kBatchItems) {
        if (queue->pop(value)) {
          sum += value;
          ++received;
        } else if (stop->value.load(std::memory_order_relaxed) != 0) {
          benchmark::DoNotOptimize(sum);
          return;
        }
      }
      // One release per batch: the producer learns the batch has fully arrived.
      done->value.store(++batches, std::memory_order_release);
    }
  });

  ScopedPin pin(kProducerCore);
  wait_until_started(started);
  Queue* queue = queue_owner.get();
  std::int64_t batches = 0;
  for (auto _ : state) {
    for (std::int64_t i = 0; i < kBatchItems; ++i) {
      while (!queue->push(static_cast<int>(i))) {
      }
    }
    ++batches;
    while (batches_done->value.load(std::memory_order_acquire) != batches) {
    }
  }
  stop->value.store(1, std::memory_order_relaxed);
  consumer.join();

  state.SetItemsProcessed(state.iterations() * kBatchItems);
  state.SetLabel(pin.pinned() && consumer_pinned ? "pinned 0,1" : "unpinned");
}

// The classic two-thread transfer (the harness SPSC ring benchmarks usually quote): for each
// iteration a fresh queue and a fresh consumer thread; the producer pushes kTransferItems ints
// with a busy retry, the consumer busy-pops them and checks their order, and the time from the
// first push to the consumer's last pop is the iteration's (manual) time. Unlike BM_Throughput
// nothing is shared between iterations (no warm queue, no batch hand-shake).
constexpr std::int64_t kTransferItems = 1 << 22;

template <typename Queue>
void BM_ClassicTransfer(benchmark::State& state) {
  const auto capacity = static_cast<std::size_t>(state.range(0));
  bool all_pinned = true;
  for (auto _ : state) {
    auto queue_owner = std::make_unique<Queue>(capacity);
    Queue* queue = queue_owner.get();
    auto go = std::make_unique<SharedFlag>();
    auto done_ns = std::make_unique<SharedFlag>();
    std::atomic<bool> consumer_pinned{false};
    std::atomic<bool> started{false};
    std::thread consumer(
        [queue, go = go.get(), done_ns = done_ns.get(), &consumer_pinned, &started] {
          consumer_pinned = pin_this_thread(kConsumerCore);
          started.store(true, std::memory_order_release);
          while (go->value.load(std::memory_order_acquire) == 0) {
          }
          std::int64_t wrong = 0;
          int value = 0;
          for (std::int64_t i = 0; i < kTransferItems; ++i) {
            while (!queue->pop(value)) {
            }
            wrong += value != static_cast<int>(i);
          }
          const auto end = std::chrono::steady_clock::now().time_since_epoch();
          done_ns->value.store(wrong != 0 ? -1 : std::chrono::nanoseconds(end).count(),
                               std::memory_order_release);
        });
    ScopedPin pin(kProducerCore);
    wait_until_started(started);
    all_pinned = all_pinned && pin.pinned() && consumer_pinned;
    const auto start = std::chrono::steady_clock::now().time_since_epoch();
    go->value.store(1, std::memory_order_release);
    for (std::int64_t i = 0; i < kTransferItems; ++i) {
      while (!queue->push(static_cast<int>(i))) {
      }
    }
    consumer.join();
    const std::int64_t end_ns = done_ns->value.load(std::memory_order_acquire);
    if (end_ns < 0) state.SkipWithError("the consumer saw elements out of order");
    state.SetIterationTime(static_cast<double>(end_ns - std::chrono::nanoseconds(start).count()) *
                           1e-9);
  }
  state.SetItemsProcessed(state.iterations() * kTransferItems);
  state.SetLabel(all_pinned ? "pinned 0,1" : "unpinned");
}

template <typename Queue>
void BM_RoundTrip(benchmark::State& state) {
  const auto capacity = static_cast<std::size_t>(state.range(0));
  auto ping_owner = std::make_unique<Queue>(capacity);
  auto pong_owner = std::make_unique<Queue>(capacity);
  auto stop = std::make_unique<SharedFlag>();
  std::atomic<bool> echo_pinned{false};
  std::atomic<bool> started{false};

  std::thread echo([ping = ping_owner.get(), pong = pong_owner.get(), stop = stop.get(),
                    &echo_pinned, &started] {
    echo_pinned = pin_this_thread(kConsumerCore);
    started.store(true, std::memory_order_release);
    int value = 0;
    while (stop->value.load(std::memory_order_relaxed) == 0) {
      if (ping->pop(value)) {
        while (!pong->push(value)) {
        }
      }
    }
  });

  ScopedPin pin(kProducerCore);
  wait_until_started(started);
  Queue* ping = ping_owner.get();
  Queue* pong = pong_owner.get();
  int sent = 0;
  int value = 0;
  for (auto _ : state) {
    while (!ping->push(sent)) {
    }
    while (!pong->pop(value)) {
    }
    if (value != sent) state.SkipWithError("echo returned the wrong value");
    ++sent;
  }
  stop->value.store(1, std::memory_order_relaxed);
  echo.join();

  state.counters["round_trips_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(pin.pinned() && echo_pinned ? "pinned 0,1" : "unpinned");
}

// One thread pushes a burst then pops it: the bare per-operation cost, with no cross-core
// traffic. Measured in CPU time, so it stays meaningful on a loaded machine where the two-thread
// figures are dominated by the scheduler.
template <typename Queue>
void BM_SameThreadBurst(benchmark::State& state) {
  constexpr int kBurst = 512;
  auto queue = std::make_unique<Queue>(1024);
  std::int64_t sum = 0;
  int value = 0;
  for (auto _ : state) {
    for (int i = 0; i < kBurst; ++i) {
      if (!queue->push(i)) state.SkipWithError("push failed");
    }
    for (int i = 0; i < kBurst; ++i) {
      if (!queue->pop(value)) state.SkipWithError("pop failed");
      sum += value;
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * kBurst);
}

BENCHMARK_TEMPLATE(BM_SameThreadBurst, AlightQueue);
BENCHMARK_TEMPLATE(BM_SameThreadBurst, AlightFrontPopQueue);
BENCHMARK_TEMPLATE(BM_SameThreadBurst, BoostQueue);
BENCHMARK_TEMPLATE(BM_SameThreadBurst, BoostFixedQueue<1024>);

// Real time, not CPU time: the work happens on two threads, and the consumer's time would
// otherwise be invisible to the benchmark thread's CPU clock.
BENCHMARK_TEMPLATE(BM_Throughput, AlightQueue)->Arg(1024)->Arg(65536)->UseRealTime();
BENCHMARK_TEMPLATE(BM_Throughput, AlightFrontPopQueue)->Arg(1024)->Arg(65536)->UseRealTime();
BENCHMARK_TEMPLATE(BM_Throughput, BoostQueue)->Arg(1024)->Arg(65536)->UseRealTime();
BENCHMARK_TEMPLATE(BM_Throughput, BoostFixedQueue<1024>)->Arg(1024)->UseRealTime();
BENCHMARK_TEMPLATE(BM_Throughput, BoostFixedQueue<65536>)->Arg(65536)->UseRealTime();
BENCHMARK_TEMPLATE(BM_ClassicTransfer, AlightQueue)->Arg(1024)->Arg(65536)->UseManualTime();
BENCHMARK_TEMPLATE(BM_ClassicTransfer, AlightFrontPopQueue)->Arg(1024)->Arg(65536)->UseManualTime();
BENCHMARK_TEMPLATE(BM_ClassicTransfer, BoostQueue)->Arg(1024)->Arg(65536)->UseManualTime();
BENCHMARK_TEMPLATE(BM_RoundTrip, AlightQueue)->Arg(1024)->UseRealTime();
BENCHMARK_TEMPLATE(BM_RoundTrip, AlightFrontPopQueue)->Arg(1024)->UseRealTime();
BENCHMARK_TEMPLATE(BM_RoundTrip, BoostQueue)->Arg(1024)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
