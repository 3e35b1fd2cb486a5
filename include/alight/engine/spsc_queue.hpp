// SpscQueue<T>: a bounded, lock-free, single-producer single-consumer ring.
//
// Datasheet
//   Role        a fast hand-off between two threads (DESIGN.md "Queues"); graph edges use
//               EdgeRing, which also lets the producer evict for drop_oldest.
//   Producer    try_push(args...)  constructs a T in place; false when full (nothing is built).
//   Consumer    front() -> T* or nullptr when empty; pop() destroys the front element;
//               try_pop(T&) moves the front element out and pops it in one call (false when
//               empty).
//   Params      capacity: requested number of elements, rounded up to a power of two (min 1,
//               max 2^31).
//   Memory      one allocation in the constructor: capacity() slots of sizeof(T) + 4 bytes
//               (a publication word; rounded up to T's alignment: 8 bytes per int, 40 per
//               32-byte struct of 8-byte fields), rounded up to whole cache lines and cache-line
//               aligned; plus the object itself (5 cache lines). Nothing is allocated, locked or
//               thrown after construction (if T's constructor does not throw).
//   Threads     exactly one producer thread and one consumer thread at a time. size_approx()
//               and empty() may be called from any thread and are only a snapshot. The
//               constructor and destructor need the queue to be quiescent.
//   Ordering    acquire/release only: a pushed element is fully constructed before the consumer
//               can see it, and a popped slot is fully destroyed before the producer reuses it.
//   Visibility  a push is visible to the consumer at once. A pop frees its slot for the
//               producer at the latest after release_batch() pops, and at once whenever the
//               consumer has taken every element it can see (so a waiting consumer never holds
//               back space, and a producer that waits on "full" always makes progress). Until
//               then size_approx() may count up to release_batch() - 1 popped elements; empty()
//               is exact for the consumer and the producer.
//   Waiting     a front() or try_pop() that finds the queue empty executes one CPU pause
//               instruction (tens of ns) before it returns, see "Design".
//   Measured    2-core EPYC VM (loaded), ints, both threads pinned, medians of 5
//               (docs/benchmarks.md, "Engine queue"): 117-213 M ints/s at capacity 1024 and
//               65536, 1.5-3.1x boost::lockfree::spsc_queue in the same run (>= 2x in half the
//               cases); round trip 0.35-0.42 us vs Boost's 0.81-0.97 us.
//
// Design (why it is fast):
//   * Each slot carries its own publication word, the slot's `turn`: the producer builds the
//     element, then stores the element's index + 1 (mod 2^32) in the turn with release; the
//     consumer tests the turn of its next slot with acquire (FastForward / B-Queue style). So
//     the consumer never reads the producer's index: the only lines that move from the producer
//     to the consumer are the slot lines themselves, which it has to read anyway. (With a shared
//     write index, a consumer close behind the producer re-read that index line after nearly
//     every element, and the line went back and forth between the cores: 1.0-1.7x Boost.)
//     A turn left from the previous lap differs from the expected one by capacity(), which is
//     why the capacity is at most 2^31.
//   * The producer still learns of free space from the consumer's published read index, and
//     keeps a private copy of it that it refreshes only when the copy says "full". The consumer
//     publishes once per release_batch() pops (one cache line of slots) and whenever the next
//     slot is not yet published, so a producer waiting on a full ring re-reads the index line
//     once per line of slots, not once per element.
//   * A consumer that finds its slot empty pauses once before returning ("temporal slipping"):
//     a consumer polling the very line the producer is writing takes that line away from it
//     on every poll; the pause halves the round trip (0.62 -> 0.36 us) and costs nothing in
//     throughput.
//   * The producer's write index is still stored on every push, for size_approx() and empty()
//     only; no one reads it on the fast path, so its line stays in the producer's cache.
//   * Indices are free-running 64-bit counters; a slot is `index & mask` (power-of-two
//     capacity: no modulo, all capacity() slots usable). The two shared indices, each side's
//     private state and the read-only fields sit on five separate cache lines.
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

#include "alight/engine/spin_pause.hpp"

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

  // An element's storage and its publication word. turn == turn_of(i) means "element i is
  // built and may be read"; any other value means "not yet" (it is then the turn of the
  // element this slot held one lap earlier, or 0 before the first lap).
  struct Slot {
    alignas(T) unsigned char storage[sizeof(T)];
    std::atomic<std::uint32_t> turn{0};
  };

 public:
  using value_type = T;

  // Throws std::length_error for a capacity above 2^31 or whose storage cannot be addressed,
  // and std::bad_alloc when memory is short: construction happens at graph start, never on
  // the data path.
  explicit SpscQueue(std::size_t requested_capacity)
      : shared_{nullptr, round_up_capacity(requested_capacity) - 1,
                release_batch_for(round_up_capacity(requested_capacity)) - 1} {
    const std::size_t capacity = shared_.mask + 1;
    shared_.slots = static_cast<Slot*>(
        ::operator new (storage_bytes(capacity), std::align_val_t{kCacheLineBytes}));
    for (std::size_t i = 0; i < capacity; ++i) ::new (static_cast<void*>(shared_.slots + i)) Slot;

    // The five parts must be on five different cache lines.
    static_assert(alignof(SpscQueue) == kCacheLineBytes);
    static_assert(sizeof(SharedLine) == kCacheLineBytes);
    static_assert(sizeof(IndexLine) == kCacheLineBytes);
    static_assert(sizeof(ProducerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(ConsumerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(SpscQueue) == 5 * kCacheLineBytes);
    static_assert(std::atomic<std::size_t>::is_always_lock_free);
    static_assert(std::atomic<std::uint32_t>::is_always_lock_free);
    static_assert(std::is_trivially_destructible_v<Slot>);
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
    // Fields into locals: after an acquire load the compiler would otherwise re-read them.
    Slot* const slots = shared_.slots;
    const std::size_t mask = shared_.mask;
    // Only this thread writes write_index, so a relaxed load sees its own latest value.
    const std::size_t write = write_index_.value.load(std::memory_order_relaxed);
    if (write - producer_.cached_read_index > mask) {
      // Looks full from our stale copy: refresh it. Acquire pairs with the consumer's release
      // of the read index, so its destruction of the slot we are about to reuse happens before
      // we build in it.
      const std::size_t read = read_index_.value.load(std::memory_order_acquire);
      producer_.cached_read_index = read;
      if (write - read > mask) return false;
    }
    Slot& slot = slots[write & mask];
    ::new (static_cast<void*>(slot.storage)) T(std::forward<Args>(args)...);
    // The index first, then the turn: whoever sees the turn (the consumer) or a read index
    // derived from it (size_approx) also sees a write index that counts this element.
    write_index_.value.store(write + 1, std::memory_order_release);
    // Release publishes the constructed element to the consumer's acquire of the turn.
    slot.turn.store(turn_of(write), std::memory_order_release);
    return true;
  }

  // Consumer only. The oldest element, or nullptr when the queue is empty. The pointer stays
  // valid until pop().
  [[nodiscard]] T* front() noexcept {
    const std::size_t read = consumer_.read_position;
    Slot& slot = shared_.slots[read & shared_.mask];
    if (slot.turn.load(std::memory_order_acquire) != turn_of(read)) {
      spin_pause();  // see "Design": do not poll the producer's line at full rate
      return nullptr;
    }
    return element(slot);
  }

  // Consumer only. Destroys the front element. Precondition: the queue is not empty (front()
  // returned non-null, or the consumer knows the size from elsewhere).
  void pop() noexcept {
    Slot* const slots = shared_.slots;
    const std::size_t mask = shared_.mask;
    const std::size_t read = consumer_.read_position;
    assert(slots[read & mask].turn.load(std::memory_order_acquire) == turn_of(read) &&
           "pop() on an empty queue: call front() first");
    element(slots[read & mask])->~T();
    advance_read_position(slots, mask, read + 1);
  }

  // Consumer only. Moves the front element into `out` and pops it; false, leaving `out`
  // untouched, when the queue is empty. One test of the slot's turn instead of two
  // (front() + pop()). If T's move assignment throws, the element stays in the queue.
  [[nodiscard]] bool try_pop(T& out) noexcept(std::is_nothrow_move_assignable_v<T>) {
    static_assert(std::is_move_assignable_v<T>, "try_pop(T&) needs a move-assignable T");
    Slot* const slots = shared_.slots;
    const std::size_t mask = shared_.mask;
    const std::size_t read = consumer_.read_position;
    Slot& slot = slots[read & mask];
    if (slot.turn.load(std::memory_order_acquire) != turn_of(read)) {
      spin_pause();
      return false;
    }
    T* value = element(slot);
    out = std::move(*value);
    value->~T();
    advance_read_position(slots, mask, read + 1);
    return true;
  }

  // Any thread; a snapshot that may be stale by the time it returns. Reading the read index
  // first guarantees write >= read (try_push stores the write index before the turn that
  // lets the consumer move past it), so the difference cannot underflow.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::size_t read = read_index_.value.load(std::memory_order_acquire);
    const std::size_t write = write_index_.value.load(std::memory_order_acquire);
    const std::size_t size = write - read;
    // The producer may have refilled slots freed after our read-index load.
    return size > capacity() ? capacity() : size;
  }

  // Any thread; exact for the consumer and the producer, a snapshot for anyone else. The
  // published read index lags the consumer only while the consumer has seen a next element
  // (pop publishes whenever the next slot is not yet published), so "the slot at the published
  // read index holds its element" means "not empty".
  [[nodiscard]] bool empty() const noexcept {
    const std::size_t read = read_index_.value.load(std::memory_order_acquire);
    const bool published =
        shared_.slots[read & shared_.mask].turn.load(std::memory_order_acquire) == turn_of(read);
    // A third thread's `read` may be stale by a whole lap, and the slot then already reused:
    // if the consumer moved meanwhile, fall back to comparing the two indices.
    if (read_index_.value.load(std::memory_order_acquire) == read) return !published;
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

  // Bytes per slot: sizeof(T) plus the 4-byte turn, rounded up to T's alignment.
  static constexpr std::size_t slot_bytes() noexcept { return sizeof(Slot); }

 private:
  static constexpr std::uint32_t turn_of(std::size_t index) noexcept {
    return static_cast<std::uint32_t>(index + 1);
  }

  static T* element(Slot& slot) noexcept {
    return std::launder(reinterpret_cast<T*>(slot.storage));
  }

  // The element before `next` has been destroyed: move past it, and publish the new read
  // position at a batch boundary, or when the next slot is not published yet (we have taken
  // everything we can see; a producer waiting on "full" must see the space). Release: the
  // destructions are complete before the producer may reuse their slots.
  void advance_read_position(Slot* slots, std::size_t mask, std::size_t next) noexcept {
    consumer_.read_position = next;
    if ((next & shared_.release_mask) == 0 ||
        slots[next & mask].turn.load(std::memory_order_acquire) != turn_of(next)) {
      read_index_.value.store(next, std::memory_order_release);
    }
  }

  static constexpr std::size_t round_up_capacity(std::size_t requested) {
    if (requested == 0) requested = 1;
    // Turns are 32 bits: a previous lap's turn must differ from the current one.
    constexpr std::size_t kMaxByTurn = std::size_t{1} << 31;
    // Largest power of two whose storage bytes still fit in size_t.
    constexpr std::size_t kMaxByBytes =
        std::bit_floor((std::numeric_limits<std::size_t>::max() - kCacheLineBytes) / sizeof(Slot));
    constexpr std::size_t kMaxCapacity = kMaxByTurn < kMaxByBytes ? kMaxByTurn : kMaxByBytes;
    if (requested > kMaxCapacity) throw std::length_error("SpscQueue: capacity too large");
    return std::bit_ceil(requested);
  }

  static constexpr std::size_t release_batch_for(std::size_t capacity) {
    const std::size_t per_line =
        kCacheLineBytes / sizeof(Slot) == 0 ? 1 : kCacheLineBytes / sizeof(Slot);
    const std::size_t quarter = capacity / 4 == 0 ? 1 : capacity / 4;
    return std::bit_floor(per_line < quarter ? per_line : quarter);
  }

  // Storage is rounded up to whole cache lines, and the block is line-aligned, so no other
  // heap object shares a cache line with the slots (no false sharing at either end).
  static constexpr std::size_t storage_bytes(std::size_t capacity) {
    return (capacity * sizeof(Slot) + kCacheLineBytes - 1) / kCacheLineBytes * kCacheLineBytes;
  }

  // Written once in the constructor, then only read by both threads: this line stays in the
  // "shared" state in both cores' caches.
  struct alignas(kCacheLineBytes) SharedLine {
    Slot* slots;
    std::size_t mask;          // capacity - 1
    std::size_t release_mask;  // release_batch - 1 (a power of two minus one)
  };
  // One shared index, alone on its line.
  struct alignas(kCacheLineBytes) IndexLine {
    std::atomic<std::size_t> value{0};
  };
  // The producer's private copy of the consumer's published read index.
  struct alignas(kCacheLineBytes) ProducerPrivateLine {
    std::size_t cached_read_index = 0;
  };
  // The consumer's true read position (read_index_ trails it by less than release_batch).
  struct alignas(kCacheLineBytes) ConsumerPrivateLine {
    std::size_t read_position = 0;
  };

  SharedLine shared_;
  IndexLine write_index_;  // written by the producer; read only by size_approx() and empty()
  ProducerPrivateLine producer_;
  IndexLine read_index_;  // written by the consumer, read by the producer when it looks full
  ConsumerPrivateLine consumer_;
};

}  // namespace alight::engine
