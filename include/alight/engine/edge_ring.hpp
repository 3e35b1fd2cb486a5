// The queue on a graph edge: a bounded ring of message-slot pointers with one producer and
// one consumer, plus producer-side eviction for the drop_oldest policy.
//
// Why not SpscQueue<T>: drop_oldest needs the producer to discard the oldest element when
// the ring is full, which a plain SPSC ring forbids (only the consumer may advance the read
// index). Here the read index is advanced by compare-and-swap, so exactly one of the two
// sides wins each element; the loser retries. The slots hold pointers in atomics, so a
// reader that loses the race has only read a stale pointer value, never used it.
//
// Capacity is rounded up to a power of two; indices are 64-bit and never wrap in practice.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

namespace alight::engine {

class EdgeRing {
 public:
  explicit EdgeRing(std::size_t capacity) {
    std::size_t cap = 1;
    while (cap < capacity) cap <<= 1;
    capacity_ = cap;
    mask_ = cap - 1;
    slots_ = std::make_unique<std::atomic<void*>[]>(cap);
  }
  EdgeRing(const EdgeRing&) = delete;
  EdgeRing& operator=(const EdgeRing&) = delete;

  std::size_t capacity() const { return capacity_; }

  // Producer side.
  bool full() {
    const std::uint64_t t = tail_.load(std::memory_order_relaxed);
    if (t - producer_cached_head_ < capacity_) return false;
    producer_cached_head_ = head_.load(std::memory_order_acquire);
    return t - producer_cached_head_ >= capacity_;
  }
  bool try_push(void* p) {
    if (full()) return false;
    const std::uint64_t t = tail_.load(std::memory_order_relaxed);
    slots_[t & mask_].store(p, std::memory_order_relaxed);
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }
  // Producer only: removes and returns the oldest element, or nullptr if the consumer took
  // everything first.
  void* evict_oldest() {
    std::uint64_t h = head_.load(std::memory_order_acquire);
    const std::uint64_t t = tail_.load(std::memory_order_relaxed);
    while (h != t) {
      void* p = slots_[h & mask_].load(std::memory_order_relaxed);
      if (head_.compare_exchange_weak(h, h + 1, std::memory_order_acq_rel,
                                      std::memory_order_acquire))
        return p;
    }
    return nullptr;
  }

  // Consumer side. Returns nullptr when empty.
  void* try_pop() {
    std::uint64_t h = head_.load(std::memory_order_acquire);
    for (;;) {
      if (h >= consumer_cached_tail_) {  // >=: the producer may have evicted past our copy
        consumer_cached_tail_ = tail_.load(std::memory_order_acquire);
        if (h >= consumer_cached_tail_) return nullptr;
      }
      void* p = slots_[h & mask_].load(std::memory_order_relaxed);
      if (head_.compare_exchange_weak(h, h + 1, std::memory_order_acq_rel,
                                      std::memory_order_acquire))
        return p;
    }
  }

  // Consumer only: the oldest element without taking it, or nullptr. Safe only while the
  // producer does not evict (no drop_oldest edge, as in deterministic replay).
  const void* peek() {
    const std::uint64_t h = head_.load(std::memory_order_acquire);
    if (h >= consumer_cached_tail_) {
      consumer_cached_tail_ = tail_.load(std::memory_order_acquire);
      if (h >= consumer_cached_tail_) return nullptr;
    }
    return slots_[h & mask_].load(std::memory_order_relaxed);
  }

  std::size_t size_approx() const {
    const std::uint64_t t = tail_.load(std::memory_order_acquire);
    const std::uint64_t h = head_.load(std::memory_order_acquire);
    return t > h ? static_cast<std::size_t>(t - h) : 0;
  }

 private:
  static constexpr std::size_t kLine = 64;
  std::size_t capacity_ = 0;
  std::size_t mask_ = 0;
  std::unique_ptr<std::atomic<void*>[]> slots_;
  alignas(kLine) std::atomic<std::uint64_t> head_{0};  // next to read
  alignas(kLine) std::atomic<std::uint64_t> tail_{0};  // next to write (producer)
  alignas(kLine) std::uint64_t producer_cached_head_ = 0;
  alignas(kLine) std::uint64_t consumer_cached_tail_ = 0;
  char pad_[kLine - sizeof(std::uint64_t)] = {};
};

}  // namespace alight::engine
