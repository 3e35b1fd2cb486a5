// The real-time heap (engine/alloc_counter/rt_heap.hpp) on its own, and through the replaced C
// allocator inside a process() call.
#include <gtest/gtest.h>
#include <sys/mman.h>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../../engine/alloc_counter/rt_heap.hpp"
#include "alight/engine/alloc_counter.hpp"
#include "alight/engine/runtime.hpp"

namespace {

using alight::engine::rt_heap::class_size;
using alight::engine::rt_heap::RtHeap;
using alight::engine::rt_heap::size_class;

TEST(RtHeap, SizeClassesHoldTheRequestWithBoundedWaste) {
  int previous = 0;
  for (std::size_t n = 1; n <= (std::size_t{1} << 22); n += 1 + n / 97) {
    const int c = size_class(n);
    ASSERT_GE(c, previous) << n;  // monotone
    previous = c;
    const std::size_t s = class_size(c);
    ASSERT_GE(s, n) << n;
    ASSERT_LE(s, n + n / 4 + 64) << n;  // four steps per octave
    if (c > 0) {
      ASSERT_LT(class_size(c - 1), n) << n;  // the smallest class that fits
    }
    if (s >= 64) {
      ASSERT_EQ(s % 64, 0u) << n;
    }
  }
  EXPECT_EQ(class_size(size_class(0)), 16u);
  EXPECT_EQ(class_size(size_class(257)), 320u);
  EXPECT_EQ(class_size(size_class(513)), 640u);
}

TEST(RtHeap, ReusesAFreedBlockAndKnowsItsOwnPointers) {
  RtHeap h;
  ASSERT_TRUE(h.init(1 << 20, 40));
  bool fresh = false;
  void* a = h.allocate(100, 16, &fresh);
  ASSERT_NE(a, nullptr);
  EXPECT_TRUE(fresh);
  EXPECT_TRUE(h.owns(a));
  EXPECT_EQ(h.block_size(a), 128u);
  int on_stack = 0;
  void* from_glibc = std::malloc(100);
  EXPECT_FALSE(h.owns(&on_stack));
  EXPECT_FALSE(h.owns(from_glibc));
  EXPECT_FALSE(h.owns(nullptr));
  std::free(from_glibc);
  h.release(a);
  void* b = h.allocate(120, 16, &fresh);  // same class
  EXPECT_EQ(b, a);
  EXPECT_FALSE(fresh);
  void* c = h.allocate(120, 16, &fresh);
  EXPECT_NE(c, a);
  EXPECT_TRUE(fresh);
  EXPECT_EQ(h.bytes_created(), 256u);
}

TEST(RtHeap, AlignsAndRefusesWhatItCannotServe) {
  RtHeap h;
  ASSERT_TRUE(h.init(1 << 16, 40));  // 64 KiB slices: blocks up to 64 KiB
  bool fresh = false;
  for (std::size_t n : {1u, 8u, 24u, 100u, 1000u}) {
    void* p = h.allocate(n, 64, &fresh);
    ASSERT_NE(p, nullptr);
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % 64, 0u) << n;
  }
  EXPECT_EQ(h.allocate(8, 128, &fresh), nullptr);       // alignment above 64: glibc's
  EXPECT_EQ(h.allocate(1 << 17, 16, &fresh), nullptr);  // above the largest class
  // A class whose slice is used up refuses further blocks.
  int served = 0;
  while (h.allocate(32 << 10, 16, &fresh) != nullptr) ++served;
  EXPECT_EQ(served, 2);  // 64 KiB slice / 32 KiB blocks
  RtHeap off;
  EXPECT_FALSE(off.enabled());
  EXPECT_EQ(off.allocate(8, 16, &fresh), nullptr);
  EXPECT_FALSE(off.owns(&served));
  EXPECT_FALSE(off.init(3000, 10));  // slice not a power of two
}

// Two threads take and give back blocks of many sizes; blocks also cross threads (one frees
// what the other took). No block may be handed out twice while it is live: each owner writes
// its own pattern beyond the first 8 bytes (where a free block keeps its link) and checks it
// before giving the block away.
TEST(RtHeap, TwoThreadStressNeverHandsOutALiveBlockTwice) {
  RtHeap h;
  ASSERT_TRUE(h.init(1 << 22, 60));
  constexpr int kRounds = 200000;
  std::atomic<void*> mailbox{nullptr};
  std::atomic<int> errors{0};
  auto worker = [&](unsigned seed, bool passes) {
    std::mt19937 rng(seed);
    std::vector<std::pair<std::uint8_t*, std::size_t>> live;
    for (int i = 0; i < kRounds; ++i) {
      if (live.size() < 64 && (rng() & 1)) {
        const std::size_t n = 16 + rng() % 3000;
        bool fresh = false;
        auto* p = static_cast<std::uint8_t*>(h.allocate(n, 16, &fresh));
        if (p == nullptr) continue;
        std::memset(p + 8, static_cast<int>(seed + i) & 0xFF, n - 8);
        p[8] = static_cast<std::uint8_t>(seed);
        live.emplace_back(p, n);
      } else if (!live.empty()) {
        const std::size_t k = rng() % live.size();
        auto [p, n] = live[k];
        live[k] = live.back();
        live.pop_back();
        if (p[8] != static_cast<std::uint8_t>(seed)) errors.fetch_add(1);
        for (std::size_t j = 9; j < n; ++j)
          if (p[j] != p[9]) {
            errors.fetch_add(1);
            break;
          }
        void* expected = nullptr;
        if (passes && mailbox.compare_exchange_strong(expected, p))
          continue;  // the other thread frees it
        h.release(p);
      }
      if (!passes) {
        if (void* q = mailbox.exchange(nullptr)) h.release(q);
      }
    }
    for (auto& [p, n] : live) h.release(p);
  };
  std::thread a(worker, 1u, true), b(worker, 2u, false);
  a.join();
  b.join();
  if (void* q = mailbox.exchange(nullptr)) h.release(q);
  EXPECT_EQ(errors.load(), 0);
  // Freed blocks are reused: at most 64 live blocks per thread plus the one in the mailbox
  // ever coexist, so no class can hold more than 129 blocks (without reuse, 200 000 rounds
  // would create ~150 MB).
  std::size_t bound = 0;
  for (int c = 0; class_size(c) <= class_size(size_class(3016)); ++c) bound += 129 * class_size(c);
  EXPECT_GT(h.bytes_created(), 0u);
  EXPECT_LE(h.bytes_created(), bound);
}

using alight::engine::kSanitizerBuild;

// Through the replaced C allocator: inside process() (as the engine marks it) the requests go
// to the process-wide real-time heap, and every entry point keeps its contract.
TEST(RtHeap, CAllocatorInsideProcessKeepsEveryContract) {
  if (kSanitizerBuild) GTEST_SKIP() << "sanitizer build: no real-time heap";
  if (!alight::engine::alloc_counter_available()) GTEST_SKIP() << "counter not linked";
  alight::engine::alloc_use_rt_heap(true);
  alight::engine::alloc_mark_process(true);
  const std::uint64_t reused0 = alight::engine::alloc_thread_reused_in_process();

  // malloc / free: the second request of a size reuses the first block.
  void* volatile a = std::malloc(1000);
  std::memset(a, 0xAB, 1000);
  std::free(a);
  void* volatile b = std::malloc(1000);
  EXPECT_EQ(b, a);
  // calloc zeroes a reused (dirty) block.
  std::free(b);
  auto* z = static_cast<unsigned char*>(std::calloc(250, 4));
  ASSERT_NE(z, nullptr);
  EXPECT_EQ(static_cast<void*>(z), a);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(z[i], 0) << i;
  // realloc keeps the contents when it grows, and keeps the block when it fits.
  for (int i = 0; i < 1000; ++i) z[i] = static_cast<unsigned char>(i * 7);
  auto* g = static_cast<unsigned char*>(std::realloc(z, 5000));
  ASSERT_NE(g, nullptr);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(g[i], static_cast<unsigned char>(i * 7)) << i;
  EXPECT_EQ(std::realloc(g, 4000), static_cast<void*>(g));
  // Aligned requests.
  void* p64 = nullptr;
  ASSERT_EQ(posix_memalign(&p64, 64, 24), 0);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p64) % 64, 0u);
  void* al = std::aligned_alloc(32, 96);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(al) % 32, 0u);
  void* page = nullptr;
  ASSERT_EQ(posix_memalign(&page, 4096, 100), 0);  // above 64: glibc serves it
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(page) % 4096, 0u);
  EXPECT_GE(alight::engine::alloc_thread_reused_in_process() - reused0, 2u);
  alight::engine::alloc_mark_process(false);

  // Blocks taken inside process() may be grown and freed outside it, on any thread.
  auto* h = static_cast<unsigned char*>(std::realloc(g, 20000));
  ASSERT_NE(h, nullptr);
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(h[i], static_cast<unsigned char>(i * 7)) << i;
  std::thread([&] {
    std::free(h);
    std::free(p64);
    std::free(al);
    std::free(page);
  }).join();
  std::free(nullptr);
  EXPECT_TRUE(alight_alloc_rt_heap_on());
}

std::int64_t resident_kib() {
  std::ifstream f("/proc/self/status");
  std::string key;
  for (std::int64_t v = 0; f >> key;) {
    if (key == "VmRSS:") return (f >> v) ? v : -1;
    f.ignore(1 << 12, '\n');
  }
  return -1;
}

// --mlock and the real-time heap together: memory locked from then on must not commit a large
// MAP_NORESERVE reservation (the heap's, mapped lazily inside process()) when it is mapped;
// only the pages touched are resident. Needs CAP_IPC_LOCK or a large RLIMIT_MEMLOCK.
TEST(RtHeap, LockedMemoryDoesNotCommitTheHeapsReservation) {
  if (kSanitizerBuild) GTEST_SKIP() << "sanitizer build: shadow memory, and no real-time heap";
  std::string why;
  if (!alight::engine::lock_process_memory(&why)) GTEST_SKIP() << "cannot lock memory: " << why;
  const std::int64_t before = resident_kib();
  constexpr std::size_t kReserve = std::size_t{1} << 30;  // 1 GiB, as one size class's slice
  void* p = mmap(nullptr, kReserve, PROT_READ | PROT_WRITE,
                 MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  const std::int64_t after_map = resident_kib();
  if (p != MAP_FAILED) static_cast<volatile char*>(p)[12345] = 1;
  const std::int64_t after_touch = resident_kib();
  if (p != MAP_FAILED) munmap(p, kReserve);
  munlockall();
  ASSERT_NE(p, MAP_FAILED);
  ASSERT_GE(before, 0);
  EXPECT_LT(after_map - before, 64 * 1024) << "KiB committed by mapping 1 GiB";
  EXPECT_LT(after_touch - before, 64 * 1024) << "KiB resident after touching one page";
}

}  // namespace
