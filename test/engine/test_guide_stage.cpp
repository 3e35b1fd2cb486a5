// The stage that docs/guide.md ("Writing a stage") walks through, built and run here so that
// the guide's code compiles and does what it says: ports, Config and ParamTable, start() that
// reserves, a process() that allocates nothing, a degraded mode, registration and a graph.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "alight/engine/runtime.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

using testing::Tick;

// window_mean — the mean of the last `window` values of its input.
//   inputs:  in (Tick)   outputs: out (Tick: the mean, rounded toward zero)
//   params:  window (frames, default 4, range [1, 1024])
//   degrade: publishes the newest value unaveraged
//   memory:  the window's ring, made in start(); process() allocates nothing
//   example: {name: mean, stage: window_mean, params: {window: 8}, deadline_ms: 1,
//             on_miss: degrade}
class WindowMeanStage final : public Stage {
 public:
  struct Config {
    int window = 4;
  };
  static void declare(ParamTable<Config>& t) {
    t.add("window", &Config::window, "frames", "values averaged", 1, 1024);
  }
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status start(StartContext&) override {
    ring_.assign(static_cast<std::size_t>(config_.window), 0);  // may allocate: start()
    return Status::ok();
  }
  Status process(Context& ctx) override {
    const std::int64_t v = in.get().value;
    sum_ += v - ring_[next_];
    ring_[next_] = v;
    next_ = (next_ + 1) % ring_.size();
    filled_ = std::min(filled_ + 1, ring_.size());
    auto m = out.acquire();  // a pooled message: no allocation
    if (!m) return Status(StatusCode::kResourceExhausted, "window_mean: pool exhausted");
    m->value = ctx.degraded() ? v : sum_ / static_cast<std::int64_t>(filled_);
    out.publish(std::move(m));
    return Status::ok();
  }
  bool can_degrade() const override { return true; }

  Input<Tick> in{this, "in"};
  Output<Tick> out{this, "out"};

 private:
  Config config_;
  std::vector<std::int64_t> ring_;
  std::size_t next_ = 0, filled_ = 0;
  std::int64_t sum_ = 0;
};

StageRegistry registry() {
  StageRegistry r;
  testing::register_testing_stages(r);  // counter_source, seq_check
  r.add<WindowMeanStage>("window_mean", "the mean of the last `window` values");
  return r;
}

Status build(const std::string& yaml, std::unique_ptr<Graph>* g) {
  GraphSpec spec;
  ALIGHT_RETURN_IF_ERROR(parse_graph(yaml, "mean.yaml", &spec));
  return Graph::build(std::move(spec), registry(), g);
}

TEST(GuideStage, AveragesWithoutAllocatingInProcess) {
  std::unique_ptr<Graph> g;
  const Status s = build(R"(nodes:
  - {name: src, stage: counter_source, params: {count: 200}}
  - {name: mean, stage: window_mean, params: {window: 4}, deadline_ms: 1, on_miss: degrade}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: mean.in, capacity: 4, overflow: block}
  - {from: mean.out, to: sink.in, capacity: 4, overflow: block}
)",
                         &g);
  ASSERT_TRUE(s.is_ok()) << s.message();
  Runtime rt(*g);
  RunOptions o;
  o.deterministic = true;  // on_miss is not applied: every call averages
  o.quiet = true;
  ASSERT_TRUE(rt.run(o).is_ok());

  std::int64_t expected = 0;
  for (std::int64_t k = 0; k < 200; ++k) {
    const std::int64_t first = std::max<std::int64_t>(0, k - 3);
    std::int64_t sum = 0;
    for (std::int64_t j = first; j <= k; ++j) sum += j;
    expected += sum / (k - first + 1);
  }
  const auto& sink = *static_cast<testing::SeqCheckSink*>(g->find("sink")->stage.get());
  EXPECT_EQ(sink.received, 200);
  EXPECT_EQ(sink.value_sum, expected);

  const RunSummary& r = rt.summary();
  ASSERT_TRUE(r.alloc_counted);
  ASSERT_TRUE(r.warmed_up);
  bool seen = false;
  for (const auto& n : r.nodes) {
    if (n.name != "mean") continue;
    seen = true;
    EXPECT_EQ(n.allocs_after_warmup, 0u);
  }
  EXPECT_TRUE(seen);
}

TEST(GuideStage, ParametersAreCheckedWithFileAndLine) {
  std::unique_ptr<Graph> g;
  const Status s = build(R"(nodes:
  - {name: src, stage: counter_source}
  - {name: mean, stage: window_mean, params: {window: 0}}
edges:
  - {from: src.out, to: mean.in}
)",
                         &g);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("mean.yaml:3"), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("window"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace alight::engine
