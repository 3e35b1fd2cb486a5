// SpscQueue<T>: a bounded, lock-free, single-producer single-consumer ring.
//
// Datasheet
//   Role        a fast hand-off between two threads (DESIGN.md "Queues"); graph edges use
//               EdgeRing, which also lets the producer evict for drop_oldest.
//   Producer    try_push(args...)  constructs a T in place; false when full (nothing is built).
//   Consumer    front() -> T* or nullptr when empty; pop() destroys the front element.
//   Params      capacity: requested number of elements, rounded up to a power of two (min 1).
//   Memory      one allocation in the constructor: capacity() * sizeof(T) bytes, rounded up to
//               whole cache lines and cache-line aligned; plus the object itself (5 cache lines).
//               Nothing is allocated, locked or thrown after construction (if T's constructor
//               does not throw).
//   Threads     exactly one producer thread and one consumer thread at a time. size_approx()
//               and empty() may be called from any thread and are only a snapshot. The
//               constructor and destructor need the queue to be quiescent.
//   Ordering    acquire/release only: a pushed element is fully constructed before the consumer
//               can see it, and a popped slot is fully destroyed before the producer reuses it.
//   Visibility  a push is visible to the consumer at once. A pop frees its slot for the
//               producer at the latest after release_batch() pops, and at once whenever the
//               consumer has taken every element it knows of (so a waiting consumer never holds
//               back space, and a producer that waits on "full" always makes progress). Until
//               then size_approx() seen from the producer may count up to release_batch() - 1
//               popped elements; empty() is exact for the consumer.
//
// Design (why it is fast):
//   * Indices are free-running 64-bit counters; a slot is `index & mask`. Because the capacity
//     is a power of two, masking replaces a modulo or a compare-and-wrap branch, all capacity()
//     slots are usable (no "one empty slot" sentinel), and `write - read` is the exact size even
//     after the counters wrap at 2^64.
//   * The two shared indices each sit alone on a cache line, each side's private state (its
//     copy of the other side's index, the consumer's own read position) on a line of its own,
//     and the read-only fields (slot pointer, mask) on a fifth. A side's stores then never
//     invalidate a line that the other side reads, and reading the other side's index never
//     takes away a line that this side writes on every call.
//   * Each side keeps a private copy of the other side's index and only re-reads the shared one
//     when the copy says "full" (producer) or "empty" (consumer). In steady streaming this turns
//     one cross-core cache miss per element into one per batch of elements.
//   * The consumer publishes its read index once per release_batch() pops (one cache line of
//     int slots), not after every pop. Measured on the 2-core EPYC VM (docs/benchmarks.md,
//     "Engine queue"): with a per-pop store, a producer waiting on a full ring re-reads the
//     consumer's index line after every pop, so that line bounces between the cores once per
//     element, and throughput fell to 20-45 M ints/s, below Boost's; batching the store makes
//     it one bounce per 16 elements.
#pragma once

#include <atomic>
#include <bit>
#include <cassert>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <new>
#include <stdexcept>
#include <type_traits>
#include <utility>

namespace alight::engine {

// 64 bytes on every x86-64 and on the Cortex-A cores of the Jetson boards we target. We do not
// use std::hardware_destructive_interference_size: GCC warns that its value may change between
// compiler flags, which would silently change this type's layout (and ABI) between targets.
inline constexpr std::size_t kCacheLineBytes = 64;

template <typename T>
class SpscQueue {
  static_assert(std::is_nothrow_destructible_v<T>,
                "pop() and the destructor are noexcept, so T's destructor must be too");
  static_assert(alignof(T) <= kCacheLineBytes, "over-aligned element types are not supported");

 public:
  using value_type = T;

  // Throws std::length_error for a capacity whose storage cannot be addressed, and
  // std::bad_alloc when memory is short: construction happens at graph start, never on the
  // data path.
  explicit SpscQueue(std::size_t requested_capacity)
      : shared_{nullptr, round_up_capacity(requested_capacity) - 1,
                release_batch_for(round_up_capacity(requested_capacity)) - 1} {
    const std::size_t bytes = storage_bytes(shared_.mask + 1);
    shared_.slots = static_cast<T*>(::operator new (bytes, std::align_val_t{kCacheLineBytes}));

    // The five parts must be on five different cache lines.
    static_assert(alignof(SpscQueue) == kCacheLineBytes);
    static_assert(sizeof(SharedLine) == kCacheLineBytes);
    static_assert(sizeof(IndexLine) == kCacheLineBytes);
    static_assert(sizeof(ProducerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(ConsumerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(SpscQueue) == 5 * kCacheLineBytes);
    static_assert(std::atomic<std::size_t>::is_always_lock_free);
  }

  ~SpscQueue() {
    while (front() != nullptr) pop();
    ::operator delete (shared_.slots, storage_bytes(shared_.mask + 1),
                       std::align_val_t{kCacheLineBytes});
  }

  // A queue is shared by address between two threads; copying or moving it while they run
  // would be a bug, so neither is offered.
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;
  SpscQueue(SpscQueue&&) = delete;
  SpscQueue& operator=(SpscQueue&&) = delete;

  // Producer only. Constructs T(args...) in the next free slot; returns false, constructing
  // nothing, when the queue is full. If T's constructor throws, the queue is unchanged.
  template <typename... Args>
  [[nodiscard]] bool try_push(Args&&... args) noexcept(
      std::is_nothrow_constructible_v<T, Args&&...>) {
    static_assert(std::is_constructible_v<T, Args&&...>, "T cannot be built from these args");
    // Only this thread writes write_index, so a relaxed load sees its own latest value.
    const std::size_t write = write_index_.value.load(std::memory_order_relaxed);
    if (write - producer_.cached_read_index > shared_.mask) {
      // Looks full from our stale copy: refresh it. Acquire pairs with pop()'s release, so the
      // consumer's destruction of the slot we are about to reuse happens before we build in it.
      producer_.cached_read_index = read_index_.value.load(std::memory_order_acquire);
      if (write - producer_.cached_read_index > shared_.mask) return false;
    }
    ::new (static_cast<void*>(shared_.slots + (write & shared_.mask)))
        T(std::forward<Args>(args)...);
    // Release publishes the constructed element to the consumer's acquire in front().
    write_index_.value.store(write + 1, std::memory_order_release);
    return true;
  }

  // Consumer only. The oldest element, or nullptr when the queue is empty. The pointer stays
  // valid until pop().
  [[nodiscard]] T* front() noexcept {
    const std::size_t read = consumer_.read_position;
    // A signed difference, not `==`: a caller who knows the size may pop() without front(),
    // which moves `read` past our stale copy; that must also trigger a refresh.
    if (static_cast<std::ptrdiff_t>(consumer_.cached_write_index - read) <= 0) {
      // Looks empty from our stale copy: refresh it. Acquire pairs with try_push()'s release.
      consumer_.cached_write_index = write_index_.value.load(std::memory_order_acquire);
      if (consumer_.cached_write_index == read) return nullptr;
    }
    return std::launder(shared_.slots + (read & shared_.mask));
  }

  // Consumer only. Destroys the front element. Precondition: the queue is not empty (front()
  // returned non-null, or the consumer knows the size from elsewhere).
  void pop() noexcept {
    const std::size_t read = consumer_.read_position;
    assert(read != write_index_.value.load(std::memory_order_acquire) &&
           "pop() on an empty queue: call front() first");
    std::launder(shared_.slots + (read & shared_.mask))->~T();
    const std::size_t next = read + 1;
    consumer_.read_position = next;
    // Publish at a batch boundary, or when we have taken everything we know of (the queue
    // may be empty now, and a producer waiting on "full" must see the space). Release: the
    // destructions above are complete before the producer may reuse their slots.
    if ((next & shared_.release_mask) == 0 ||
        static_cast<std::ptrdiff_t>(consumer_.cached_write_index - next) <= 0) {
      read_index_.value.store(next, std::memory_order_release);
    }
  }

  // Any thread; a snapshot that may be stale by the time it returns. Reading the read index
  // first guarantees write >= read, so the difference cannot underflow.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::size_t read = read_index_.value.load(std::memory_order_acquire);
    const std::size_t write = write_index_.value.load(std::memory_order_acquire);
    const std::size_t size = write - read;
    // The producer may have refilled slots freed after our read-index load.
    return size > capacity() ? capacity() : size;
  }

  // Any thread; exact for the consumer (pop() publishes whenever it takes the last element it
  // knows of, so an empty queue always has its read index published), a snapshot for anyone
  // else.
  [[nodiscard]] bool empty() const noexcept {
    return read_index_.value.load(std::memory_order_acquire) ==
           write_index_.value.load(std::memory_order_acquire);
  }

  // The number of elements the queue holds when full: the requested capacity rounded up to a
  // power of two.
  [[nodiscard]] std::size_t capacity() const noexcept { return shared_.mask + 1; }

  // The most pops after which the producer is guaranteed to see the freed slots: one cache
  // line of slots (at least 1), and at most a quarter of the capacity so that a small ring
  // still frees space in several steps.
  [[nodiscard]] std::size_t release_batch() const noexcept { return shared_.release_mask + 1; }

 private:
  static constexpr std::size_t round_up_capacity(std::size_t requested) {
    if (requested == 0) requested = 1;
    // Largest power of two whose storage bytes still fit in size_t.
    constexpr std::size_t kMaxCapacity =
        std::bit_floor((std::numeric_limits<std::size_t>::max() - kCacheLineBytes) / sizeof(T));
    if (requested > kMaxCapacity) throw std::length_error("SpscQueue: capacity too large");
    return std::bit_ceil(requested);
  }

  static constexpr std::size_t release_batch_for(std::size_t capacity) {
    const std::size_t per_line = kCacheLineBytes / sizeof(T) == 0 ? 1 : kCacheLineBytes / sizeof(T);
    const std::size_t quarter = capacity / 4 == 0 ? 1 : capacity / 4;
    return std::bit_floor(per_line < quarter ? per_line : quarter);
  }

  // Storage is rounded up to whole cache lines, and the block is line-aligned, so no other
  // heap object shares a cache line with the slots (no false sharing at either end).
  static constexpr std::size_t storage_bytes(std::size_t capacity) {
    return (capacity * sizeof(T) + kCacheLineBytes - 1) / kCacheLineBytes * kCacheLineBytes;
  }

  // Written once in the constructor, then only read by both threads: this line stays in the
  // "shared" state in both cores' caches.
  struct alignas(kCacheLineBytes) SharedLine {
    T* slots;
    std::size_t mask;          // capacity - 1
    std::size_t release_mask;  // release_batch - 1 (a power of two minus one)
  };
  // One shared index, alone on its line: written by one side, read by the other only when its
  // private copy runs out.
  struct alignas(kCacheLineBytes) IndexLine {
    std::atomic<std::size_t> value{0};
  };
  // The producer's private copy of the consumer's published read index.
  struct alignas(kCacheLineBytes) ProducerPrivateLine {
    std::size_t cached_read_index = 0;
  };
  // The consumer's private state: its true read position (read_index_ trails it by less than
  // release_batch) and its copy of the producer's write index.
  struct alignas(kCacheLineBytes) ConsumerPrivateLine {
    std::size_t read_position = 0;
    std::size_t cached_write_index = 0;
  };

  SharedLine shared_;
  IndexLine write_index_;  // written by the producer
  ProducerPrivateLine producer_;
  IndexLine read_index_;  // written by the consumer
  ConsumerPrivateLine consumer_;
};

}  // namespace alight::engine
