// Tests for the idle-thread wake-up helpers: Notifier (the futex event count) and
// ArrivalPredictor (when an idle thread should spin, idle_spin_mode: predicted).
#include "alight/engine/notifier.hpp"

#include <gtest/gtest.h>

#include <pthread.h>
#include <signal.h>
#include <time.h>

#include <atomic>
#include <thread>

namespace alight::engine {
namespace {

constexpr TimeNs kUs = 1000;

TEST(ArrivalPredictor, WithoutAPeriodSpinsTheWholeWindowAtOnce) {
  ArrivalPredictor p;
  auto plan = p.plan(1'000 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 0);
  EXPECT_EQ(plan.spin_ns, 200 * kUs);
  p.on_arrival(1'005 * kUs, 1'000 * kUs, false);  // one frame: still no period
  EXPECT_EQ(p.period_ns(), 0);
  EXPECT_EQ(p.expected_ns(), 0);
}

TEST(ArrivalPredictor, LearnsThePeriodFromOriginsAndSpinsAroundTheNextArrival) {
  ArrivalPredictor p;
  // Frames emitted every 500 us, seen by this thread 10 us after their emission.
  for (int i = 0; i < 5; ++i) p.on_arrival(i * 500 * kUs + 10 * kUs, i * 500 * kUs, true);
  EXPECT_EQ(p.period_ns(), 500 * kUs);
  EXPECT_EQ(p.delay_ns(), 10 * kUs);
  EXPECT_EQ(p.expected_ns(), 2'510 * kUs);
  // Idle right after the last frame: sleep until 3/4 of the window before the expected
  // arrival, then spin through it.
  auto plan = p.plan(2'020 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 2'360 * kUs);
  EXPECT_EQ(plan.spin_ns, 200 * kUs);
  // Inside the window: spin for what is left of it.
  plan = p.plan(2'460 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 0);
  EXPECT_EQ(plan.spin_ns, 100 * kUs);
  // The window passed without work (a lost frame): aim at the tick after.
  plan = p.plan(2'600 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 2'860 * kUs);
  EXPECT_EQ(plan.spin_ns, 200 * kUs);
  // A long silence: stop spinning, sleep until notified.
  plan = p.plan(2'510 * kUs + 5 * 500 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 0);
  EXPECT_EQ(plan.spin_ns, 0);
}

TEST(ArrivalPredictor, AFrameNoticedLateDoesNotShiftTheSchedule) {
  ArrivalPredictor p;
  for (int i = 0; i < 4; ++i) p.on_arrival(i * 500 * kUs + 10 * kUs, i * 500 * kUs, true);
  ASSERT_EQ(p.expected_ns(), 2'010 * kUs);
  // Noticed 80 us late, after a futex wake-up: the next window is still placed from the
  // origin, with the delay that the spins measured.
  p.on_arrival(2'090 * kUs, 2'000 * kUs, false);
  EXPECT_EQ(p.period_ns(), 500 * kUs);
  EXPECT_EQ(p.delay_ns(), 10 * kUs);
  EXPECT_EQ(p.expected_ns(), 2'510 * kUs);
  // A late-noticed frame can only lower the delay estimate.
  p.on_arrival(2'506 * kUs, 2'500 * kUs, false);
  EXPECT_EQ(p.delay_ns(), 6 * kUs);
}

TEST(ArrivalPredictor, ADelaySeededFromALateFrameIsCorrectedBySpins) {
  ArrivalPredictor p;
  p.on_arrival(80 * kUs, 0, false);  // the first frame woke the thread: 80 us is an overestimate
  for (int i = 1; i < 40; ++i) p.on_arrival(i * 500 * kUs + 5 * kUs, i * 500 * kUs, true);
  EXPECT_NEAR(static_cast<double>(p.delay_ns()), 5.0 * kUs, 1.0 * kUs);
}

TEST(ArrivalPredictor, ThePeriodFollowsARateChangeGraduallyAndIgnoresPauses) {
  ArrivalPredictor p;
  TimeNs t = 0;
  // Each frame is noticed 3 us after its origin.
  const auto frame_after = [&](TimeNs gap) {
    t += gap;
    p.on_arrival(t + 3 * kUs, t, true);
  };
  for (int i = 0; i < 3; ++i) frame_after(500 * kUs);
  ASSERT_EQ(p.period_ns(), 500 * kUs);
  frame_after(900 * kUs);  // one gap of 0.9 ms moves it by an eighth of 0.4 ms
  EXPECT_EQ(p.period_ns(), 550 * kUs);
  frame_after(10'000 * kUs);  // a pause: not a period
  EXPECT_EQ(p.period_ns(), 550 * kUs);
  for (int i = 0; i < 60; ++i) frame_after(1'000 * kUs);
  EXPECT_NEAR(static_cast<double>(p.period_ns()), 1'000.0 * kUs, 5.0 * kUs);
}

TEST(Notifier, WaitReportsWhetherItsSpinSawTheChange) {
  Notifier n;
  // Already moved: the spin sees it at once.
  const std::uint32_t seen = n.epoch();
  n.notify();
  EXPECT_TRUE(n.wait(seen, 0, 1'000 * kUs));
  // No spin, deadline in the past: returns without a change, and says so.
  EXPECT_FALSE(n.wait(n.epoch(), 1, 0));
  // A notify from another thread ends a sleep without a spin.
  const std::uint32_t before = n.epoch();
  std::atomic<bool> waiting{false};
  std::thread other([&] {
    while (!waiting.load()) std::this_thread::yield();
    n.notify();
  });
  waiting = true;
  n.wait(before, 0, 0);
  other.join();
  EXPECT_NE(n.epoch(), before);
}

TEST(SpinStalls, CountsOnlyGapsOverFiftyMicroseconds) {
  SpinStalls s;
  s.gap(4 * kUs);
  s.gap(50 * kUs);
  EXPECT_EQ(s.count, 0u);
  s.gap(80 * kUs);
  s.gap(1'200 * kUs);
  EXPECT_EQ(s.count, 2u);
  EXPECT_EQ(s.longest_ns, 1'200 * kUs);
  EXPECT_EQ(s.excess_ns, 30 * kUs + 1'150 * kUs);
}

TEST(Notifier, ASpinThatEndsWithoutWorkCountsATimeout) {
  Notifier n;
  SpinStalls stalls;
  const TimeNs now = monotonic_now_ns();
  // Spin 1 ms, then sleep on the futex until the deadline 3 ms from now: nothing arrives.
  EXPECT_FALSE(n.wait(n.epoch(), now + 3'000 * kUs, 1'000 * kUs, &stalls));
  EXPECT_EQ(stalls.timeouts, 1u);
  EXPECT_GE(stalls.spun_ns, 1'000 * kUs);
}

// A signal handler that sleeps takes the core away from the spinning thread, as an interrupt
// or a hypervisor would: the spin must see the gap, also when the change arrives during it.
void sleep_3ms(int) {
  timespec t{0, 3'000'000};
  while (nanosleep(&t, &t) != 0) {
  }
}

TEST(Notifier, ASpinSeesTheTimeItsCoreWasTakenAway) {
  struct sigaction sa {};
  sa.sa_handler = sleep_3ms;
  sigemptyset(&sa.sa_mask);
  struct sigaction old {};
  ASSERT_EQ(sigaction(SIGUSR1, &sa, &old), 0);
  for (bool notify_during_stall : {false, true}) {
    Notifier n;
    SpinStalls stalls;
    std::atomic<bool> spinning{false};
    bool saw = false;
    const std::uint32_t seen = n.epoch();
    std::thread waiter([&] {
      spinning = true;
      saw = n.wait(seen, 0, 5'000'000 * kUs, &stalls);  // spins up to 5 s
    });
    while (!spinning.load()) std::this_thread::yield();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    pthread_kill(waiter.native_handle(), SIGUSR1);
    // During the handler's 3 ms sleep, or well after it.
    std::this_thread::sleep_for(std::chrono::milliseconds(notify_during_stall ? 1 : 20));
    n.notify();
    waiter.join();
    EXPECT_TRUE(saw) << notify_during_stall;
    EXPECT_GE(stalls.count, 1u) << notify_during_stall;
    EXPECT_GE(stalls.longest_ns, 3'000 * kUs) << notify_during_stall;
    EXPECT_GE(stalls.excess_ns, 2'950 * kUs) << notify_during_stall;
    EXPECT_GE(stalls.spun_ns, 3'000 * kUs) << notify_during_stall;
    EXPECT_EQ(stalls.timeouts, 0u) << notify_during_stall;
  }
  sigaction(SIGUSR1, &old, nullptr);
}

}  // namespace
}  // namespace alight::engine
