// Tests for the idle-thread wake-up helpers: Notifier (the futex event count) and
// ArrivalPredictor (when an idle thread should spin, idle_spin_mode: predicted).
#include "alight/engine/notifier.hpp"

#include <gtest/gtest.h>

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
  p.on_arrival(1'000 * kUs, false);  // one arrival: still no period
  EXPECT_EQ(p.period_ns(), 0);
  EXPECT_EQ(p.expected_ns(), 0);
}

TEST(ArrivalPredictor, LearnsThePeriodAndSpinsAroundTheNextArrival) {
  ArrivalPredictor p;
  for (int i = 0; i < 5; ++i) p.on_arrival(i * 500 * kUs, true);
  EXPECT_EQ(p.period_ns(), 500 * kUs);
  EXPECT_EQ(p.expected_ns(), 2'500 * kUs);
  // Idle right after the last frame: sleep until 3/4 of the window before the expected time,
  // then spin through it.
  auto plan = p.plan(2'010 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 2'350 * kUs);
  EXPECT_EQ(plan.spin_ns, 200 * kUs);
  // Inside the window: spin for what is left of it.
  plan = p.plan(2'450 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 0);
  EXPECT_EQ(plan.spin_ns, 100 * kUs);
  // The window passed without work: sleep until notified.
  plan = p.plan(2'600 * kUs, 200 * kUs);
  EXPECT_EQ(plan.sleep_until, 0);
  EXPECT_EQ(plan.spin_ns, 0);
}

TEST(ArrivalPredictor, ALateSeenArrivalKeepsTheSchedule) {
  ArrivalPredictor p;
  for (int i = 0; i < 4; ++i) p.on_arrival(i * 500 * kUs, true);
  ASSERT_EQ(p.expected_ns(), 2'000 * kUs);
  // Found 80 us late after a futex wake-up: neither the anchor nor the period moves.
  p.on_arrival(2'080 * kUs, false);
  EXPECT_EQ(p.period_ns(), 500 * kUs);
  EXPECT_EQ(p.expected_ns(), 2'500 * kUs);
  // After a long pause the schedule is re-anchored on the arrival itself.
  p.on_arrival(9'000 * kUs, false);
  EXPECT_EQ(p.period_ns(), 500 * kUs);
  EXPECT_EQ(p.expected_ns(), 9'500 * kUs);
}

TEST(ArrivalPredictor, ThePeriodFollowsARateChangeGradually) {
  ArrivalPredictor p;
  TimeNs t = 0;
  for (int i = 0; i < 3; ++i) p.on_arrival(t += 500 * kUs, true);
  ASSERT_EQ(p.period_ns(), 500 * kUs);
  p.on_arrival(t += 1'300 * kUs, true);  // one gap of 1.3 ms moves it by an eighth of 0.8 ms
  EXPECT_EQ(p.period_ns(), 600 * kUs);
  for (int i = 0; i < 60; ++i) p.on_arrival(t += 1'000 * kUs, true);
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

}  // namespace
}  // namespace alight::engine
