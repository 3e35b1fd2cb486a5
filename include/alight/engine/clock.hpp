// Time for stages. Stages never read the wall clock: they ask Context::now_ns(), which is
// one of two Clocks. The engine itself measures durations with monotonic_now_ns().
#pragma once

#include <atomic>
#include <ctime>

#include "alight/types.hpp"

namespace alight::engine {

inline TimeNs monotonic_now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * kNsPerSec + ts.tv_nsec;
}

enum class ClockKind { kRealtime, kReplay };

class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimeNs now_ns() const = 0;
  // Sources report the timestamp of each message they emit. The replay clock follows it.
  virtual void observe_source_stamp(TimeNs) {}
};

// CLOCK_MONOTONIC, for live sensors.
class RealtimeClock final : public Clock {
 public:
  TimeNs now_ns() const override { return monotonic_now_ns(); }
};

// Time taken from the recorded timestamps: now is the newest stamp any source emitted, so a
// replay computes the same times however fast it runs.
class ReplayClock final : public Clock {
 public:
  TimeNs now_ns() const override { return now_.load(std::memory_order_acquire); }
  void observe_source_stamp(TimeNs t) override {
    TimeNs cur = now_.load(std::memory_order_relaxed);
    while (t > cur && !now_.compare_exchange_weak(cur, t, std::memory_order_acq_rel)) {
    }
  }

 private:
  std::atomic<TimeNs> now_{0};
};

}  // namespace alight::engine
