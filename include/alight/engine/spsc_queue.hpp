// SpscQueue<T>: a bounded, lock-free, single-producer single-consumer ring.
//
// Datasheet
//   Role        the edge between two stage threads (DESIGN.md "Queues").
//   Producer    try_push(args...)  constructs a T in place; false when full (nothing is built).
//   Consumer    front() -> T* or nullptr when empty; pop() destroys the front element.
//   Params      capacity: requested number of elements, rounded up to a power of two (min 1).
//   Memory      one allocation in the constructor: capacity() * sizeof(T) bytes, rounded up to
//               whole cache lines and cache-line aligned; plus the object itself (3 cache lines).
//               Nothing is allocated, locked or thrown after construction (if T's constructor
//               does not throw).
//   Threads     exactly one producer thread and one consumer thread at a time. size_approx()
//               and empty() may be called from any thread and are only a snapshot. The
//               constructor and destructor need the queue to be quiescent.
//   Ordering    acquire/release only: a pushed element is fully constructed before the consumer
//               can see it, and a popped slot is fully destroyed before the producer reuses it.
//
// Design (why it is fast):
//   * Indices are free-running 64-bit counters; a slot is `index & mask`. Because the capacity
//     is a power of two, masking replaces a modulo or a compare-and-wrap branch, all capacity()
//     slots are usable (no "one empty slot" sentinel), and `write - read` is the exact size even
//     after the counters wrap at 2^64.
//   * The producer's state and the consumer's state each sit on their own cache line, and the
//     read-only fields (slot pointer, mask) on a third one, so neither side's stores invalidate
//     the line that the other side reads on every call.
//   * Each side keeps a private copy of the other side's index and only re-reads the shared one
//     when the copy says "full" (producer) or "empty" (consumer). In steady streaming this turns
//     one cross-core cache miss per element into one per batch of elements.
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
      : shared_{nullptr, round_up_capacity(requested_capacity) - 1} {
    const std::size_t bytes = storage_bytes(shared_.mask + 1);
    shared_.slots = static_cast<T*>(::operator new (bytes, std::align_val_t{kCacheLineBytes}));

    // The three parts must be on three different cache lines, in this order.
    static_assert(alignof(SpscQueue) == kCacheLineBytes);
    static_assert(sizeof(SharedLine) == kCacheLineBytes);
    static_assert(sizeof(ProducerLine) == kCacheLineBytes);
    static_assert(sizeof(ConsumerLine) == kCacheLineBytes);
    static_assert(sizeof(SpscQueue) == 3 * kCacheLineBytes);
    static_assert(std::atomic<std::size_t>::is_always_lock_free);
    assert(reinterpret_cast<const char*>(&consumer_) - reinterpret_cast<const char*>(&producer_) ==
           static_cast<std::ptrdiff_t>(kCacheLineBytes));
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
    const std::size_t write = producer_.write_index.load(std::memory_order_relaxed);
    if (write - producer_.cached_read_index > shared_.mask) {
      // Looks full from our stale copy: refresh it. Acquire pairs with pop()'s release, so the
      // consumer's destruction of the slot we are about to reuse happens before we build in it.
      producer_.cached_read_index = consumer_.read_index.load(std::memory_order_acquire);
      if (write - producer_.cached_read_index > shared_.mask) return false;
    }
    ::new (static_cast<void*>(shared_.slots + (write & shared_.mask)))
        T(std::forward<Args>(args)...);
    // Release publishes the constructed element to the consumer's acquire in front().
    producer_.write_index.store(write + 1, std::memory_order_release);
    return true;
  }

  // Consumer only. The oldest element, or nullptr when the queue is empty. The pointer stays
  // valid until pop().
  [[nodiscard]] T* front() noexcept {
    const std::size_t read = consumer_.read_index.load(std::memory_order_relaxed);
    // A signed difference, not `==`: a caller who knows the size may pop() without front(),
    // which moves `read` past our stale copy; that must also trigger a refresh.
    if (static_cast<std::ptrdiff_t>(consumer_.cached_write_index - read) <= 0) {
      // Looks empty from our stale copy: refresh it. Acquire pairs with try_push()'s release.
      consumer_.cached_write_index = producer_.write_index.load(std::memory_order_acquire);
      if (consumer_.cached_write_index == read) return nullptr;
    }
    return std::launder(shared_.slots + (read & shared_.mask));
  }

  // Consumer only. Destroys the front element. Precondition: the queue is not empty (front()
  // returned non-null, or the consumer knows the size from elsewhere).
  void pop() noexcept {
    const std::size_t read = consumer_.read_index.load(std::memory_order_relaxed);
    assert(read != producer_.write_index.load(std::memory_order_acquire) &&
           "pop() on an empty queue: call front() first");
    std::launder(shared_.slots + (read & shared_.mask))->~T();
    // Release: the destruction above is complete before the producer may reuse the slot.
    consumer_.read_index.store(read + 1, std::memory_order_release);
  }

  // Any thread; a snapshot that may be stale by the time it returns. Reading the read index
  // first guarantees write >= read, so the difference cannot underflow.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::size_t read = consumer_.read_index.load(std::memory_order_acquire);
    const std::size_t write = producer_.write_index.load(std::memory_order_acquire);
    const std::size_t size = write - read;
    // The producer may have refilled slots freed after our read-index load.
    return size > capacity() ? capacity() : size;
  }

  // Any thread; exact for the consumer (nothing to read), a snapshot for anyone else.
  [[nodiscard]] bool empty() const noexcept {
    return consumer_.read_index.load(std::memory_order_acquire) ==
           producer_.write_index.load(std::memory_order_acquire);
  }

  // The number of elements the queue holds when full: the requested capacity rounded up to a
  // power of two.
  [[nodiscard]] std::size_t capacity() const noexcept { return shared_.mask + 1; }

 private:
  static constexpr std::size_t round_up_capacity(std::size_t requested) {
    if (requested == 0) requested = 1;
    // Largest power of two whose storage bytes still fit in size_t.
    constexpr std::size_t kMaxCapacity =
        std::bit_floor((std::numeric_limits<std::size_t>::max() - kCacheLineBytes) / sizeof(T));
    if (requested > kMaxCapacity) throw std::length_error("SpscQueue: capacity too large");
    return std::bit_ceil(requested);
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
    std::size_t mask;  // capacity - 1
  };
  // Written only by the producer. The consumer reads write_index; cached_read_index is private
  // to the producer and rides on the line the producer owns anyway.
  struct alignas(kCacheLineBytes) ProducerLine {
    std::atomic<std::size_t> write_index{0};
    std::size_t cached_read_index = 0;
  };
  // Written only by the consumer, mirror image of ProducerLine.
  struct alignas(kCacheLineBytes) ConsumerLine {
    std::atomic<std::size_t> read_index{0};
    std::size_t cached_write_index = 0;
  };

  SharedLine shared_;
  ProducerLine producer_;
  ConsumerLine consumer_;
};

}  // namespace alight::engine
