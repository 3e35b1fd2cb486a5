// RtHeap — the real-time heap that serves allocations made inside process().
//
// Why: cv::dnn and cv::StereoSGBM allocate inside every call (about 965 and 54 blocks per
// frame), and glibc's malloc takes an arena lock and may call mmap/brk. Their sizes repeat
// frame after frame, so a pool of size classes that keeps every freed block can serve them all
// from its free lists once the first frames have created the blocks.
//
//   layout   one virtual reservation (MAP_NORESERVE: pages are backed on first touch) cut into
//            equal slices, one per size class; a block's class is its slice, so blocks carry
//            no header and `owns()` is one range test
//   classes  16, 32, 48, 64, 128, 192, 256 bytes, then four steps per octave (320, 384, 448,
//            512, 640, ...) up to the slice size; blocks of >= 64 bytes are 64-byte aligned
//   alloc    pop the class's free list (lock-free Treiber stack, 32-bit tag against ABA), or
//            bump the class's high-water mark (new memory: counted as a real allocation)
//   free     push onto the class's free list, from any thread; memory is never returned
//   bounds   a class whose slice is used up, a request above the largest class, or an
//            alignment above 64 bytes returns nullptr: the caller falls back to glibc
//   cost     O(1), no lock, no system call once the blocks exist (first touch of a bumped
//            block faults its pages in: that is the warm-up)
//   memory   the peak number of live blocks of each class, times its size (at most 25 %
//            above the sizes asked for)
//   limits   malloc_usable_size() is not replaced: on a pool block it would read glibc
//            metadata that is not there (no library the alight binary links imports it:
//            nm -D over its ldd list)
#pragma once

#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace alight::engine::rt_heap {

inline constexpr int kSmallClasses = 7;  // 16, 32, 48, 64, 128, 192, 256
inline constexpr std::size_t kSmallSizes[kSmallClasses] = {16, 32, 48, 64, 128, 192, 256};

// The class of a request of n bytes (n >= 1), and the block size of a class.
inline int size_class(std::size_t n) {
  if (n <= 64) return static_cast<int>((n + 15) / 16) - 1 + (n == 0 ? 1 : 0);
  if (n <= 256) return 3 + static_cast<int>((n + 63) / 64) - 1;
  // n in (2^k, 2^(k+1)], k >= 8: four steps of 2^(k-2).
  const int k = 63 - __builtin_clzll(static_cast<unsigned long long>(n - 1));
  const int sub = static_cast<int>(((n - 1) >> (k - 2)) & 3);
  return kSmallClasses + (k - 8) * 4 + sub;
}
inline std::size_t class_size(int c) {
  if (c < kSmallClasses) return kSmallSizes[c];
  const int k = 8 + (c - kSmallClasses) / 4, sub = (c - kSmallClasses) % 4;
  return (std::size_t{1} << k) + static_cast<std::size_t>(sub + 1) * (std::size_t{1} << (k - 2));
}

class RtHeap {
 public:
  static constexpr int kMaxClasses = 96;

  // Reserves classes x slice_bytes of address space (slice_bytes a power of two). Classes
  // whose block does not fit a slice are not created. Returns false (and the heap stays off)
  // when the reservation fails. Not thread-safe: call once, before use.
  bool init(std::size_t slice_bytes, int classes) {
    if (enabled() || classes <= 0 || classes > kMaxClasses ||
        (slice_bytes & (slice_bytes - 1)) != 0 || slice_bytes < 4096)
      return false;
    while (classes > 0 && class_size(classes - 1) > slice_bytes) --classes;
    const std::size_t total = slice_bytes * static_cast<std::size_t>(classes);
    void* p = mmap(nullptr, total, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (p == MAP_FAILED) return false;
    slice_shift_ = 63 - __builtin_clzll(slice_bytes);
    classes_ = classes;
    for (int c = 0; c < classes; ++c) {
      Class& k = class_[c];
      k.size = class_size(c);
      k.capacity = static_cast<std::uint32_t>(
          std::min<std::size_t>(slice_bytes / k.size, std::size_t{0xFFFFFFFE}));
    }
    total_ = total;
    base_.store(static_cast<char*>(p), std::memory_order_release);
    return true;
  }
  bool enabled() const { return base_.load(std::memory_order_acquire) != nullptr; }
  std::size_t largest_block() const { return classes_ ? class_size(classes_ - 1) : 0; }

  // Safe to call from any thread at any time, also while init() runs.
  bool owns(const void* p) const {
    const char* b = base_.load(std::memory_order_acquire);
    const char* c = static_cast<const char*>(p);
    return b != nullptr && c >= b && c < b + total_;
  }
  std::size_t block_size(const void* p) const { return class_[class_of(p)].size; }

  // A block of at least n bytes aligned to `align` (<= 64), or nullptr (caller falls back).
  // *fresh tells whether the block is new memory (bumped) rather than reused.
  void* allocate(std::size_t n, std::size_t align, bool* fresh) {
    char* const base = base_.load(std::memory_order_acquire);
    if (base == nullptr || align > 64) return nullptr;
    if (align > 16 && n < 64) n = 64;  // classes of >= 64 bytes are 64-byte aligned
    if (n == 0) n = 1;
    if (n > largest_block()) return nullptr;
    const int c = size_class(n);
    Class& k = class_[c];
    char* slice = base + (static_cast<std::size_t>(c) << slice_shift_);
    std::uint64_t head = k.free_head.load(std::memory_order_acquire);
    while (index_of(head) != kEmpty) {
      char* block = slice + static_cast<std::size_t>(index_of(head)) * k.size;
      // Reading `next` of a block another thread may have popped meanwhile is harmless: the
      // memory stays mapped, and the tag makes the exchange below fail.
      const std::uint32_t next =
          reinterpret_cast<std::atomic<std::uint32_t>*>(block)->load(std::memory_order_relaxed);
      const std::uint64_t want = pack(next, tag_of(head) + 1);
      if (k.free_head.compare_exchange_weak(head, want, std::memory_order_acquire,
                                            std::memory_order_acquire)) {
        *fresh = false;
        return block;
      }
    }
    const std::uint32_t i = k.bumped.fetch_add(1, std::memory_order_relaxed);
    if (i >= k.capacity) {
      k.bumped.store(k.capacity, std::memory_order_relaxed);
      return nullptr;
    }
    *fresh = true;
    return slice + static_cast<std::size_t>(i) * k.size;
  }

  void release(void* p) {
    const int c = class_of(p);
    Class& k = class_[c];
    char* slice =
        base_.load(std::memory_order_relaxed) + (static_cast<std::size_t>(c) << slice_shift_);
    const std::uint32_t i = static_cast<std::uint32_t>(
        static_cast<std::size_t>(static_cast<char*>(p) - slice) / k.size);
    auto* next = reinterpret_cast<std::atomic<std::uint32_t>*>(p);
    std::uint64_t head = k.free_head.load(std::memory_order_relaxed);
    do {
      next->store(index_of(head), std::memory_order_relaxed);
    } while (!k.free_head.compare_exchange_weak(
        head, pack(i, tag_of(head) + 1), std::memory_order_release, std::memory_order_relaxed));
  }

  // Bytes of blocks ever created (the heap's footprint once their pages are touched).
  std::size_t bytes_created() const {
    std::size_t b = 0;
    for (int c = 0; c < classes_; ++c)
      b += static_cast<std::size_t>(
               std::min(class_[c].bumped.load(std::memory_order_relaxed), class_[c].capacity)) *
           class_[c].size;
    return b;
  }

 private:
  static constexpr std::uint32_t kEmpty = 0xFFFFFFFF;
  static constexpr std::uint64_t pack(std::uint32_t index, std::uint32_t tag) {
    return (static_cast<std::uint64_t>(tag) << 32) | index;
  }
  static constexpr std::uint32_t index_of(std::uint64_t h) { return static_cast<std::uint32_t>(h); }
  static constexpr std::uint32_t tag_of(std::uint64_t h) {
    return static_cast<std::uint32_t>(h >> 32);
  }
  int class_of(const void* p) const {
    return static_cast<int>(static_cast<std::size_t>(static_cast<const char*>(p) -
                                                     base_.load(std::memory_order_relaxed)) >>
                            slice_shift_);
  }

  struct alignas(64) Class {
    std::atomic<std::uint64_t> free_head{pack(kEmpty, 0)};
    std::atomic<std::uint32_t> bumped{0};
    std::uint32_t capacity = 0;
    std::size_t size = 0;
  };
  std::atomic<char*> base_{nullptr};  // published last by init()
  std::size_t total_ = 0;
  int slice_shift_ = 0;
  int classes_ = 0;
  Class class_[kMaxClasses];
};

}  // namespace alight::engine::rt_heap
