// Feedback through delayed edges: a plant (a source driven by commands) and a controller
// that closes the loop one frame late. In deterministic replay the plant's trajectory is
// exactly what a model of the loop predicts, in any thread layout, even when a stage in the
// loop swallows frames; a cycle without a delay stays an error.
#include <gtest/gtest.h>

#include <vector>

#include "alight/engine/runtime.hpp"
#include "alight/engine/testing_stages.hpp"

namespace alight::engine {
namespace {

using testing::Tick;

constexpr std::int64_t kTarget = 1000;

// A first-order plant: x += the command it received (none before the loop closes).
class Plant final : public Stage {
 public:
  explicit Plant(std::int64_t frames) : frames_(frames) {}
  Status process(Context&) override {
    if (emitted_ == frames_) return Status(StatusCode::kEndOfStream, "");
    if (command.has()) {
      x_ += command.get().value;
      ++commands_seen;
    }
    auto m = out.acquire();
    if (!m) return Status(StatusCode::kResourceExhausted, "pool");
    m->value = x_;
    out.publish(std::move(m));
    trajectory[static_cast<std::size_t>(emitted_++)] = x_;
    return Status::ok();
  }
  Status start(StartContext&) override {
    trajectory.assign(static_cast<std::size_t>(frames_), -1);
    return Status::ok();
  }
  Input<Tick> command{this, "command", PortRequirement::kOptional};
  Output<Tick> out{this, "out"};
  std::vector<std::int64_t> trajectory;
  std::int64_t commands_seen = 0;

 private:
  std::int64_t frames_, emitted_ = 0, x_ = 0;
};

// Passes frames on, except every `swallow_every`-th, for which it publishes nothing.
class Gate final : public Stage {
 public:
  explicit Gate(std::int64_t swallow_every) : every_(swallow_every) {}
  Status process(Context& ctx) override {
    const auto seq = static_cast<std::int64_t>(ctx.seq());
    if (every_ > 0 && seq % every_ == every_ - 1) return Status::ok();
    auto m = out.acquire();
    if (!m) return Status(StatusCode::kResourceExhausted, "pool");
    m->value = in.get().value;
    out.publish(std::move(m));
    return Status::ok();
  }
  Input<Tick> in{this, "in"};
  Output<Tick> out{this, "out"};

 private:
  std::int64_t every_;
};

// Proportional control towards kTarget: command = (target - x) / 2.
class Controller final : public Stage {
 public:
  Status process(Context&) override {
    auto m = command.acquire();
    if (!m) return Status(StatusCode::kResourceExhausted, "pool");
    m->value = (kTarget - state.get().value) / 2;
    command.publish(std::move(m));
    return Status::ok();
  }
  Input<Tick> state{this, "state"};
  Output<Tick> command{this, "command"};
};

struct Loop {
  std::unique_ptr<Graph> graph;
  Plant* plant = nullptr;
};

Loop make_loop(std::int64_t frames, int delay, std::int64_t swallow_every, bool one_group) {
  GraphSpec spec;
  auto plant = std::make_unique<Plant>(frames);
  Loop loop;
  loop.plant = plant.get();
  spec.add_node("plant", std::move(plant)).thread = one_group ? "all" : "plant";
  spec.add_node("gate", std::make_unique<Gate>(swallow_every)).thread = one_group ? "all" : "gate";
  spec.add_node("ctrl", std::make_unique<Controller>()).thread = one_group ? "all" : "ctrl";
  spec.connect("plant.out", "gate.in", 2, Overflow::kBlock);
  spec.connect("gate.out", "ctrl.state", 2, Overflow::kBlock);
  spec.connect("ctrl.command", "plant.command", static_cast<std::size_t>(delay) + 1,
               Overflow::kDropOldest, delay);
  const Status s = Graph::build(std::move(spec), StageRegistry(), &loop.graph);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return loop;
}

// What the loop must do: frame n sees the newest command of a frame <= n - delay that it has
// not seen yet (commands of swallowed frames do not exist).
std::vector<std::int64_t> model(std::int64_t frames, int delay, std::int64_t swallow_every) {
  std::vector<std::int64_t> x(static_cast<std::size_t>(frames));
  std::vector<bool> has_cmd(static_cast<std::size_t>(frames));
  std::vector<std::int64_t> cmd(static_cast<std::size_t>(frames));
  std::int64_t cur = 0, seen = -1;
  for (std::int64_t n = 0; n < frames; ++n) {
    std::int64_t newest = -1;
    for (std::int64_t k = seen + 1; k <= n - delay; ++k)
      if (has_cmd[static_cast<std::size_t>(k)]) newest = k;
    if (newest >= 0) {
      cur += cmd[static_cast<std::size_t>(newest)];
      seen = newest;
    }
    x[static_cast<std::size_t>(n)] = cur;
    const bool swallowed = swallow_every > 0 && n % swallow_every == swallow_every - 1;
    has_cmd[static_cast<std::size_t>(n)] = !swallowed;
    cmd[static_cast<std::size_t>(n)] = (kTarget - cur) / 2;
  }
  return x;
}

struct Outcome {
  std::vector<std::int64_t> trajectory;
  std::uint64_t digest = 0;
};

Outcome run_deterministic(std::int64_t frames, int delay, std::int64_t swallow, bool one_group,
                          bool single_thread) {
  Loop loop = make_loop(frames, delay, swallow, one_group);
  Runtime rt(*loop.graph);
  RunOptions o;
  o.quiet = true;
  o.deterministic = true;
  o.single_thread = single_thread;
  EXPECT_TRUE(rt.run(o).is_ok());
  return {loop.plant->trajectory, rt.summary().digest};
}

TEST(Feedback, DeterministicLoopFollowsItsModelInEveryLayout) {
  for (int delay : {1, 2, 3}) {
    const auto expected = model(200, delay, 0);
    const Outcome threads = run_deterministic(200, delay, 0, false, false);
    const Outcome grouped = run_deterministic(200, delay, 0, true, false);
    const Outcome single = run_deterministic(200, delay, 0, false, true);
    EXPECT_EQ(threads.trajectory, expected) << "delay " << delay;
    EXPECT_EQ(grouped.trajectory, expected) << "delay " << delay;
    EXPECT_EQ(single.trajectory, expected) << "delay " << delay;
    EXPECT_NE(threads.digest, 0u);
    EXPECT_EQ(threads.digest, grouped.digest);
    EXPECT_EQ(threads.digest, single.digest);
    // The loop does close: the plant reaches its target.
    EXPECT_GT(expected.back(), kTarget - 5);
  }
  // A different delay is a different loop.
  EXPECT_NE(run_deterministic(200, 1, 0, false, false).digest,
            run_deterministic(200, 2, 0, false, false).digest);
}

TEST(Feedback, FramesSwallowedInsideTheLoopDoNotStallReplay) {
  // The gate sends nothing for every 4th frame: the plant, waiting for the controller's
  // command of that frame, must learn that none will come.
  for (int delay : {1, 2}) {
    const auto expected = model(120, delay, 4);
    EXPECT_EQ(run_deterministic(120, delay, 4, false, false).trajectory, expected);
    EXPECT_EQ(run_deterministic(120, delay, 4, false, true).trajectory, expected);
  }
}

TEST(Feedback, LiveLoopTakesTheNewestCommand) {
  Loop loop = make_loop(300, 1, 0, false);
  Runtime rt(*loop.graph);
  RunOptions o;
  o.quiet = true;
  ASSERT_TRUE(rt.run(o).is_ok());
  EXPECT_GT(loop.plant->commands_seen, 0);
  EXPECT_EQ(rt.summary().frames, 300u);
}

StageRegistry testing_registry() {
  StageRegistry r;
  testing::register_testing_stages(r);
  return r;
}

Status build_yaml(const std::string& yaml) {
  GraphSpec spec;
  ALIGHT_RETURN_IF_ERROR(parse_graph(yaml, "loop.yaml", &spec));
  std::unique_ptr<Graph> g;
  return Graph::build(std::move(spec), testing_registry(), &g);
}

constexpr const char* kJoinLoop = R"(
nodes:
  - {name: src, stage: counter_source, params: {count: 50}}
  - {name: j, stage: join}
  - {name: b, stage: busy}
  - {name: sink, stage: seq_check}
edges:
  - {from: src.out, to: j.a}
  - {from: j.out, to: b.in}
  - {from: j.out, to: sink.in}
)";

TEST(Feedback, ACycleNeedsADelayAndNamesItsEdge) {
  const std::string base = kJoinLoop;
  const Status no_delay = build_yaml(base + "  - {from: b.out, to: j.b}\n");
  ASSERT_FALSE(no_delay.is_ok());
  const std::string e = no_delay.message();
  EXPECT_NE(e.find("cycle"), std::string::npos) << e;
  EXPECT_NE(e.find("loop.yaml:"), std::string::npos) << e;
  EXPECT_EQ(e.find("loop.yaml:0"), std::string::npos) << e;  // a real line
  EXPECT_NE(e.find("delay"), std::string::npos) << e;
  EXPECT_TRUE(build_yaml(base + "  - {from: b.out, to: j.b, delay: 1}\n").is_ok());
}

TEST(Feedback, DelayedEdgesAreValidated) {
  const std::string base = kJoinLoop;
  // Into a required input.
  Status s = build_yaml(base + "  - {from: b.out, to: sink.in, delay: 1}\n");
  EXPECT_FALSE(s.is_ok());
  s = build_yaml(R"(
nodes:
  - {name: src, stage: counter_source}
  - {name: b, stage: busy}
  - {name: c, stage: busy}
edges:
  - {from: src.out, to: b.in}
  - {from: b.out, to: c.in, delay: 1}
)");
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("optional input"), std::string::npos) << s.message();
  // Too small to hold the frames in flight.
  s = build_yaml(base + "  - {from: b.out, to: j.b, delay: 3, capacity: 2}\n");
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("capacity"), std::string::npos) << s.message();
  // Out of range.
  s = build_yaml(base + "  - {from: b.out, to: j.b, delay: -1}\n");
  EXPECT_FALSE(s.is_ok());
}

TEST(Feedback, ASourceTakesInputOnlyOverADelayedEdge) {
  GraphSpec spec;
  spec.add_node("plant", std::make_unique<Plant>(10));
  spec.add_node("src", "counter_source");
  spec.connect("src.out", "plant.command");
  spec.add_node("sink", "seq_check");
  spec.connect("plant.out", "sink.in");
  std::unique_ptr<Graph> g;
  const Status s = Graph::build(std::move(spec), testing_registry(), &g);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("source"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace alight::engine
