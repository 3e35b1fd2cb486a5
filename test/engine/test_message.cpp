// Pools, handles and edge rings under concurrency.
#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "alight/engine/edge_ring.hpp"
#include "alight/engine/message.hpp"

namespace alight::engine {
namespace {

#if defined(__SANITIZE_THREAD__)
constexpr int kItems = 50'000;
#else
constexpr int kItems = 500'000;
#endif

TEST(Pool, AcquireUntilExhaustedThenReuse) {
  Pool<int> pool;
  pool.allocate(3, [](int& v) { v = 7; });
  MutableMsg<int> a(pool.try_acquire()), b(pool.try_acquire()), c(pool.try_acquire());
  EXPECT_TRUE(a && b && c);
  EXPECT_EQ(*a, 7);
  EXPECT_EQ(pool.try_acquire(), nullptr);
  a.reset();
  MutableMsg<int> d(pool.try_acquire());
  EXPECT_TRUE(d);
}

TEST(Pool, SharedHandlesReleaseOnLastReference) {
  Pool<int> pool;
  pool.allocate(1, nullptr);
  Slot<int>* s = pool.try_acquire();
  Msg<int> first = Msg<int>::adopt(s);
  {
    Msg<int> second = first;
    first.reset();
    EXPECT_EQ(pool.try_acquire(), nullptr);  // still held by `second`
  }
  EXPECT_NE(pool.try_acquire(), nullptr);
}

TEST(Pool, ConcurrentAcquireRelease) {
  Pool<int> pool;
  pool.allocate(8, nullptr);
  std::atomic<int> acquired{0};
  auto worker = [&] {
    for (int i = 0; i < kItems / 4; ++i) {
      Slot<int>* s = pool.try_acquire();
      if (!s) continue;
      s->value = i;  // would race if two threads got one slot
      acquired.fetch_add(1, std::memory_order_relaxed);
      unref_slot(s);
    }
  };
  std::thread t1(worker), t2(worker);
  t1.join();
  t2.join();
  EXPECT_GT(acquired.load(), 0);
  // Every slot came back.
  std::vector<Slot<int>*> all;
  while (Slot<int>* s = pool.try_acquire()) all.push_back(s);
  EXPECT_EQ(all.size(), 8u);
}

TEST(EdgeRing, RoundsCapacityAndKeepsOrder) {
  EdgeRing r(3);
  EXPECT_EQ(r.capacity(), 4u);
  int v[5];
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(r.try_push(&v[i]));
  EXPECT_FALSE(r.try_push(&v[4]));
  EXPECT_EQ(r.evict_oldest(), &v[0]);
  EXPECT_TRUE(r.try_push(&v[4]));
  for (int i = 1; i < 5; ++i) EXPECT_EQ(r.try_pop(), &v[i]);
  EXPECT_EQ(r.try_pop(), nullptr);
  EXPECT_EQ(r.evict_oldest(), nullptr);
}

// Producer pushes 0..N-1 with eviction when full; consumer pops. Every item is either
// consumed or evicted exactly once, and consumed items come out in order.
TEST(EdgeRing, EvictionRacesWithTheConsumer) {
  EdgeRing ring(4);
  std::vector<std::uintptr_t> evicted;
  std::vector<std::uintptr_t> consumed;
  std::atomic<bool> done{false};
  std::thread consumer([&] {
    for (;;) {
      void* p = ring.try_pop();
      if (p)
        consumed.push_back(reinterpret_cast<std::uintptr_t>(p));
      else if (done.load(std::memory_order_acquire) && ring.size_approx() == 0)
        break;
    }
  });
  for (std::uintptr_t i = 1; i <= static_cast<std::uintptr_t>(kItems); ++i) {
    void* p = reinterpret_cast<void*>(i);
    while (!ring.try_push(p))
      if (void* old = ring.evict_oldest()) evicted.push_back(reinterpret_cast<std::uintptr_t>(old));
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  while (void* p = ring.try_pop()) consumed.push_back(reinterpret_cast<std::uintptr_t>(p));
  EXPECT_EQ(consumed.size() + evicted.size(), static_cast<std::size_t>(kItems));
  for (std::size_t i = 1; i < consumed.size(); ++i) ASSERT_LT(consumed[i - 1], consumed[i]);
  std::vector<char> seen(kItems + 1, 0);
  for (auto v : consumed) ++seen[v];
  for (auto v : evicted) ++seen[v];
  for (int i = 1; i <= kItems; ++i) ASSERT_EQ(seen[i], 1) << i;
}

}  // namespace
}  // namespace alight::engine
