// Wakes an idle stage thread when work may have arrived, without locks: an event count on a
// futex word (and ArrivalPredictor, below: when an idle thread should spin). A thread reads
// epoch(), scans its stages, and only sleeps if the epoch has not moved since; producers bump the
// epoch and issue the (syscall) wake only when a thread is actually waiting, so the busy path costs
// one atomic increment.
#pragma once

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <ctime>

#include "alight/engine/clock.hpp"
#include "alight/engine/spin_pause.hpp"
#include "alight/types.hpp"

namespace alight::engine {

// What a spinning thread saw of its own core: a stall is a gap of more than kStallNs between
// two of its clock reads (taken every 64 pauses, normally 1-4 µs apart), time in which the
// thread did not run: an interrupt, the kernel, or, in a VM, the hypervisor running something
// else. A frame that arrives in a stall waits for its end however the graph is laid out, so
// the count separates the machine's share of a latency tail from the engine's.
struct SpinStalls {
  static constexpr TimeNs kStallNs = 50'000;
  std::uint64_t count = 0;  // stalls longer than kStallNs
  TimeNs longest_ns = 0;
  TimeNs excess_ns = 0;        // sum over stalls of (length - kStallNs)
  TimeNs spun_ns = 0;          // time spent spinning
  std::uint64_t timeouts = 0;  // spins that ended without the change (or at the deadline: a
                               // source's own tick): the thread then slept, and the next
                               // frame pays a futex wake-up
  // Records the gap between two clock reads of a spin.
  void gap(TimeNs g) {
    if (g <= kStallNs) return;
    ++count;
    excess_ns += g - kStallNs;
    if (g > longest_ns) longest_ns = g;
  }
};

class Notifier {
 public:
  std::uint32_t epoch() const { return epoch_.load(std::memory_order_seq_cst); }

  void notify() {
    epoch_.fetch_add(1, std::memory_order_seq_cst);
    if (waiters_.load(std::memory_order_seq_cst) > 0)
      syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&epoch_), FUTEX_WAKE_PRIVATE, INT32_MAX,
              nullptr, nullptr, 0);
  }

  // Sleeps until notify() moves the epoch away from `seen`, or until the absolute monotonic
  // time deadline_ns (0 = no deadline). Spurious returns are allowed; callers rescan.
  // Returns true when the spin saw the change (the caller then knows when it happened).
  // `stalls`, when given, accumulates the stalls the spin saw (SpinStalls).
  bool wait(std::uint32_t seen, TimeNs deadline_ns, TimeNs spin_ns = 0,
            SpinStalls* stalls = nullptr) {
    // Optional bounded spin first: a frame that arrives within spin_ns is picked up without
    // the futex round trip (a few microseconds), at the cost of CPU while idle.
    if (spin_ns > 0) {
      const TimeNs start = monotonic_now_ns();
      const TimeNs end = start + spin_ns;
      TimeNs last = start;
      bool saw = false;
      for (int i = 0;; ++i) {
        if (epoch_.load(std::memory_order_acquire) != seen) {
          saw = true;
          break;
        }
        spin_pause();
        if ((i & 63) == 63) {
          const TimeNs now = monotonic_now_ns();
          if (stalls != nullptr) stalls->gap(now - last);
          last = now;
          if (now >= end || (deadline_ns > 0 && now >= deadline_ns)) break;
        }
      }
      if (stalls != nullptr) {
        // One more read when the spin saw the change: a stall the frame arrived in ends here,
        // and that is the stall that delayed it. (~20 ns through the vDSO.)
        if (saw) {
          const TimeNs now = monotonic_now_ns();
          stalls->gap(now - last);
          last = now;
        }
        stalls->spun_ns += last - start;
        if (!saw) ++stalls->timeouts;
      }
      if (saw) return true;
    }
    waiters_.fetch_add(1, std::memory_order_seq_cst);
    if (epoch_.load(std::memory_order_seq_cst) == seen) {
      timespec ts;
      timespec* tsp = nullptr;
      if (deadline_ns > 0) {
        ts.tv_sec = deadline_ns / kNsPerSec;
        ts.tv_nsec = deadline_ns % kNsPerSec;
        tsp = &ts;
      }
      // FUTEX_WAIT_BITSET takes an absolute CLOCK_MONOTONIC deadline, like clock_nanosleep
      // with TIMER_ABSTIME: ticks do not drift with the time spent working.
      syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&epoch_), FUTEX_WAIT_BITSET_PRIVATE, seen,
              tsp, nullptr, FUTEX_BITSET_MATCH_ANY);
    }
    waiters_.fetch_sub(1, std::memory_order_seq_cst);
    return false;
  }

 private:
  static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t));
  alignas(64) std::atomic<std::uint32_t> epoch_{0};
  std::atomic<std::uint32_t> waiters_{0};
};

// Learns when an idle thread's next piece of work is due, so that it can sleep through most
// of the gap and spin only around the expected arrival (idle_spin_mode: predicted).
//
//   on_arrival(now, origin, seen_spinning)  call when work shows up after the thread was
//                 idle: `origin` is the source emission time of the frame it handled
//                 (MsgHeader::origin_mono_ns), `seen_spinning` whether a spin saw the work
//                 arrive (then `now` is the arrival time; otherwise it is late by a wake-up).
//   plan(now, window)  what to do now that the thread is idle: sleep until `sleep_until`
//                 (0 = no timed wake-up of its own), then spin for up to `spin_ns`.
//
// The schedule is predicted from the frames' origins, not from when the thread noticed them:
// origins are the source's own ticks, free of this thread's wake-up latency (tens of
// microseconds on a VM), so a late-noticed frame cannot shift the schedule. The period is an
// exponential average (weight 1/8) of the gaps between origins; a gap of more than twice the
// period (a pause, lost frames) is not trained on. The delay from origin to arrival here (the
// upstream stages) is an average of the delays that a spin saw; a late-noticed frame only
// lowers it (the true delay is at most what was noticed), or seeds it. The window is placed
// 3/4 before the expected arrival and 1/4 after, because the thread's own timed wake-up can
// be late, never early. A wrong estimate costs latency (the futex wake-up still comes), never
// a lost frame.
class ArrivalPredictor {
 public:
  static constexpr TimeNs kMaxMissedPeriods = 4;
  struct Plan {
    TimeNs sleep_until = 0;  // absolute CLOCK_MONOTONIC; 0 = do not sleep first
    TimeNs spin_ns = 0;      // then spin this long at most
  };

  void on_arrival(TimeNs now_ns, TimeNs origin_ns, bool seen_spinning) {
    const TimeNs delay = now_ns > origin_ns ? now_ns - origin_ns : 0;
    if (!have_delay_) {
      delay_ns_ = delay;
      have_delay_ = true;
    } else if (seen_spinning) {
      delay_ns_ += (delay - delay_ns_) / 8;
    } else if (delay < delay_ns_) {
      delay_ns_ = delay;
    }
    if (last_origin_ns_ > 0 && origin_ns > last_origin_ns_) {
      const TimeNs gap = origin_ns - last_origin_ns_;
      if (period_ns_ == 0)
        period_ns_ = gap;
      else if (gap <= 2 * period_ns_)
        period_ns_ += (gap - period_ns_) / 8;
    }
    if (origin_ns > last_origin_ns_) last_origin_ns_ = origin_ns;
  }

  TimeNs period_ns() const { return period_ns_; }
  TimeNs delay_ns() const { return delay_ns_; }
  // 0 while no period is known.
  TimeNs expected_ns() const {
    return period_ns_ > 0 ? last_origin_ns_ + period_ns_ + delay_ns_ : 0;
  }

  Plan plan(TimeNs now_ns, TimeNs window_ns) const {
    TimeNs expected = expected_ns();
    if (expected == 0) return {0, window_ns};
    if (now_ns > expected + window_ns / 4) {
      // A few frames were lost: aim at the next tick still ahead. A longer silence (the
      // source paused or ended): stop spinning and sleep until notified.
      if (now_ns - expected > kMaxMissedPeriods * period_ns_) return {0, 0};
      expected += ((now_ns - expected) / period_ns_ + 1) * period_ns_;
    }
    const TimeNs spin_from = expected - window_ns * 3 / 4;
    const TimeNs spin_until = expected + window_ns / 4;
    if (now_ns < spin_from) return {spin_from, spin_until - spin_from};
    return {0, spin_until - now_ns};
  }

 private:
  TimeNs last_origin_ns_ = 0;
  TimeNs period_ns_ = 0;
  TimeNs delay_ns_ = 0;
  bool have_delay_ = false;
};

}  // namespace alight::engine
