// Generic stages that exercise the engine without any vision code: a fixed-rate counter
// source, a busy stage with a configurable cost, a two-input join and a sink that checks
// sequence numbers. Used by the engine tests, the engine benchmarks and the test build of the
// CLI (alight_test_cli: test/tools/, test/tools/engine_demo.yaml); not in the product's
// stage catalogue.
#pragma once

#include <cstdint>

#include "alight/engine/digest.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/stage.hpp"

namespace alight::engine::testing {

// The payload: a counter value. Messages are one int64, so queue cost dominates.
struct Tick {
  std::int64_t value = 0;
};
inline void hash_value(Hasher& h, const Tick& t) {
  h.pod(t.value);
}

// counter_source — emits Tick{0..count-1}, then ends the stream.
//   outputs: out (Tick)
//   params:  count (frames, default 100; 0 = endless), stamp_period_ms (recorded-time step
//            between frames, default 10; the replay clock follows it)
class CounterSource final : public Stage {
 public:
  struct Config {
    std::int64_t count = 100;
    double stamp_period_ms = 10.0;
  };
  static void declare(ParamTable<Config>& t);
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(Context& ctx) override;

  Output<Tick> out{this, "out"};

 private:
  Config config_;
  std::int64_t next_ = 0;
};

// busy — passes its input on after spinning for cost_us (a stand-in for real work);
// degraded calls cost degraded_cost_us. `stall_at` makes one call last stall_ms (watchdog
// tests).
//   inputs: in (Tick)   outputs: out (Tick)
class BusyStage final : public Stage {
 public:
  struct Config {
    double cost_us = 0.0;
    double degraded_cost_us = 0.0;
    std::int64_t stall_at = -1;
    double stall_ms = 0.0;
    std::int64_t fail_every = 0;  // every Nth call returns an error (0 = never)
  };
  static void declare(ParamTable<Config>& t);
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(Context& ctx) override;
  bool can_degrade() const override { return true; }

  Input<Tick> in{this, "in"};
  Output<Tick> out{this, "out"};

 private:
  Config config_;
  std::int64_t calls_ = 0;
};

// join — adds the values of two inputs of the same frame; the second input is optional.
//   inputs: a (Tick), b (Tick, optional)   outputs: out (Tick)
class JoinStage final : public Stage {
 public:
  struct Config {};
  static void declare(ParamTable<Config>&) {}
  Status configure(const Config&) { return Status::ok(); }
  Status process(Context& ctx) override;

  Input<Tick> a{this, "a"};
  Input<Tick> b{this, "b", PortRequirement::kOptional};
  Output<Tick> out{this, "out"};
};

// seq_check — a sink that counts frames, gaps in seq, and reorderings.
//   inputs: in (Tick)
class SeqCheckSink final : public Stage {
 public:
  struct Config {};
  static void declare(ParamTable<Config>&) {}
  Status configure(const Config&) { return Status::ok(); }
  Status process(Context& ctx) override;

  Input<Tick> in{this, "in"};

  std::int64_t received = 0;
  std::int64_t gaps = 0;
  std::int64_t reordered = 0;
  std::int64_t value_sum = 0;
  std::int64_t last_seq = -1;
};

void register_testing_stages(StageRegistry& registry);

}  // namespace alight::engine::testing
