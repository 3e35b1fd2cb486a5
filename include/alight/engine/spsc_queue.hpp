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
//               max 2^31); push fails with exactly capacity() elements in the queue.
//   Memory      one allocation in the constructor: line_count() lines of line_bytes(). A line
//               is one 64-byte cache line holding a 4-byte publication counter and
//               slots_per_line() elements (15 ints, 7 pointers; (64 - max(4, alignof(T))) /
//               sizeof(T)), or, when fewer than two elements fit, one element plus its counter
//               (40 bytes for a 32-byte struct of 8-byte fields). line_count() is
//               (capacity + slots_per_line - 2) / slots_per_line + 1 (70 lines = 4480 bytes
//               for 1024 ints); the block is cache-line aligned. Plus the object itself (5
//               cache lines). Nothing is allocated, locked or thrown after construction (if
//               T's constructor does not throw).
//   Threads     exactly one producer thread and one consumer thread at a time. size_approx()
//               and empty() may be called from any thread and are only a snapshot. The
//               constructor and destructor need the queue to be quiescent.
//   Ordering    acquire/release only: a pushed element is fully constructed before the consumer
//               can see it, and a popped slot is fully destroyed before the producer reuses it.
//   Visibility  a push is visible to the consumer at once. A pop frees its slot for the
//               producer at the latest after release_batch() pops (one line of slots, at most a
//               quarter of the capacity), and at once whenever the consumer has taken every
//               element it knows of (so a waiting consumer never holds back space, and a
//               producer that waits on "full" always makes progress). Until then size_approx()
//               may count up to release_batch() - 1 popped elements; empty() is exact for the
//               consumer and the producer.
//   Waiting     a front() or try_pop() that finds the queue empty executes one CPU pause
//               instruction (tens of ns) before it returns, see "Design".
//   Measured    2-core EPYC VM, ints, both threads pinned, medians of 5: 216-487 M ints/s at
//               capacity 1024 and 65536, 2.9-8.1x boost::lockfree::spsc_queue in the same run;
//               round trip 0.35-0.40 us vs Boost's 0.74-0.91 us. The figures, their command,
//               date and load: docs/benchmarks.md, "Engine queue".
//
// Design (why it is fast):
//   * Per-line publication. The ring is a sequence of lines; each line carries one 32-bit
//     `published` counter next to its slots. The producer builds element p in its slot, then
//     stores (p + 1) mod 2^32 in that line's counter (release). The consumer, when it has used
//     up what it knows of its line, loads the counter once (acquire) and then pops every
//     element up to it without another load: one acquire per burst, not per element, and the
//     only lines that move from the producer to the consumer are the data lines it has to read
//     anyway (the counter is in them). The consumer never reads the producer's index. With
//     one 4-byte word per line instead of one per slot, an int line holds 15 elements instead
//     of 8, so each line crossing between the cores carries almost twice the data.
//   * Positions are free-running 64-bit counters. Position p lives in line (p / K) mod
//     line_count(), slot p mod K (K = slots_per_line()); both sides step (line, slot)
//     incrementally, so there is no division on the fast path, and the logical capacity stays
//     the requested power of two, independent of K.
//   * Why line_count() = (N + K - 2) / K + 1 lines (N = capacity): the producer must never
//     store into the counter of a line whose previous-lap slots the consumer has not finished,
//     or the consumer would read a next-lap counter. The consumer at position r = aK + i
//     (0 <= i < K) is in line a; the producer writes only positions w <= r + N - 1, in lines
//     floor(w / K) <= a + floor((i + N - 1) / K) <= a + floor((N + K - 2) / K) = a +
//     line_count() - 1. So it writes to line a itself (the same lap) or to lines the consumer
//     has left, never to line a + line_count(), the same memory one lap on. (A published read
//     index only lags the consumer, which makes the producer's bound tighter, not looser.)
//     The test DeepRingOfManyLapsNeverCorruptsTheLineTheConsumerIsIn checks the edge case.
//   * Telling laps apart: in its own line the consumer reads either the current lap's counter
//     (p + 1 for some p >= r in that line, so counter - r in [0, K - i]), the previous lap's
//     final counter, (a - line_count() + 1) * K, or 0 before the first lap. The last two give
//     counter - r mod 2^32 >= 2^32 - N - 2K, so "(counter - r) mod 2^32 in [1, K]" means
//     "published" for any capacity up to 2^31 (unsigned arithmetic, no sign trick needed).
//   * The producer still learns of free space from the consumer's published read index, and
//     keeps a private copy of it that it refreshes only when the copy says "full". The
//     consumer publishes whenever it has used up the elements it knows of: at the end of each
//     line (so one index store per K pops), at the end of a shorter burst, and, for rings
//     smaller than 4K, after at most release_batch() pops (the consumer then caps what it
//     takes from one counter load at release_batch()).
//   * A consumer that finds its line empty pauses once before returning ("temporal
//     slipping"): a consumer polling the very line the producer is writing takes that line away
//     from it on every poll; the pause halves the round trip and costs nothing in throughput.
//   * Few stores per push: the element, the counter, and the slot number in the producer's
//     private line (the position is line start + slot). The shared write index holds only the
//     producer's line start and is stored once per line; size_approx() adds what that line's
//     counter says. A store to a line the consumer holds waits in the core's store buffer until
//     the line comes back; with five stores per push (as first written: also the position and
//     a write index per push) that buffer held about one line of pushes (our reading; the VM
//     has no PMU to confirm it), and a ring that was not full ran at 140-160 M ints/s instead
//     of 230-240 (stand-alone harness, alternating).
//   * The producer asks for write ownership of the line kPrefetchLines ahead (PREFETCHW on
//     x86-64, PRFM PSTL1KEEP on AArch64) as it enters each line, but only when its copy of
//     the read index says the consumer has left that line. Each line the producer enters was
//     last read by the consumer, a lap ago, so its first store waits for a cross-core
//     ownership transfer; asked for early, several transfers are in flight at once instead of
//     one per line, one after another. The test keeps the hint away from a line the consumer
//     may still read, where it would take the line from under it. It took throughput from
//     133-220 to 250-460 M ints/s in a stand-alone copy (docs/benchmarks.md, "Producer-side
//     write prefetch"); the round trip did not change.
//   * The two shared indices, each side's private state and the read-only fields sit on five
//     separate cache lines.
//   * For an element too big to share a line (K = 1) this is the per-slot design: each slot
//     carries its own counter (FastForward / B-Queue style), and each pop is published.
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

  // The slots start after the counter, at T's alignment.
  static constexpr std::size_t kHeaderBytes = alignof(T) > sizeof(std::uint32_t)
                                                  ? alignof(T)
                                                  : sizeof(std::uint32_t);
  static constexpr std::size_t kFitInCacheLine = sizeof(T) <= kCacheLineBytes - kHeaderBytes
                                                     ? (kCacheLineBytes - kHeaderBytes) / sizeof(T)
                                                     : 0;
  // K: elements per line. Below two, a 64-byte line would only waste space: one element and
  // its counter then make a (packed) line of their own.
  static constexpr std::size_t kSlotsPerLine = kFitInCacheLine >= 2 ? kFitInCacheLine : 1;
  static constexpr std::size_t kLineAlign = kSlotsPerLine > 1 ? kCacheLineBytes : kHeaderBytes;

  // K slots and their publication counter. published == (p + 1) mod 2^32 means "elements up
  // to position p (those of this line and lap) are built and may be read".
  struct alignas(kLineAlign) Line {
    std::atomic<std::uint32_t> published{0};
    alignas(T) unsigned char storage[kSlotsPerLine * sizeof(T)];
  };

 public:
  using value_type = T;

  // Throws std::length_error for a capacity above 2^31 or whose storage cannot be addressed,
  // and std::bad_alloc when memory is short: construction happens at graph start, never on
  // the data path.
  explicit SpscQueue(std::size_t requested_capacity) {
    const std::size_t capacity = round_up_capacity(requested_capacity);
    const std::size_t line_count = line_count_for(capacity);
    Line* const lines = static_cast<Line*>(
        ::operator new (line_count * sizeof(Line), std::align_val_t{kCacheLineBytes}));
    for (std::size_t i = 0; i < line_count; ++i) ::new (static_cast<void*>(lines + i)) Line;
    shared_.lines = lines;
    shared_.lines_end = lines + line_count;
    shared_.mask = capacity - 1;
    shared_.release_batch = static_cast<std::uint32_t>(release_batch_for(capacity));
    producer_.line = lines;
    consumer_.line = lines;

    // The five parts must be on five different cache lines.
    static_assert(alignof(SpscQueue) == kCacheLineBytes);
    static_assert(sizeof(SharedLine) == kCacheLineBytes);
    static_assert(sizeof(IndexLine) == kCacheLineBytes);
    static_assert(sizeof(ProducerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(ConsumerPrivateLine) == kCacheLineBytes);
    static_assert(sizeof(SpscQueue) == 5 * kCacheLineBytes);
    static_assert(kSlotsPerLine == 1 || sizeof(Line) == kCacheLineBytes);
    static_assert(offsetof(Line, storage) == kHeaderBytes);
    static_assert(std::atomic<std::size_t>::is_always_lock_free);
    static_assert(std::atomic<std::uint32_t>::is_always_lock_free);
    static_assert(std::is_trivially_destructible_v<Line>);
  }

  ~SpscQueue() {
    while (front() != nullptr) pop();
    ::operator delete (shared_.lines, line_count() * sizeof(Line),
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
    const std::size_t line_start = producer_.line_start;
    const std::uint32_t slot = producer_.slot;
    Line* const line = producer_.line;
    const std::size_t write = line_start + slot;
    if (write - producer_.cached_read_index > shared_.mask) {
      // Looks full from our stale copy: refresh it. Acquire pairs with the consumer's release
      // of the read index, so its destruction of the slot we are about to reuse happens before
      // we build in it.
      const std::size_t read = read_index_.value.load(std::memory_order_acquire);
      producer_.cached_read_index = read;
      if (write - read > shared_.mask) return false;
    }
    ::new (static_cast<void*>(line->storage + slot * sizeof(T))) T(std::forward<Args>(args)...);
    // Release publishes this element, and every earlier one of the line, to the consumer's
    // acquire of the counter. Two stores per push (the element and the counter) and one to our
    // private line: see "Design" for why every store counts.
    line->published.store(static_cast<std::uint32_t>(write + 1), std::memory_order_release);
    if (slot + 1 == kSlotsPerLine) {
      producer_.slot = 0;
      prefetch_for_write_ahead(line, line_start);
      producer_.line = next_line(line);
      producer_.line_start = line_start + kSlotsPerLine;
      // After the counter: whoever sees this line start (size_approx) finds the line it left
      // complete.
      write_index_.value.store(line_start + kSlotsPerLine, std::memory_order_release);
    } else {
      producer_.slot = slot + 1;
    }
    return true;
  }

  // Consumer only. The oldest element, or nullptr when the queue is empty. The pointer stays
  // valid until pop().
  [[nodiscard]] T* front() noexcept {
    if (consumer_.slot == consumer_.known_end && !learn_published()) {
      spin_pause();  // see "Design": do not poll the producer's line at full rate
      return nullptr;
    }
    return element(consumer_.line, consumer_.slot);
  }

  // Consumer only. Destroys the front element. Precondition: the queue is not empty (front()
  // returned non-null, or the consumer knows the size from elsewhere).
  void pop() noexcept {
    if (consumer_.slot == consumer_.known_end) {
      // Popped by a size known from elsewhere, without front(): learn the counter now.
      [[maybe_unused]] const bool published = learn_published();
      assert(published && "pop() on an empty queue: call front() first");
    }
    element(consumer_.line, consumer_.slot)->~T();
    advance_read_position();
  }

  // Consumer only. Moves the front element into `out` and pops it; false, leaving `out`
  // untouched, when the queue is empty. One test instead of two (front() + pop()). If T's
  // move assignment throws, the element stays in the queue.
  [[nodiscard]] bool try_pop(T& out) noexcept(std::is_nothrow_move_assignable_v<T>) {
    static_assert(std::is_move_assignable_v<T>, "try_pop(T&) needs a move-assignable T");
    if (consumer_.slot == consumer_.known_end && !learn_published()) {
      spin_pause();
      return false;
    }
    T* value = element(consumer_.line, consumer_.slot);
    out = std::move(*value);
    value->~T();
    advance_read_position();
    return true;
  }

  // Any thread; a snapshot that may be stale by the time it returns. Reading the read index
  // first guarantees write >= read (try_push stores the write index before the counter that
  // lets the consumer move past it), so the difference cannot underflow.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::size_t read = read_index_.value.load(std::memory_order_acquire);
    const std::size_t write = write_position_approx();
    // The producer may have refilled slots freed after our read-index load, or (a third
    // thread's stale view) a line may have been reused meanwhile.
    if (write < read) return 0;
    const std::size_t size = write - read;
    return size > capacity() ? capacity() : size;
  }

  // Any thread; exact for the consumer and the producer, a snapshot for anyone else. The
  // published read index lags the consumer only while the consumer knows of a next element
  // (it publishes whenever it has used up what it knows of), so "the element at the published
  // read index is published" means "not empty".
  [[nodiscard]] bool empty() const noexcept {
    const std::size_t read = read_index_.value.load(std::memory_order_acquire);
    const Line& line = shared_.lines[(read / kSlotsPerLine) % line_count()];
    const bool published =
        is_published(line.published.load(std::memory_order_acquire), read, kSlotsPerLine);
    // A third thread's `read` may be stale by a whole lap, and the line then already reused:
    // if the consumer moved meanwhile, fall back to comparing the two indices.
    if (read_index_.value.load(std::memory_order_acquire) == read) return !published;
    return read_index_.value.load(std::memory_order_acquire) == write_position_approx();
  }

  // The number of elements the queue holds when full: the requested capacity rounded up to a
  // power of two.
  [[nodiscard]] std::size_t capacity() const noexcept { return shared_.mask + 1; }

  // The most pops after which the producer is guaranteed to see the freed slots: one line of
  // slots, and at most a quarter of the capacity (at least 1) so that a small ring still frees
  // space in several steps.
  [[nodiscard]] std::size_t release_batch() const noexcept { return shared_.release_batch; }

  // The capacity to ask for so that `in_flight` elements always fit: a push never fails while
  // at most that many are in the queue, even with up to release_batch() - 1 pops not yet
  // visible to the producer (see "Visibility"). For hand-offs that recycle a fixed set of
  // items and must not lose one.
  static constexpr std::size_t capacity_for_in_flight(std::size_t in_flight) {
    std::size_t capacity = round_up_capacity(in_flight);
    while (capacity - (release_batch_for(capacity) - 1) < in_flight) capacity *= 2;
    return capacity;
  }

  // Lines in the ring (see "Design" for why this many).
  [[nodiscard]] std::size_t line_count() const noexcept {
    return static_cast<std::size_t>(shared_.lines_end - shared_.lines);
  }

  // Elements per line, and the bytes of one line (64, or one element plus its counter).
  static constexpr std::size_t slots_per_line() noexcept { return kSlotsPerLine; }
  static constexpr std::size_t line_bytes() noexcept { return sizeof(Line); }
  // Where a line's first element starts (after the counter, at T's alignment).
  static constexpr std::size_t line_header_bytes() noexcept { return kHeaderBytes; }

 private:
  // (counter - position) mod 2^32 in [1, limit]: the element at `position` is published, and
  // so are the next (that difference - 1). Any other value is a previous lap's counter or the
  // initial 0 (see "Design").
  static constexpr std::uint32_t published_beyond(std::uint32_t counter,
                                                  std::size_t position) noexcept {
    return counter - static_cast<std::uint32_t>(position);
  }
  static constexpr bool is_published(std::uint32_t counter, std::size_t position,
                                     std::size_t limit) noexcept {
    return published_beyond(counter, position) - 1u < limit;
  }

  // The producer's write position: its line start (published once per line) plus what that
  // line's counter says. Exact for the producer and the consumer; for a third thread, a
  // snapshot (the line may already be a lap further on: then only the line start counts).
  std::size_t write_position_approx() const noexcept {
    const std::size_t line_start = write_index_.value.load(std::memory_order_acquire);
    const Line& line = shared_.lines[(line_start / kSlotsPerLine) % line_count()];
    const std::uint32_t in_line =
        published_beyond(line.published.load(std::memory_order_acquire), line_start);
    return in_line <= kSlotsPerLine ? line_start + in_line : line_start;
  }

  // About four cache lines ahead of the producer, whatever the line size (K = 1 lines can be
  // smaller than a cache line). Four to six lines did best in the stand-alone copy; one line
  // was no better than none.
  static constexpr std::size_t kPrefetchLines =
      (4 * kCacheLineBytes + sizeof(Line) - 1) / sizeof(Line);

  // The hint for the line kPrefetchLines past `line` (whose first position is line_start),
  // when every position in it is known free: its previous lap has been popped, and the
  // consumer has published that. The same test means the ring has more than kPrefetchLines
  // lines, so `ahead` wraps at most once.
  void prefetch_for_write_ahead(const Line* line, std::size_t line_start) const noexcept {
    if (line_start + (kPrefetchLines + 1) * kSlotsPerLine - producer_.cached_read_index >
        shared_.mask)
      return;
    const Line* ahead = line + kPrefetchLines;
    if (ahead >= shared_.lines_end) ahead -= shared_.lines_end - shared_.lines;
#if defined(__x86_64__)
    // PREFETCHW (0F 0D /1); CPUs without it (Intel before Broadwell) execute it as a no-op.
    asm volatile("prefetchw %0" : : "m"(*reinterpret_cast<const unsigned char*>(ahead)));
#else
    __builtin_prefetch(ahead, /*rw=*/1, /*locality=*/3);
#endif
  }

  static T* element(Line* line, std::uint32_t slot) noexcept {
    return std::launder(reinterpret_cast<T*>(line->storage + slot * sizeof(T)));
  }

  Line* next_line(Line* line) const noexcept {
    Line* const next = line + 1;
    return next == shared_.lines_end ? shared_.lines : next;
  }

  // The consumer has used up what it knew of its line: load the line's counter once and take
  // everything it publishes (at most release_batch(), see "Design"). False when the element
  // at the read position is not published yet.
  // Out of line: it runs once per line or per empty poll, and keeping it out of the pop path
  // made that path shorter; inlined, the try_pop round trip was 400-490 ns instead of 340-350
  // (same machine, alternating binaries).
  [[gnu::noinline]] bool learn_published() noexcept {
    const std::uint32_t slot = consumer_.slot;
    // Acquire pairs with the producer's release: every element it counts is fully built.
    const std::uint32_t counter = consumer_.line->published.load(std::memory_order_acquire);
    std::uint32_t available = published_beyond(counter, consumer_.line_start + slot);
    if (available - 1u >= kSlotsPerLine) return false;
    if (available > shared_.release_batch) available = shared_.release_batch;
    consumer_.known_end = slot + available;
    return true;
  }

  // The element at the read position has been destroyed: move past it; when that uses up
  // what the consumer knows of (the end of a line, or of a burst), publish the new read
  // position so that a producer waiting on "full" sees the space. Release: the destructions
  // are complete before the producer may reuse their slots.
  void advance_read_position() noexcept {
    const std::uint32_t slot = consumer_.slot + 1;
    if (slot != consumer_.known_end) {
      consumer_.slot = slot;
      return;
    }
    const std::size_t next = consumer_.line_start + slot;
    if (slot == kSlotsPerLine) {
      consumer_.line = next_line(consumer_.line);
      consumer_.line_start = next;
      consumer_.slot = 0;
      consumer_.known_end = 0;
    } else {
      consumer_.slot = slot;
    }
    read_index_.value.store(next, std::memory_order_release);
  }

  static constexpr std::size_t line_count_for(std::size_t capacity) {
    return (capacity + kSlotsPerLine - 2) / kSlotsPerLine + 1;
  }

  static constexpr std::size_t round_up_capacity(std::size_t requested) {
    if (requested == 0) requested = 1;
    // Counters are 32 bits: a previous lap's counter must differ from the current one.
    constexpr std::size_t kMaxByCounter = std::size_t{1} << 31;
    // Largest power of two whose storage bytes still fit in size_t (there are at most
    // capacity lines, and at most capacity + 1 when a line holds one element).
    constexpr std::size_t kMaxByBytes =
        std::bit_floor((std::numeric_limits<std::size_t>::max() - 2 * sizeof(Line)) / sizeof(Line));
    constexpr std::size_t kMaxCapacity = kMaxByCounter < kMaxByBytes ? kMaxByCounter : kMaxByBytes;
    if (requested > kMaxCapacity) throw std::length_error("SpscQueue: capacity too large");
    return std::bit_ceil(requested);
  }

  static constexpr std::size_t release_batch_for(std::size_t capacity) {
    const std::size_t quarter = capacity / 4 == 0 ? 1 : capacity / 4;
    return kSlotsPerLine < quarter ? kSlotsPerLine : quarter;
  }

  // Written once in the constructor, then only read by both threads: this line stays in the
  // "shared" state in both cores' caches.
  struct alignas(kCacheLineBytes) SharedLine {
    Line* lines = nullptr;
    Line* lines_end = nullptr;
    std::size_t mask = 0;  // capacity - 1
    std::uint32_t release_batch = 1;
  };
  // One shared index, alone on its line.
  struct alignas(kCacheLineBytes) IndexLine {
    std::atomic<std::size_t> value{0};
  };
  // The producer's position, where it lies in the ring, and its private copy of the
  // consumer's published read index.
  struct alignas(kCacheLineBytes) ProducerPrivateLine {
    std::size_t line_start = 0;  // the position of the line's first slot
    std::size_t cached_read_index = 0;
    Line* line = nullptr;
    std::uint32_t slot = 0;  // the write position is line_start + slot
  };
  // The consumer's true read position (read_index_ trails it by less than release_batch),
  // where it lies in the ring, and the end of the slots of its line it knows are published.
  struct alignas(kCacheLineBytes) ConsumerPrivateLine {
    std::size_t line_start = 0;  // the position of the line's first slot
    Line* line = nullptr;
    std::uint32_t slot = 0;  // the read position is line_start + slot
    std::uint32_t known_end = 0;
  };

  SharedLine shared_;
  IndexLine write_index_;  // the producer's line start; read only by size_approx() and empty()
  ProducerPrivateLine producer_;
  IndexLine read_index_;  // written by the consumer, read by the producer when it looks full
  ConsumerPrivateLine consumer_;
};

}  // namespace alight::engine
