// Messages: pooled, reference-counted, immutable once published.
//
// A Pool<T> preallocates every slot at graph start (the only allocation). A producer takes a
// MutableMsg<T> (sole owner, writable), fills it and publishes it; consumers receive Msg<T>
// handles that share the one buffer (fan-out copies a pointer, never the data). The last
// handle to go returns the slot to the pool's lock-free free list.
//
// Thread safety: acquire() and release are lock-free and safe from any thread (the free list
// is a Treiber stack whose head carries a generation tag against ABA).
#pragma once

#include <atomic>
#include <cassert>
#include <cstdint>
#include <functional>
#include <memory>

#include "alight/types.hpp"

namespace alight::engine {

// Travels with every message. seq and stamp_ns are inherited from the input that triggered
// the producing call, so a frame keeps its identity through the whole graph.
struct MsgHeader {
  std::uint64_t seq = 0;      // frame number assigned by the source
  TimeNs stamp_ns = 0;        // sensor timestamp (recorded time in replay)
  TimeNs origin_mono_ns = 0;  // monotonic time the source emitted the frame
};

template <class T>
class Pool;

template <class T>
struct Slot {
  std::atomic<std::uint32_t> refs{0};
  std::uint32_t index = 0;
  Pool<T>* pool = nullptr;
  MsgHeader header;
  T value{};
};

template <class T>
class Msg;

// The producer's writable, unshared handle.
template <class T>
class MutableMsg {
 public:
  MutableMsg() = default;
  explicit MutableMsg(Slot<T>* s) : slot_(s) {}
  MutableMsg(MutableMsg&& o) noexcept : slot_(o.slot_) { o.slot_ = nullptr; }
  MutableMsg& operator=(MutableMsg&& o) noexcept {
    if (this != &o) {
      reset();
      slot_ = o.slot_;
      o.slot_ = nullptr;
    }
    return *this;
  }
  MutableMsg(const MutableMsg&) = delete;
  MutableMsg& operator=(const MutableMsg&) = delete;
  ~MutableMsg() { reset(); }

  explicit operator bool() const { return slot_ != nullptr; }
  T& operator*() const { return slot_->value; }
  T* operator->() const { return &slot_->value; }
  MsgHeader& header() const { return slot_->header; }
  void reset();
  Slot<T>* release_slot() {
    Slot<T>* s = slot_;
    slot_ = nullptr;
    return s;
  }

 private:
  Slot<T>* slot_ = nullptr;
};

// A shared, read-only handle.
template <class T>
class Msg {
 public:
  Msg() = default;
  // Adopts one reference already counted in s->refs.
  static Msg adopt(Slot<T>* s) {
    Msg m;
    m.slot_ = s;
    return m;
  }
  Msg(const Msg& o) : slot_(o.slot_) {
    if (slot_) slot_->refs.fetch_add(1, std::memory_order_relaxed);
  }
  Msg(Msg&& o) noexcept : slot_(o.slot_) { o.slot_ = nullptr; }
  Msg& operator=(const Msg& o) {
    if (this != &o) {
      Msg tmp(o);
      std::swap(slot_, tmp.slot_);
    }
    return *this;
  }
  Msg& operator=(Msg&& o) noexcept {
    if (this != &o) {
      reset();
      slot_ = o.slot_;
      o.slot_ = nullptr;
    }
    return *this;
  }
  ~Msg() { reset(); }

  explicit operator bool() const { return slot_ != nullptr; }
  const T& operator*() const { return slot_->value; }
  const T* operator->() const { return &slot_->value; }
  const MsgHeader& header() const { return slot_->header; }
  void reset();
  Slot<T>* release_slot() {
    Slot<T>* s = slot_;
    slot_ = nullptr;
    return s;
  }

 private:
  Slot<T>* slot_ = nullptr;
};

template <class T>
class Pool {
 public:
  static constexpr std::uint32_t kNil = 0xffffffffu;

  Pool() = default;
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  // Allocates `count` slots and runs `init` on each value (e.g. to reserve image buffers).
  // Not thread-safe; call before any acquire.
  void allocate(std::uint32_t count, const std::function<void(T&)>& init) {
    slots_ = std::make_unique<Slot<T>[]>(count);
    next_ = std::make_unique<std::atomic<std::uint32_t>[]>(count);
    size_ = count;
    for (std::uint32_t i = 0; i < count; ++i) {
      slots_[i].index = i;
      slots_[i].pool = this;
      if (init) init(slots_[i].value);
      next_[i].store(i + 1 < count ? i + 1 : kNil, std::memory_order_relaxed);
    }
    head_.store(count ? 0 : kNil, std::memory_order_release);
  }

  std::uint32_t size() const { return size_; }

  // Returns nullptr when every slot is in use.
  Slot<T>* try_acquire() {
    std::uint64_t head = head_.load(std::memory_order_acquire);
    for (;;) {
      const auto idx = static_cast<std::uint32_t>(head);
      if (idx == kNil) return nullptr;
      const std::uint32_t next = next_[idx].load(std::memory_order_relaxed);
      const std::uint64_t desired = ((head >> 32) + 1) << 32 | next;
      if (head_.compare_exchange_weak(head, desired, std::memory_order_acq_rel,
                                      std::memory_order_acquire)) {
        Slot<T>* s = &slots_[idx];
        s->refs.store(1, std::memory_order_relaxed);
        return s;
      }
    }
  }

  void release(Slot<T>* s) {
    std::uint64_t head = head_.load(std::memory_order_relaxed);
    for (;;) {
      next_[s->index].store(static_cast<std::uint32_t>(head), std::memory_order_relaxed);
      const std::uint64_t desired = ((head >> 32) + 1) << 32 | s->index;
      if (head_.compare_exchange_weak(head, desired, std::memory_order_release,
                                      std::memory_order_relaxed))
        return;
    }
  }

  // Slots currently handed out (approximate while other threads run).
  std::uint32_t in_use_approx() const {
    std::uint32_t n = 0;
    for (std::uint32_t i = 0; i < size_; ++i)
      n += slots_[i].refs.load(std::memory_order_relaxed) ? 1 : 0;
    return n;
  }

 private:
  std::unique_ptr<Slot<T>[]> slots_;
  std::unique_ptr<std::atomic<std::uint32_t>[]> next_;
  std::uint32_t size_ = 0;
  std::atomic<std::uint64_t> head_{kNil};  // generation << 32 | index
};

template <class T>
void unref_slot(Slot<T>* s) {
  if (s && s->refs.fetch_sub(1, std::memory_order_acq_rel) == 1) s->pool->release(s);
}

template <class T>
void MutableMsg<T>::reset() {
  unref_slot(slot_);
  slot_ = nullptr;
}

template <class T>
void Msg<T>::reset() {
  unref_slot(slot_);
  slot_ = nullptr;
}

}  // namespace alight::engine
