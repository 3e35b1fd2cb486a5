#include "alight/engine/testing_stages.hpp"

namespace alight::engine::testing {

namespace {
// Spins on the monotonic clock: a deterministic amount of CPU work in wall time, without
// sleeping (which would hide scheduling costs).
void spin_us(double us) {
  if (us <= 0) return;
  const TimeNs end = monotonic_now_ns() + static_cast<TimeNs>(us * 1e3);
  while (monotonic_now_ns() < end) {
  }
}
}  // namespace

void CounterSource::declare(ParamTable<Config>& t) {
  t.add("count", &Config::count, "frames", "frames to emit; 0 = endless", 0, 1e12);
  t.add("stamp_period_ms", &Config::stamp_period_ms, "ms", "recorded time between frames", 0, 1e6);
}

Status CounterSource::process(Context& ctx) {
  if (config_.count > 0 && next_ >= config_.count) return Status(StatusCode::kEndOfStream, "");
  ctx.set_stamp_ns(static_cast<TimeNs>(next_ * config_.stamp_period_ms * 1e6));
  auto m = out.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "counter_source: pool exhausted");
  m->value = next_++;
  out.publish(std::move(m));
  return Status::ok();
}

void BusyStage::declare(ParamTable<Config>& t) {
  t.add("cost_us", &Config::cost_us, "us", "CPU time spent per call", 0, 1e7);
  t.add("degraded_cost_us", &Config::degraded_cost_us, "us", "CPU time per degraded call", 0, 1e7);
  t.add("stall_at", &Config::stall_at, "call", "call index that stalls; -1 = none", -1, 1e12);
  t.add("stall_ms", &Config::stall_ms, "ms", "length of the stall", 0, 1e5);
  t.add("fail_every", &Config::fail_every, "calls", "every Nth call fails; 0 = never", 0, 1e12);
}

Status BusyStage::process(Context& ctx) {
  const std::int64_t call = calls_++;
  spin_us(ctx.degraded() ? config_.degraded_cost_us : config_.cost_us);
  if (call == config_.stall_at) spin_us(config_.stall_ms * 1e3);
  if (config_.fail_every > 0 && (call + 1) % config_.fail_every == 0)
    return Status::make(StatusCode::kInternal, "busy: injected failure at call %lld",
                        static_cast<long long>(call));
  auto m = out.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "busy: pool exhausted");
  m->value = in.get().value;
  out.publish(std::move(m));
  return Status::ok();
}

Status JoinStage::process(Context&) {
  auto m = out.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "join: pool exhausted");
  m->value = a.get().value + (b.has() ? b.get().value : 0);
  out.publish(std::move(m));
  return Status::ok();
}

Status SeqCheckSink::process(Context& ctx) {
  const auto seq = static_cast<std::int64_t>(ctx.seq());
  if (seq <= last_seq)
    ++reordered;
  else if (seq != last_seq + 1)
    gaps += seq - last_seq - 1;
  last_seq = seq > last_seq ? seq : last_seq;
  ++received;
  value_sum += in.get().value;
  return Status::ok();
}

void register_testing_stages(StageRegistry& r) {
  r.add<CounterSource>("counter_source", "emits a counter (engine testing)");
  r.add<BusyStage>("busy", "passes its input on after a configurable CPU cost (engine testing)");
  r.add<JoinStage>("join", "adds two inputs of the same frame (engine testing)");
  r.add<SeqCheckSink>("seq_check", "counts frames and sequence gaps (engine testing)");
}

}  // namespace alight::engine::testing
