// Tests for alight::engine::SpscQueue: single-thread semantics, element lifetimes, and a
// two-thread stress run that checks order and that every element is destroyed exactly once.
#include "alight/engine/spsc_queue.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace alight::engine {
namespace {

#if defined(__SANITIZE_THREAD__)
#define ALIGHT_TEST_UNDER_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define ALIGHT_TEST_UNDER_TSAN 1
#endif
#endif

#if defined(ALIGHT_TEST_UNDER_TSAN)
constexpr std::uint64_t kStressItems = 200'000;  // TSan slows atomics ~20-50x
#else
constexpr std::uint64_t kStressItems = 5'000'000;
#endif

// Counts live instances and catches double destruction and use of destroyed objects.
struct Tracked {
  static inline std::atomic<std::int64_t> constructed{0};
  static inline std::atomic<std::int64_t> destroyed{0};
  static inline std::atomic<std::int64_t> bad_destructions{0};
  static constexpr std::uint32_t kAliveTag = 0xA11CE5u;
  static constexpr std::uint32_t kDeadTag = 0xDEADu;

  explicit Tracked(std::uint64_t v) : value(v) { constructed.fetch_add(1); }
  Tracked(const Tracked& other) : value(other.value) { constructed.fetch_add(1); }
  Tracked(Tracked&& other) noexcept : value(other.value) { constructed.fetch_add(1); }
  Tracked& operator=(const Tracked&) = delete;
  // Assignment neither constructs nor destroys: the counters stay as they are.
  Tracked& operator=(Tracked&& other) noexcept {
    value = other.value;
    return *this;
  }
  ~Tracked() {
    if (tag != kAliveTag) bad_destructions.fetch_add(1);
    tag = kDeadTag;
    destroyed.fetch_add(1);
  }

  static void reset_counters() {
    constructed = 0;
    destroyed = 0;
    bad_destructions = 0;
  }
  static std::int64_t live() { return constructed.load() - destroyed.load(); }

  std::uint64_t value;
  std::uint32_t tag = kAliveTag;
};

TEST(SpscQueue, CapacityRoundsUpToPowerOfTwo) {
  EXPECT_EQ(SpscQueue<int>(0).capacity(), 1u);
  EXPECT_EQ(SpscQueue<int>(1).capacity(), 1u);
  EXPECT_EQ(SpscQueue<int>(2).capacity(), 2u);
  EXPECT_EQ(SpscQueue<int>(3).capacity(), 4u);
  EXPECT_EQ(SpscQueue<int>(5).capacity(), 8u);
  EXPECT_EQ(SpscQueue<int>(1000).capacity(), 1024u);
  EXPECT_EQ(SpscQueue<int>(1024).capacity(), 1024u);
}

// A hand-off that recycles a fixed set of n items (the drivers' slot queues) must never see a
// failed push, although the consumer releases its pops in batches: with a queue of exactly n
// (n = 8: release batch 2) the push after the first pop fails.
TEST(SpscQueue, CapacityForInFlightNeverRefusesThatMany) {
  for (std::size_t n : {1u, 2u, 3u, 4u, 7u, 8u, 15u, 16u, 40u, 64u, 100u, 1000u}) {
    SpscQueue<int> queue(SpscQueue<int>::capacity_for_in_flight(n));
    for (std::size_t k = 0; k < n; ++k) ASSERT_TRUE(queue.try_push(static_cast<int>(k))) << n;
    int value = 0;
    for (std::size_t k = 0; k < 5 * n + 40; ++k) {
      ASSERT_TRUE(queue.try_pop(value)) << n;
      ASSERT_TRUE(queue.try_push(value)) << "in flight " << n << ", after " << k << " pops";
    }
  }
  SpscQueue<int> exact(8);
  for (int k = 0; k < 8; ++k) ASSERT_TRUE(exact.try_push(k));
  int value = 0;
  ASSERT_TRUE(exact.try_pop(value));
  EXPECT_FALSE(exact.try_push(value));  // the pop is not yet visible to the producer
}

TEST(SpscQueue, AbsurdCapacityIsRejectedAtConstruction) {
  EXPECT_THROW(SpscQueue<std::uint64_t>(SIZE_MAX / 2), std::length_error);
}

TEST(SpscQueue, CapacityAboveTwoToThe31IsRejected) {
  // The 32-bit slot turns tell laps apart only while the capacity is at most 2^31.
  EXPECT_THROW(SpscQueue<char>((std::size_t{1} << 31) + 1), std::length_error);
}

TEST(SpscQueue, IndicesAndLinesAreOnSeparateCacheLines) {
  SpscQueue<char> queue(4);
  EXPECT_EQ(alignof(SpscQueue<char>), kCacheLineBytes);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(&queue) % kCacheLineBytes, 0u);
  ASSERT_TRUE(queue.try_push('a'));
  // The first element follows its line's counter; the line itself starts a cache line.
  const auto first = reinterpret_cast<std::uintptr_t>(queue.front());
  EXPECT_EQ((first - SpscQueue<char>::line_header_bytes()) % kCacheLineBytes, 0u);
}

TEST(SpscQueue, EmptyQueueHasNoFront) {
  SpscQueue<int> queue(4);
  EXPECT_TRUE(queue.empty());
  EXPECT_EQ(queue.size_approx(), 0u);
  EXPECT_EQ(queue.front(), nullptr);
}

TEST(SpscQueue, FillsToCapacityThenRefuses) {
  SpscQueue<int> queue(4);
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(queue.try_push(i)) << i;
    EXPECT_EQ(queue.size_approx(), static_cast<std::size_t>(i + 1));
  }
  EXPECT_FALSE(queue.try_push(99));
  EXPECT_EQ(queue.size_approx(), 4u);
  // The refused element did not overwrite anything.
  for (int i = 0; i < 4; ++i) {
    ASSERT_NE(queue.front(), nullptr);
    EXPECT_EQ(*queue.front(), i);
    queue.pop();
  }
  EXPECT_TRUE(queue.empty());
  EXPECT_EQ(queue.front(), nullptr);
}

TEST(SpscQueue, FrontDoesNotConsume) {
  SpscQueue<int> queue(2);
  ASSERT_TRUE(queue.try_push(7));
  ASSERT_TRUE(queue.try_push(8));
  EXPECT_EQ(*queue.front(), 7);
  EXPECT_EQ(*queue.front(), 7);
  *queue.front() = 70;  // the consumer may work on the element in place
  EXPECT_EQ(*queue.front(), 70);
  queue.pop();
  EXPECT_EQ(*queue.front(), 8);
}

TEST(SpscQueue, WrapsAroundManyTimesKeepingFifoOrder) {
  SpscQueue<int> queue(4);
  int next_in = 0;
  int next_out = 0;
  // Uneven push/pop batches move the indices across the ring boundary at every offset.
  for (int round = 0; round < 1000; ++round) {
    const int pushes = 1 + round % 4;
    for (int i = 0; i < pushes; ++i) {
      if (queue.try_push(next_in)) ++next_in;
    }
    const int pops = 1 + (round * 7) % 4;
    for (int i = 0; i < pops && queue.front() != nullptr; ++i) {
      ASSERT_EQ(*queue.front(), next_out);
      queue.pop();
      ++next_out;
    }
    ASSERT_EQ(queue.size_approx(), static_cast<std::size_t>(next_in - next_out));
  }
  EXPECT_GT(next_in, 1000);
}

struct ThirtyTwoBytes {
  std::uint64_t fields[4];
};

TEST(SpscQueue, LineHoldsACounterAndAsManyElementsAsFit) {
  // One 4-byte counter (or one alignof(T)) and then (64 - that) / sizeof(T) elements.
  EXPECT_EQ(SpscQueue<int>::slots_per_line(), 15u);
  EXPECT_EQ(SpscQueue<char>::slots_per_line(), 60u);
  EXPECT_EQ(SpscQueue<std::uint64_t>::slots_per_line(), 7u);
  EXPECT_EQ(SpscQueue<Tracked>::slots_per_line(), 3u);
  EXPECT_EQ(SpscQueue<int>::line_bytes(), kCacheLineBytes);
  EXPECT_EQ(SpscQueue<Tracked>::line_bytes(), kCacheLineBytes);
  EXPECT_EQ(SpscQueue<int>::line_header_bytes(), 4u);
  EXPECT_EQ(SpscQueue<std::uint64_t>::line_header_bytes(), 8u);
  // Fewer than two fit: one element and its counter make a line (the per-slot design).
  EXPECT_EQ(SpscQueue<ThirtyTwoBytes>::slots_per_line(), 1u);
  EXPECT_EQ(SpscQueue<ThirtyTwoBytes>::line_bytes(), 40u);
}

TEST(SpscQueue, LineCountLeavesOneLineOfSlack) {
  // (N + K - 2) / K + 1 lines: enough that the producer never writes into the line the consumer
  // is in one lap ahead (see the header's "Design").
  EXPECT_EQ(SpscQueue<int>(1024).line_count(), 70u);  // 1037 / 15 + 1
  EXPECT_EQ(SpscQueue<int>(65536).line_count(), 4370u);
  EXPECT_EQ(SpscQueue<int>(16).line_count(), 2u);
  EXPECT_EQ(SpscQueue<int>(1).line_count(), 1u);
  EXPECT_EQ(SpscQueue<ThirtyTwoBytes>(1024).line_count(), 1024u);
}

TEST(SpscQueue, ConsecutiveElementsShareALine) {
  SpscQueue<int> queue(64);
  const std::size_t per_line = SpscQueue<int>::slots_per_line();
  for (int i = 0; i < static_cast<int>(2 * per_line); ++i) ASSERT_TRUE(queue.try_push(i));
  std::vector<std::uintptr_t> addresses;
  for (std::size_t i = 0; i < 2 * per_line; ++i) {
    ASSERT_NE(queue.front(), nullptr);
    EXPECT_EQ(*queue.front(), static_cast<int>(i));
    addresses.push_back(reinterpret_cast<std::uintptr_t>(queue.front()));
    queue.pop();
  }
  const std::uintptr_t line0 = addresses[0] - SpscQueue<int>::line_header_bytes();
  EXPECT_EQ(line0 % kCacheLineBytes, 0u);
  for (std::size_t i = 0; i < 2 * per_line; ++i) {
    const std::uintptr_t line = line0 + (i / per_line) * kCacheLineBytes;
    EXPECT_EQ(addresses[i], line + SpscQueue<int>::line_header_bytes() + (i % per_line) * 4) << i;
  }
}

TEST(SpscQueue, ReleaseBatchIsOneLineOfSlotsAtMostAQuarterOfTheRing) {
  EXPECT_EQ(SpscQueue<int>(1024).release_batch(), SpscQueue<int>::slots_per_line());
  EXPECT_EQ(SpscQueue<int>(1024).release_batch(), 15u);
  EXPECT_EQ(SpscQueue<char>(4096).release_batch(), 60u);
  EXPECT_EQ(SpscQueue<int>(16).release_batch(), 4u);
  EXPECT_EQ(SpscQueue<int>(4).release_batch(), 1u);
  EXPECT_EQ(SpscQueue<int>(1).release_batch(), 1u);
  struct Wide {
    char bytes[2 * kCacheLineBytes];
  };
  EXPECT_EQ(SpscQueue<Wide>(1024).release_batch(), 1u);
}

// The edge case of the line count: the consumer has used up what it knew of its line at slot
// i (so its next front() reloads that line's counter), then the producer fills the ring, its
// last element landing as far ahead as the ring allows. With one line fewer, that element would
// land in the consumer's line one lap on and overwrite the counter the consumer is about to
// read (front() would then see an empty queue, or the wrong elements). Every slot offset, many
// laps, push refused at exactly capacity() in flight.
template <typename Element>
void fill_from_every_offset(std::size_t capacity) {
  SpscQueue<Element> queue(capacity);
  const std::size_t per_line = SpscQueue<Element>::slots_per_line();
  std::uint64_t next_in = 0;
  std::uint64_t next_out = 0;
  for (std::size_t round = 0; round < 3 * per_line + 5; ++round) {
    // Move the consumer to slot `round % per_line` of some line (and sometimes a line or two
    // further), taking everything, so that its window is used up there.
    const std::size_t target = round % per_line;
    const std::size_t step =
        (target + per_line - next_out % per_line) % per_line + (round % 3) * per_line;
    for (std::size_t i = 0; i < step; ++i) {
      ASSERT_TRUE(queue.try_push(static_cast<Element>(next_in++)));
      Element* e = queue.front();
      ASSERT_NE(e, nullptr);
      ASSERT_EQ(*e, static_cast<Element>(next_out++));
      queue.pop();
    }
    ASSERT_EQ(next_out % per_line, target);
    ASSERT_TRUE(queue.empty());
    // Fill to exactly capacity() elements.
    for (std::size_t i = 0; i < capacity; ++i) {
      ASSERT_TRUE(queue.try_push(static_cast<Element>(next_in++))) << capacity << " " << i;
    }
    ASSERT_FALSE(queue.try_push(static_cast<Element>(0)));
    ASSERT_FALSE(queue.empty());
    for (std::size_t i = 0; i < capacity; ++i) {
      Element* e = queue.front();
      ASSERT_NE(e, nullptr) << "capacity " << capacity << " round " << round << " i " << i;
      ASSERT_EQ(*e, static_cast<Element>(next_out));
      queue.pop();
      ++next_out;
    }
    ASSERT_TRUE(queue.empty());
    ASSERT_EQ(queue.front(), nullptr);
  }
}

TEST(SpscQueue, DeepRingOfManyLapsNeverCorruptsTheLineTheConsumerIsIn) {
  for (std::size_t capacity : {1u, 2u, 4u, 8u, 16u, 32u, 64u, 128u, 1024u}) {
    fill_from_every_offset<int>(capacity);
    fill_from_every_offset<unsigned char>(capacity);
    fill_from_every_offset<std::uint64_t>(capacity);
  }
}

TEST(SpscQueue, FreedSlotsReachTheProducerWithinOneReleaseBatch) {
  SpscQueue<int> queue(64);
  const std::size_t batch = queue.release_batch();
  ASSERT_GT(batch, 1u);
  for (int i = 0; i < 64; ++i) ASSERT_TRUE(queue.try_push(i));
  ASSERT_FALSE(queue.try_push(-1));
  // The consumer knows of all 64 elements, so its pops are published batch by batch: after
  // `batch` pops exactly `batch` slots are free again, no more (the ring holds the rest).
  for (int round = 0; round < 3; ++round) {
    for (std::size_t i = 0; i < batch; ++i) {
      ASSERT_NE(queue.front(), nullptr);
      queue.pop();
    }
    for (std::size_t i = 0; i < batch; ++i) ASSERT_TRUE(queue.try_push(100 + round)) << i;
    EXPECT_FALSE(queue.try_push(-1));
    EXPECT_EQ(queue.size_approx(), 64u);
  }
  // FIFO order survives the refills.
  int expected = static_cast<int>(3 * batch);
  while (queue.front() != nullptr && *queue.front() < 64) {
    EXPECT_EQ(*queue.front(), expected++);
    queue.pop();
  }
  EXPECT_EQ(expected, 64);
}

TEST(SpscQueue, ConsumerThatTookEverythingHoldsNoSpace) {
  SpscQueue<int> queue(1024);
  ASSERT_GT(queue.release_batch(), 3u);
  // Fewer pops than a release batch, but they take every element the consumer knows of: a
  // consumer about to wait must not keep slots from the producer.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(queue.try_push(i));
  for (int i = 0; i < 3; ++i) {
    ASSERT_NE(queue.front(), nullptr);
    queue.pop();
  }
  EXPECT_TRUE(queue.empty());
  EXPECT_EQ(queue.size_approx(), 0u);
  for (int i = 0; i < 1024; ++i) ASSERT_TRUE(queue.try_push(i)) << i;
  EXPECT_FALSE(queue.try_push(-1));

  // Same when the consumer pops by a size it knows from elsewhere, without front().
  SpscQueue<int> sized(1024);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(sized.try_push(i));
  for (int i = 0; i < 5; ++i) sized.pop();
  EXPECT_TRUE(sized.empty());
  for (int i = 0; i < 1024; ++i) ASSERT_TRUE(sized.try_push(i)) << i;
}

TEST(SpscQueue, EmptyIsExactForTheConsumerWhileTheReadIndexLags) {
  SpscQueue<int> queue(1024);
  const std::size_t batch = queue.release_batch();
  ASSERT_GT(batch, 3u);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(queue.try_push(i));
  // Two pops with more elements behind them: the published read index may lag, but the
  // queue is not empty and size_approx() over-counts by less than one release batch.
  queue.pop();
  queue.pop();
  EXPECT_FALSE(queue.empty());
  EXPECT_GE(queue.size_approx(), 3u);
  EXPECT_LE(queue.size_approx(), 3u + batch - 1);
  for (int i = 2; i < 5; ++i) {
    EXPECT_FALSE(queue.empty()) << i;
    ASSERT_NE(queue.front(), nullptr);
    EXPECT_EQ(*queue.front(), i);
    queue.pop();
  }
  EXPECT_TRUE(queue.empty());
  EXPECT_EQ(queue.size_approx(), 0u);
  EXPECT_EQ(queue.front(), nullptr);
  // A push after the consumer emptied the ring is seen at once.
  ASSERT_TRUE(queue.try_push(42));
  EXPECT_FALSE(queue.empty());
  EXPECT_EQ(queue.size_approx(), 1u);
}

TEST(SpscQueue, TryPopMovesTheFrontOutAndPops) {
  SpscQueue<std::unique_ptr<int>> queue(4);
  auto out = std::make_unique<int>(-1);
  EXPECT_FALSE(queue.try_pop(out));
  ASSERT_NE(out, nullptr);  // untouched when empty
  EXPECT_EQ(*out, -1);
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(queue.try_push(std::make_unique<int>(i)));
  EXPECT_FALSE(queue.try_push(std::make_unique<int>(99)));
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(queue.try_pop(out)) << i;
    ASSERT_NE(out, nullptr);
    EXPECT_EQ(*out, i);
  }
  EXPECT_TRUE(queue.empty());
  EXPECT_FALSE(queue.try_pop(out));
  EXPECT_EQ(*out, 3);
  // The freed slots are the producer's again.
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(queue.try_push(std::make_unique<int>(i)));
}

TEST(SpscQueue, TryPopDestroysEachElementOnce) {
  Tracked::reset_counters();
  {
    SpscQueue<Tracked> queue(8);
    for (std::uint64_t i = 0; i < 6; ++i) ASSERT_TRUE(queue.try_push(i));
    Tracked out(std::uint64_t{100});
    for (std::uint64_t i = 0; i < 4; ++i) {
      ASSERT_TRUE(queue.try_pop(out));
      EXPECT_EQ(out.value, i);
    }
    EXPECT_EQ(Tracked::live(), 2 + 1);  // two in the queue, plus `out`
  }
  EXPECT_EQ(Tracked::live(), 0);
  EXPECT_EQ(Tracked::bad_destructions.load(), 0);
}

TEST(SpscQueue, CapacityOneWorks) {
  SpscQueue<std::string> queue(1);
  ASSERT_TRUE(queue.try_push("first"));
  EXPECT_FALSE(queue.try_push("second"));
  EXPECT_EQ(*queue.front(), "first");
  queue.pop();
  ASSERT_TRUE(queue.try_push(3, 'x'));  // emplace: std::string(3, 'x')
  EXPECT_EQ(*queue.front(), "xxx");
}

TEST(SpscQueue, MoveOnlyElements) {
  SpscQueue<std::unique_ptr<int>> queue(2);
  ASSERT_TRUE(queue.try_push(std::make_unique<int>(5)));
  std::unique_ptr<int> out = std::move(*queue.front());
  queue.pop();
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(*out, 5);
}

TEST(SpscQueue, RefusedPushConstructsNothing) {
  Tracked::reset_counters();
  {
    SpscQueue<Tracked> queue(2);
    ASSERT_TRUE(queue.try_push(std::uint64_t{1}));
    ASSERT_TRUE(queue.try_push(std::uint64_t{2}));
    EXPECT_EQ(Tracked::constructed.load(), 2);
    EXPECT_FALSE(queue.try_push(std::uint64_t{3}));
    EXPECT_EQ(Tracked::constructed.load(), 2);
  }
  EXPECT_EQ(Tracked::live(), 0);
}

TEST(SpscQueue, PopDestroysAndDestructorDestroysTheRest) {
  Tracked::reset_counters();
  {
    SpscQueue<Tracked> queue(8);
    for (std::uint64_t i = 0; i < 5; ++i) ASSERT_TRUE(queue.try_push(i));
    EXPECT_EQ(Tracked::live(), 5);
    queue.pop();
    queue.pop();
    EXPECT_EQ(Tracked::live(), 3);
    EXPECT_EQ(queue.front()->value, 2u);
  }
  EXPECT_EQ(Tracked::live(), 0);
  EXPECT_EQ(Tracked::constructed.load(), 5);
  EXPECT_EQ(Tracked::bad_destructions.load(), 0);
}

TEST(SpscQueue, TwoThreadStressKeepsOrderAndLifetimes) {
  Tracked::reset_counters();
  std::uint64_t received = 0;
  std::uint64_t out_of_order = 0;
  {
    // A small ring forces frequent full/empty transitions, which exercise the cached-index
    // refresh paths on both sides.
    SpscQueue<Tracked> queue(64);
    std::thread producer([&queue] {
      for (std::uint64_t i = 0; i < kStressItems; ++i) {
        while (!queue.try_push(i)) std::this_thread::yield();
      }
    });
    while (received < kStressItems) {
      Tracked* item = queue.front();
      if (item == nullptr) {
        std::this_thread::yield();
        continue;
      }
      if (item->value != received || item->tag != Tracked::kAliveTag) ++out_of_order;
      queue.pop();
      ++received;
    }
    producer.join();
    EXPECT_TRUE(queue.empty());
    // Leave a few elements behind for the destructor to clean up.
    for (std::uint64_t i = 0; i < 10; ++i) ASSERT_TRUE(queue.try_push(i));
  }
  EXPECT_EQ(received, kStressItems);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(Tracked::constructed.load(), static_cast<std::int64_t>(kStressItems + 10));
  EXPECT_EQ(Tracked::live(), 0);
  EXPECT_EQ(Tracked::bad_destructions.load(), 0);
}

// A ring larger than the release batch with a consumer that stops after fewer pops than a
// batch, waits for the producer, and so on: the producer blocked on "full" must always get the
// space (no lost wake-up of free slots), and every element arrives once, in order. Run with
// Tracked (24-byte slots: a release batch of 2) and with ints (a batch of 8).
std::uint64_t value_of(const Tracked& item) {
  return item.tag == Tracked::kAliveTag ? item.value : ~std::uint64_t{0};
}
std::uint64_t value_of(std::uint32_t item) {
  return item;
}

template <typename Element>
void stress_with_short_bursts(std::size_t min_release_batch, std::uint64_t items) {
  Tracked::reset_counters();
  std::uint64_t received = 0;
  std::uint64_t out_of_order = 0;
  {
    SpscQueue<Element> queue(256);
    ASSERT_GE(queue.release_batch(), min_release_batch);
    std::thread producer([&queue, items] {
      for (std::uint64_t i = 0; i < items; ++i) {
        while (!queue.try_push(i)) std::this_thread::yield();
      }
    });
    const std::uint64_t longest_burst = queue.release_batch() - 1;
    while (received < items) {
      // Pop a short burst (1..release_batch-1), then yield so the producer can refill.
      const std::uint64_t burst = 1 + received % longest_burst;
      for (std::uint64_t i = 0; i < burst && received < items; ++i) {
        Element* item = queue.front();
        if (item == nullptr) break;
        if (value_of(*item) != received) ++out_of_order;
        queue.pop();
        ++received;
      }
      std::this_thread::yield();
    }
    producer.join();
    EXPECT_TRUE(queue.empty());
  }
  EXPECT_EQ(received, items);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(Tracked::live(), 0);
  EXPECT_EQ(Tracked::bad_destructions.load(), 0);
}

TEST(SpscQueue, TwoThreadStressWithBatchedReleaseMakesProgress) {
  // Tracked bursts are single pops (one yield each), so fewer items.
  stress_with_short_bursts<Tracked>(2, kStressItems / 50);
  stress_with_short_bursts<std::uint32_t>(8, kStressItems / 10);
}

// The fused consumer path: every element arrives once and in order, and lifetimes balance.
TEST(SpscQueue, TwoThreadStressWithTryPopKeepsOrderAndLifetimes) {
  Tracked::reset_counters();
  std::uint64_t out_of_order = 0;
  {
    SpscQueue<Tracked> queue(64);
    std::thread producer([&queue] {
      for (std::uint64_t i = 0; i < kStressItems; ++i) {
        while (!queue.try_push(i)) std::this_thread::yield();
      }
    });
    Tracked out(std::uint64_t{0});
    for (std::uint64_t received = 0; received < kStressItems;) {
      if (!queue.try_pop(out)) {
        std::this_thread::yield();
        continue;
      }
      if (out.value != received || out.tag != Tracked::kAliveTag) ++out_of_order;
      ++received;
    }
    producer.join();
    EXPECT_TRUE(queue.empty());
  }
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(Tracked::constructed.load(), static_cast<std::int64_t>(kStressItems + 1));
  EXPECT_EQ(Tracked::live(), 0);
  EXPECT_EQ(Tracked::bad_destructions.load(), 0);
}

// empty() and size_approx() from a third thread while the two sides run: never an impossible
// value (a size above the capacity, or an underflow).
TEST(SpscQueue, ObserverThreadSeesPlausibleSnapshots) {
  SpscQueue<int> queue(16);
  constexpr int kItems = static_cast<int>(kStressItems / 10);
  std::atomic<bool> done{false};
  std::uint64_t impossible = 0;
  std::thread observer([&] {
    while (!done.load(std::memory_order_acquire)) {
      const std::size_t size = queue.size_approx();
      if (size > queue.capacity()) ++impossible;
      (void)queue.empty();
      std::this_thread::yield();
    }
  });
  std::thread producer([&queue] {
    for (int i = 0; i < kItems; ++i) {
      while (!queue.try_push(i)) std::this_thread::yield();
    }
  });
  int expected = 0;
  int value = 0;
  while (expected < kItems) {
    if (!queue.try_pop(value)) {
      std::this_thread::yield();
      continue;
    }
    EXPECT_EQ(value, expected);
    ++expected;
  }
  producer.join();
  done.store(true, std::memory_order_release);
  observer.join();
  EXPECT_EQ(impossible, 0u);
  EXPECT_TRUE(queue.empty());
  EXPECT_EQ(queue.size_approx(), 0u);
}

}  // namespace
}  // namespace alight::engine
