// Wakes an idle stage thread when work may have arrived, without locks: an event count on a
// futex word. A thread reads epoch(), scans its stages, and only sleeps if the epoch has not
// moved since; producers bump the epoch and issue the (syscall) wake only when a thread is
// actually waiting, so the busy path costs one atomic increment.
#pragma once

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <ctime>

#include "alight/types.hpp"

namespace alight::engine {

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
  void wait(std::uint32_t seen, TimeNs deadline_ns, TimeNs spin_ns = 0) {
    // Optional bounded spin first: a frame that arrives within spin_ns is picked up without
    // the futex round trip (a few microseconds), at the cost of CPU while idle.
    if (spin_ns > 0) {
      timespec t0;
      clock_gettime(CLOCK_MONOTONIC, &t0);
      const TimeNs end = static_cast<TimeNs>(t0.tv_sec) * kNsPerSec + t0.tv_nsec + spin_ns;
      for (int i = 0;; ++i) {
        if (epoch_.load(std::memory_order_acquire) != seen) return;
        __builtin_ia32_pause();
        if ((i & 63) == 63) {
          timespec t;
          clock_gettime(CLOCK_MONOTONIC, &t);
          const TimeNs now = static_cast<TimeNs>(t.tv_sec) * kNsPerSec + t.tv_nsec;
          if (now >= end || (deadline_ns > 0 && now >= deadline_ns)) break;
        }
      }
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
  }

 private:
  static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t));
  alignas(64) std::atomic<std::uint32_t> epoch_{0};
  std::atomic<std::uint32_t> waiters_{0};
};

}  // namespace alight::engine
