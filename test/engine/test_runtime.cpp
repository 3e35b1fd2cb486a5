// The scheduler end to end with the generic testing stages. No assertion depends on how fast
// this machine is, except as loose upper bounds that load cannot break.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "alight/engine/alloc_counter.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

using testing::BusyStage;
using testing::CounterSource;
using testing::SeqCheckSink;

StageRegistry registry() {
  StageRegistry r;
  testing::register_testing_stages(r);
  return r;
}

std::unique_ptr<Graph> build(const std::string& yaml) {
  GraphSpec spec;
  Status s = parse_graph(yaml, "test.yaml", &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  std::unique_ptr<Graph> g;
  s = Graph::build(std::move(spec), registry(), &g);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return g;
}

SeqCheckSink& sink(Graph& g, const char* name = "sink") {
  return *static_cast<SeqCheckSink*>(g.find(name)->stage.get());
}

const NodeSummary& node(const RunSummary& r, const std::string& name) {
  for (const auto& n : r.nodes)
    if (n.name == name) return n;
  static NodeSummary none;
  ADD_FAILURE() << "no node " << name;
  return none;
}

RunOptions quiet() {
  RunOptions o;
  o.quiet = true;
  return o;
}

TEST(Runtime, RunsToEndOfStreamWithoutLoss) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 500}}
  - {name: work, stage: busy}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: work.in, capacity: 4, overflow: block}
  - {from: work.out, to: sink.in, capacity: 4, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(sink(*g).received, 500);
  EXPECT_EQ(sink(*g).gaps, 0);
  EXPECT_EQ(sink(*g).reordered, 0);
  EXPECT_EQ(sink(*g).value_sum, 499 * 500 / 2);
  EXPECT_EQ(rt.summary().frames, 500u);
  EXPECT_EQ(rt.summary().e2e_count, 500u);
}

TEST(Runtime, FixedRateNeverBunchesTicks) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 0}, rate_hz: 500}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: sink.in}
)");
  Runtime rt(*g);
  RunOptions o = quiet();
  o.duration_s = 0.4;
  ASSERT_TRUE(rt.run(o).is_ok());
  const auto& s = node(rt.summary(), "src");
  const double wall = rt.summary().wall_s;
  // Emitting more than rate x time would mean late ticks were bunched up.
  EXPECT_LE(static_cast<double>(rt.summary().frames), 500.0 * wall + 2.0);
  // Every tick is accounted for: emitted or counted as missed.
  EXPECT_GE(static_cast<double>(rt.summary().frames + s.missed_ticks), 500.0 * 0.4 * 0.5);
}

TEST(Runtime, DeadlineMissesAreCounted) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 12}}
  - {name: slow, stage: busy, params: {cost_us: 3000}, deadline_ms: 1}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: slow.in, overflow: block}
  - {from: slow.out, to: sink.in, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(node(rt.summary(), "slow").calls, 12u);
  EXPECT_EQ(node(rt.summary(), "slow").deadline_misses, 12u);
  EXPECT_EQ(sink(*g).received, 12);
}

TEST(Runtime, SkipNextDropsTheFollowingInput) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 12}}
  - {name: slow, stage: busy, params: {cost_us: 3000}, deadline_ms: 1, on_miss: skip_next}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: slow.in, overflow: block}
  - {from: slow.out, to: sink.in, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(node(rt.summary(), "slow").calls, 6u);
  EXPECT_EQ(node(rt.summary(), "slow").skipped, 6u);
  EXPECT_EQ(sink(*g).received, 6);
  EXPECT_EQ(sink(*g).gaps, 5);  // seq 1, 3, 5, 7, 9 between received frames; 11 after the last
}

TEST(Runtime, DegradeTellsTheStage) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 20}}
  - {name: slow, stage: busy, params: {cost_us: 3000, degraded_cost_us: 0}, deadline_ms: 1, on_miss: degrade}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: slow.in, overflow: block}
  - {from: slow.out, to: sink.in, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  const auto& s = node(rt.summary(), "slow");
  EXPECT_GE(s.degraded_calls, 8u);  // told after the first miss, for the recovery window
  EXPECT_LT(s.deadline_misses, 20u);
  EXPECT_EQ(sink(*g).received, 20);
}

TEST(Runtime, WatchdogReportsAStuckStage) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 6}}
  - {name: slow, stage: busy, params: {stall_at: 2, stall_ms: 80}, deadline_ms: 2}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: slow.in, overflow: block}
  - {from: slow.out, to: sink.in, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_GE(node(rt.summary(), "slow").stuck_reports, 1u);
  bool warned = false;
  for (const auto& w : rt.summary().warnings) warned |= w.find("watchdog") != std::string::npos;
  EXPECT_TRUE(warned);
}

const char* kDiamond = R"(name: diamond
clock: replay
nodes:
  - {name: src, stage: counter_source, params: {count: 400}}
  - {name: left, stage: busy, params: {cost_us: 5}}
  - {name: right, stage: busy, params: {cost_us: 20}}
  - {name: join, stage: join}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: left.in, capacity: 2}
  - {from: src.out, to: right.in, capacity: 2}
  - {from: left.out, to: join.a, capacity: 2}
  - {from: right.out, to: join.b, capacity: 2}
  - {from: join.out, to: sink.in, capacity: 2}
)";

std::uint64_t deterministic_digest(bool single_thread, std::int64_t* received) {
  auto g = build(kDiamond);
  Runtime rt(*g);
  RunOptions o = quiet();
  o.deterministic = true;
  o.single_thread = single_thread;
  EXPECT_TRUE(rt.run(o).is_ok());
  for (const auto& e : rt.summary().edges) {
    EXPECT_EQ(e.dropped_overflow, 0u) << e.label;
    EXPECT_EQ(e.dropped_unmatched, 0u) << e.label;
  }
  *received = sink(*g).received;
  EXPECT_EQ(sink(*g).value_sum, 2 * (399 * 400 / 2));  // every join saw its optional input
  return rt.summary().digest;
}

TEST(Runtime, DeterministicDigestIsIndependentOfThreadLayout) {
  std::int64_t a = 0, b = 0, c = 0;
  const auto per_stage = deterministic_digest(false, &a);
  const auto again = deterministic_digest(false, &b);
  const auto one_thread = deterministic_digest(true, &c);
  EXPECT_NE(per_stage, 0u);
  EXPECT_EQ(per_stage, again);
  EXPECT_EQ(per_stage, one_thread);
  EXPECT_EQ(a, 400);
  EXPECT_EQ(c, 400);
}

TEST(Runtime, DigestChangesWithTheData) {
  std::int64_t n = 0;
  const auto base = deterministic_digest(true, &n);
  GraphSpec spec;
  ASSERT_TRUE(parse_graph(kDiamond, "d.yaml", &spec).is_ok());
  ASSERT_TRUE(apply_param_override(spec, "src.count=399").is_ok());
  std::unique_ptr<Graph> g;
  ASSERT_TRUE(Graph::build(std::move(spec), registry(), &g).is_ok());
  Runtime rt(*g);
  RunOptions o = quiet();
  o.deterministic = true;
  ASSERT_TRUE(rt.run(o).is_ok());
  EXPECT_NE(rt.summary().digest, base);
}

TEST(Runtime, DeterministicModeCountsMissesButIgnoresTheirPolicies) {
  std::int64_t n = 0;
  const auto base = deterministic_digest(false, &n);
  std::string yaml = kDiamond;
  const std::string left = "{name: left, stage: busy, params: {cost_us: 5}}";
  yaml.replace(yaml.find(left), left.size(),
               "{name: left, stage: busy, params: {cost_us: 50}, deadline_ms: 0.001, "
               "on_miss: skip_next}");
  auto g = build(yaml);
  Runtime rt(*g);
  RunOptions o = quiet();
  o.deterministic = true;
  ASSERT_TRUE(rt.run(o).is_ok());
  EXPECT_EQ(node(rt.summary(), "left").deadline_misses, 400u);
  EXPECT_EQ(node(rt.summary(), "left").skipped, 0u);
  EXPECT_EQ(rt.summary().digest, base);
}

// A stage that allocates on every call, to show the allocation check can fail.
// Allocates once per call, through operator new (a std::vector) or through the C allocator
// (as OpenCV's cv::fastMalloc and C libraries do), and frees it again; or (kGrowing) keeps
// every block, as a leaking or growing stage does.
enum class Allocates { kNo, kOperatorNew, kMalloc, kGrowing };

class AllocatingStage final : public Stage {
 public:
  struct Config {};
  explicit AllocatingStage(Allocates how) : how_(how) { kept_.reserve(4096); }
  ~AllocatingStage() override {
    for (void* p : kept_) std::free(p);
  }
  static void declare(ParamTable<Config>&) {}
  Status configure(const Config&) { return Status::ok(); }
  Status process(Context&) override {
    int extra = 0;
    if (how_ == Allocates::kMalloc) {
      // Through a volatile pointer, so the compiler cannot drop the malloc/free pair.
      void* volatile p = std::malloc(64);
      extra = p != nullptr ? 0 : 1;
      std::free(p);
    } else if (how_ == Allocates::kGrowing) {
      void* p = std::malloc(64);
      extra = p != nullptr ? 0 : 1;
      if (kept_.size() < kept_.capacity())
        kept_.push_back(p);
      else
        std::free(p);
    } else {
      std::vector<int> v(16, 1);
      extra = v[3] - 1;
    }
    auto m = out.acquire();
    m->value = in.get().value + extra;
    out.publish(std::move(m));
    return Status::ok();
  }
  Input<testing::Tick> in{this, "in"};
  Output<testing::Tick> out{this, "out"};

 private:
  Allocates how_;
  std::vector<void*> kept_;
};

RunSummary run_for_allocations(Allocates allocate, bool rt_heap) {
  GraphSpec spec;
  auto src = std::make_unique<CounterSource>();
  EXPECT_TRUE(src->configure({3000, 1.0}).is_ok());
  spec.add_node("src", std::move(src));
  if (allocate != Allocates::kNo)
    spec.add_node("work", std::make_unique<AllocatingStage>(allocate));
  else
    spec.add_node("work", std::make_unique<BusyStage>());
  spec.add_node("sink", std::make_unique<SeqCheckSink>());
  spec.connect("src.out", "work.in", 8, Overflow::kBlock);
  spec.connect("work.out", "sink.in", 8, Overflow::kBlock);
  std::unique_ptr<Graph> g;
  EXPECT_TRUE(Graph::build(std::move(spec), registry(), &g).is_ok());
  Runtime rt(*g);
  RunOptions o = quiet();
  o.warmup_frames = 100;
  o.rt_heap = rt_heap;
  EXPECT_TRUE(rt.run(o).is_ok());
  return rt.summary();
}

const NodeSummary& node_named(const RunSummary& r, const std::string& name) {
  for (const auto& n : r.nodes)
    if (n.name == name) return n;
  ADD_FAILURE() << "no node " << name;
  return r.nodes.front();
}

TEST(Runtime, ZeroHeapAllocationsInSteadyState) {
  const RunSummary r = run_for_allocations(Allocates::kNo, false);
  ASSERT_TRUE(r.alloc_counted);
  ASSERT_TRUE(r.warmed_up);
  EXPECT_EQ(r.allocs_in_process_after_warmup, 0u);
  EXPECT_EQ(r.frames, 3000u);
}

TEST(Runtime, AllocationCheckCatchesAnAllocatingStage) {
  const RunSummary r = run_for_allocations(Allocates::kOperatorNew, false);
  ASSERT_TRUE(r.warmed_up);
  EXPECT_GE(r.allocs_in_process_after_warmup, 2800u);
  EXPECT_GE(node_named(r, "work").allocs_after_warmup, 2800u);
  EXPECT_FALSE(r.rt_heap_on);
}

// OpenCV and C libraries allocate with malloc, not operator new: the counter must see those
// too. Sanitizer builds keep their own malloc and count operator new only.
TEST(Runtime, AllocationCheckSeesTheCAllocator) {
  if (kSanitizerBuild) GTEST_SKIP() << "sanitizer build: the C allocator belongs to the sanitizer";
  const RunSummary r = run_for_allocations(Allocates::kMalloc, false);
  ASSERT_TRUE(r.warmed_up);
  EXPECT_GE(r.allocs_in_process_after_warmup, 2800u);
}

// With the real-time heap (the default), a stage that frees what it allocates gets the same
// block back every call: no heap allocation after warm-up, and each request is counted as a
// reuse, per stage and for the run.
TEST(Runtime, RealTimeHeapServesRepeatingAllocationsWithoutTheHeap) {
  if (kSanitizerBuild) GTEST_SKIP() << "sanitizer build: no real-time heap";
  for (Allocates how : {Allocates::kMalloc, Allocates::kOperatorNew}) {
    const RunSummary r = run_for_allocations(how, true);
    ASSERT_TRUE(r.warmed_up);
    EXPECT_TRUE(r.rt_heap_on);
    EXPECT_EQ(r.allocs_in_process_after_warmup, 0u);
    EXPECT_EQ(node_named(r, "work").allocs_after_warmup, 0u);
    EXPECT_GE(node_named(r, "work").rt_heap_reuses_after_warmup, 2800u);
    EXPECT_GE(r.rt_heap_reuses_after_warmup, 2800u);
    EXPECT_GT(r.rt_heap_bytes, 0u);
  }
}

// The heap does not hide a stage that keeps what it allocates: each new block is counted.
TEST(Runtime, AllocationCheckCatchesAGrowingStageDespiteTheRealTimeHeap) {
  if (kSanitizerBuild) GTEST_SKIP() << "sanitizer build: the C allocator belongs to the sanitizer";
  const RunSummary r = run_for_allocations(Allocates::kGrowing, true);
  ASSERT_TRUE(r.warmed_up);
  EXPECT_GE(r.allocs_in_process_after_warmup, 2800u);
  EXPECT_GE(node_named(r, "work").allocs_after_warmup, 2800u);
}

TEST(Runtime, TraceIsValidJsonWithPairedEvents) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 300}}
  - {name: work, stage: busy, params: {cost_us: 10}}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: work.in, overflow: block}
  - {from: work.out, to: sink.in, overflow: block}
)");
  const std::string path = ::testing::TempDir() + "/alight_trace_test.json";
  Runtime rt(*g);
  RunOptions o = quiet();
  o.trace_path = path;
  ASSERT_TRUE(rt.run(o).is_ok());
  std::ifstream in(path);
  const auto doc = nlohmann::json::parse(in);  // throws (fails) on malformed JSON
  std::map<int, int> depth;
  int begins = 0, flows_started = 0, thread_names = 0;
  for (const auto& e : doc["traceEvents"]) {
    const std::string ph = e["ph"];
    if (ph == "B") {
      ++depth[e["tid"].get<int>()];
      ++begins;
    }
    if (ph == "E") {
      EXPECT_GT(depth[e["tid"].get<int>()], 0);
      --depth[e["tid"].get<int>()];
    }
    if (ph == "s") ++flows_started;
    if (ph == "M") ++thread_names;
  }
  for (auto& [tid, d] : depth) EXPECT_EQ(d, 0) << "tid " << tid;
  EXPECT_EQ(begins, 301 + 300 + 300);  // the source's last call returns end of stream
  EXPECT_EQ(flows_started, 301);
  EXPECT_EQ(thread_names, 3);
  std::remove(path.c_str());
}

RunSummary run_overflow(const char* policy, SeqCheckSink** out_sink, std::unique_ptr<Graph>* keep) {
  char yaml[600];
  std::snprintf(yaml, sizeof(yaml), R"(nodes:
  - {name: src, stage: counter_source, params: {count: 300}}
  - {name: slow, stage: busy, params: {cost_us: 200}}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: slow.in, capacity: 2, overflow: %s}
  - {from: slow.out, to: sink.in, capacity: 64, overflow: block}
)",
                policy);
  *keep = build(yaml);
  Runtime rt(**keep);
  EXPECT_TRUE(rt.run(quiet()).is_ok());
  *out_sink = &sink(**keep);
  return rt.summary();
}

TEST(Runtime, OverflowPolicies) {
  std::unique_ptr<Graph> g;
  SeqCheckSink* s = nullptr;
  // An unthrottled source into a 200 us stage through a 2-slot edge must overflow.
  RunSummary r = run_overflow("drop_oldest", &s, &g);
  EXPECT_GT(r.edges[0].dropped_overflow, 0u);
  EXPECT_EQ(static_cast<std::uint64_t>(s->received) + r.edges[0].dropped_overflow, 300u);
  EXPECT_EQ(s->last_seq, 299);  // the newest frame always survives drop_oldest
  EXPECT_EQ(s->reordered, 0);

  r = run_overflow("drop_newest", &s, &g);
  EXPECT_GT(r.edges[0].dropped_overflow, 0u);
  EXPECT_EQ(static_cast<std::uint64_t>(s->received) + r.edges[0].dropped_overflow, 300u);
  EXPECT_EQ(s->reordered, 0);

  r = run_overflow("block", &s, &g);
  EXPECT_EQ(r.edges[0].dropped_overflow, 0u);
  EXPECT_EQ(s->received, 300);
  EXPECT_EQ(s->gaps, 0);
}

class FailingStart final : public Stage {
 public:
  Status start(StartContext&) override {
    return Status(StatusCode::kNotFound, "model.onnx: no such file");
  }
  Status process(Context&) override { return Status::ok(); }
  Input<testing::Tick> in{this, "in"};
};

TEST(Runtime, StartFailureStopsTheGraphWithItsError) {
  GraphSpec spec;
  spec.add_node("src", std::make_unique<CounterSource>());
  spec.add_node("bad", std::make_unique<FailingStart>());
  spec.connect("src.out", "bad.in");
  std::unique_ptr<Graph> g;
  ASSERT_TRUE(Graph::build(std::move(spec), registry(), &g).is_ok());
  Runtime rt(*g);
  Status s = rt.run(quiet());
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("bad"), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("model.onnx"), std::string::npos) << s.message();
}

TEST(Runtime, FailedProcessIsCountedAndTheGraphGoesOn) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 50}}
  - {name: flaky, stage: busy, params: {fail_every: 5}}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: flaky.in, overflow: block}
  - {from: flaky.out, to: sink.in, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(node(rt.summary(), "flaky").failures, 10u);
  EXPECT_NE(node(rt.summary(), "flaky").first_error.find("injected failure"), std::string::npos);
  EXPECT_EQ(sink(*g).received, 40);
}

TEST(Runtime, ExternalStopDrainsAndReturns) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 0}, rate_hz: 1000}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: sink.in, overflow: block}
)");
  std::atomic<bool> stop{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    stop.store(true);
  });
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet(), &stop).is_ok());
  stopper.join();
  EXPECT_TRUE(rt.summary().stopped_by_signal);
  EXPECT_EQ(static_cast<std::uint64_t>(sink(*g).received), rt.summary().frames);
}

// The low-latency layout of docs/benchmarks.md: the source alone, stage and sink one thread
// group that sleeps between frames and spins around the predicted arrival. Whatever the
// timing, every frame arrives, in order (drops are impossible with block edges).
TEST(Runtime, PredictedIdleSpinDeliversEveryFrame) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 300}, rate_hz: 1000}
  - {name: work, stage: busy, thread: consumers, idle_spin_us: 200, idle_spin_mode: predicted}
  - {name: sink, stage: seq_check, thread: consumers}
edges:
  - {from: src.out, to: work.in, capacity: 4, overflow: block}
  - {from: work.out, to: sink.in, capacity: 4, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(sink(*g).received, 300);
  EXPECT_EQ(sink(*g).gaps, 0);
  EXPECT_EQ(sink(*g).reordered, 0);
  EXPECT_EQ(rt.summary().e2e_count, 300u);
}

// A consumer that never sleeps (a 1 s spin, 1000 periods): every frame arrives, the
// spin never times out while frames keep coming, and the summary reports the spinning thread.
TEST(Runtime, ANeverSleepingConsumerReportsItsSpin) {
  auto g = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 200}, rate_hz: 1000}
  - {name: work, stage: busy, thread: consumers, idle_spin_us: 1000000}
  - {name: sink, stage: seq_check, thread: consumers}
edges:
  - {from: src.out, to: work.in, capacity: 4, overflow: block}
  - {from: work.out, to: sink.in, capacity: 4, overflow: block}
)");
  Runtime rt(*g);
  ASSERT_TRUE(rt.run(quiet()).is_ok());
  EXPECT_EQ(sink(*g).received, 200);
  const ThreadSummary* consumers = nullptr;
  for (const auto& t : rt.summary().threads)
    if (t.name == "consumers") consumers = &t;
  ASSERT_NE(consumers, nullptr);
  EXPECT_GT(consumers->spin_s, 0.05);  // ~0.2 s of frames, most of it spent waiting
  EXPECT_EQ(consumers->spin_timeouts, 0u);
  EXPECT_NE(rt.summary().to_json().find("spin_stalls_over_50us"), std::string::npos);
  EXPECT_NE(rt.summary().to_table().find("thread consumers spun"), std::string::npos);
}

}  // namespace
}  // namespace alight::engine
