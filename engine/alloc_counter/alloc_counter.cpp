// Counts every heap allocation of the process, so a run can prove that process() makes none.
// Linked (as an object library) into the alight binary and the test programs.
//
// What is counted: the C allocator's entry points (malloc, calloc, realloc, posix_memalign,
// aligned_alloc, memalign, valloc, pvalloc), which also serve the global operator new. They
// are replaced by forwarders to glibc's own allocator (__libc_malloc and friends, exported
// for exactly this use), so OpenCV's cv::fastMalloc, C libraries and std::allocator are all
// seen, not only operator new. free() is not counted.
//
// The real-time heap: allocations made inside process() are served by RtHeap (rt_heap.hpp), a
// lock-free pool of size classes that keeps every freed block, so once the first frames have
// created the blocks that OpenCV's stages ask for every frame, process() no longer reaches
// glibc. A block taken from a pool free list is a reuse, counted apart (alight_alloc_*_reused);
// a new block, or any request the pool cannot serve (above 256 MiB, alignment above 64 bytes,
// the pool off), is counted as an allocation. ALIGHT_RT_HEAP=0 in the environment turns the
// pool off (then every allocation in process() goes to glibc and is counted, as before).
//
// Sanitizer builds (TSan, ASan) keep their own malloc interceptors: there only operator new
// is counted (ALIGHT_COUNT_MALLOC is 0), and there is no pool.
#include <malloc.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

#include "rt_heap.hpp"

#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
#define ALIGHT_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer) || __has_feature(address_sanitizer)
#define ALIGHT_COUNT_MALLOC 0
#endif
#endif
#if !defined(ALIGHT_COUNT_MALLOC) && defined(__GLIBC__)
#define ALIGHT_COUNT_MALLOC 1
#endif
#ifndef ALIGHT_COUNT_MALLOC
#define ALIGHT_COUNT_MALLOC 0
#endif

#if ALIGHT_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t count, std::size_t n);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t align, std::size_t n);
void __libc_free(void* p);
}
#endif

namespace {
std::atomic<std::uint64_t> g_total{0};
std::atomic<std::uint64_t> g_in_process{0};
std::atomic<std::uint64_t> g_reused_in_process{0};
thread_local bool t_in_process = false;
thread_local std::uint64_t t_thread_in_process = 0;
thread_local std::uint64_t t_thread_reused_in_process = 0;

void count() {
  g_total.fetch_add(1, std::memory_order_relaxed);
  if (t_in_process) {
    g_in_process.fetch_add(1, std::memory_order_relaxed);
    ++t_thread_in_process;
  }
}

// operator new's own count, where malloc() does not count (sanitizer builds).
void count_new() {
  if (!ALIGHT_COUNT_MALLOC) count();
}

void* allocate(std::size_t n) {
  count_new();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}

void* allocate_aligned(std::size_t n, std::align_val_t align) {
  count_new();
  const std::size_t a = static_cast<std::size_t>(align);
  const std::size_t size = (n + a - 1) / a * a;
  if (void* p = std::aligned_alloc(a, size ? size : a)) return p;
  throw std::bad_alloc();
}
}  // namespace

#if ALIGHT_COUNT_MALLOC
namespace {
using alight::engine::rt_heap::RtHeap;
// 87 classes x 256 MiB of address space (22 GiB, MAP_NORESERVE: nothing is backed until used).
constexpr std::size_t kRtSliceBytes = std::size_t{256} << 20;
constinit RtHeap g_rt_heap;
std::atomic<int> g_rt_state{0};       // 0 untried, 1 being set up, 2 on, 3 off
std::atomic<bool> g_rt_wanted{true};  // alight_alloc_use_rt_heap

RtHeap* rt_heap() {
  int s = g_rt_state.load(std::memory_order_acquire);
  if (s == 2) return &g_rt_heap;
  if (s != 0 || !g_rt_state.compare_exchange_strong(s, 1)) return nullptr;
  const char* env = std::getenv("ALIGHT_RT_HEAP");  // getenv does not allocate
  // Where 22 GiB of address space cannot be had (an emulator, a 32-bit-like address space),
  // smaller slices: the largest pooled block shrinks with them.
  const bool on =
      !(env && env[0] == '0') && (g_rt_heap.init(kRtSliceBytes, RtHeap::kMaxClasses) ||
                                  g_rt_heap.init(kRtSliceBytes / 16, RtHeap::kMaxClasses));
  g_rt_state.store(on ? 2 : 3, std::memory_order_release);
  return on ? &g_rt_heap : nullptr;
}

// Inside process(): a pool block, or nullptr when the caller must fall back to glibc (which
// the caller counts).
void* rt_allocate(std::size_t n, std::size_t align) {
  if (!t_in_process || !g_rt_wanted.load(std::memory_order_relaxed)) return nullptr;
  RtHeap* h = rt_heap();
  if (h == nullptr) return nullptr;
  bool fresh = false;
  void* p = h->allocate(n, align, &fresh);
  if (p == nullptr) return nullptr;
  if (fresh) {
    count();
  } else {
    g_reused_in_process.fetch_add(1, std::memory_order_relaxed);
    ++t_thread_reused_in_process;
  }
  return p;
}
}  // namespace

// The C allocator, counted. glibc's manual ("Replacing malloc") asks for malloc, free, calloc
// and realloc, plus the aligned variants when the program uses them.
extern "C" {
void* malloc(std::size_t n) {
  if (void* p = rt_allocate(n, 16)) return p;
  count();
  return __libc_malloc(n);
}
void free(void* p) {
  if (g_rt_heap.owns(p))
    g_rt_heap.release(p);
  else
    __libc_free(p);
}
void* calloc(std::size_t count_elements, std::size_t n) {
  std::size_t bytes = 0;
  if (t_in_process && !__builtin_mul_overflow(count_elements, n, &bytes)) {
    if (void* p = rt_allocate(bytes, 16)) return std::memset(p, 0, bytes);
  }
  count();
  return __libc_calloc(count_elements, n);
}
void* realloc(void* p, std::size_t n) {
  if (p == nullptr) return malloc(n);
  if (g_rt_heap.owns(p)) {
    if (n == 0) {  // as glibc: realloc(p, 0) frees p
      g_rt_heap.release(p);
      return nullptr;
    }
    const std::size_t have = g_rt_heap.block_size(p);
    if (n <= have) return p;
    void* q = malloc(n);
    if (q == nullptr) return nullptr;
    std::memcpy(q, p, have);
    g_rt_heap.release(p);
    return q;
  }
  if (n != 0) {
    if (void* q = rt_allocate(n, 16)) {  // a glibc block grown inside process()
      const std::size_t have = malloc_usable_size(p);
      std::memcpy(q, p, have < n ? have : n);
      __libc_free(p);
      return q;
    }
  }
  count();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t align, std::size_t n) {
  if (void* p = rt_allocate(n, align)) return p;
  count();
  return __libc_memalign(align, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  if (void* p = rt_allocate(n, align)) return p;
  count();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  if (align < sizeof(void*) || (align & (align - 1)) != 0) return EINVAL;
  if (void* p = rt_allocate(n, align)) {
    *out = p;
    return 0;
  }
  count();
  void* p = __libc_memalign(align, n);
  if (!p && n) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(std::size_t n) {
  count();
  return __libc_memalign(static_cast<std::size_t>(getpagesize()), n);
}
void* pvalloc(std::size_t n) {
  count();
  const std::size_t page = static_cast<std::size_t>(getpagesize());
  return __libc_memalign(page, (n + page - 1) / page * page);
}
}
#endif

extern "C" {
std::uint64_t alight_alloc_total() {
  return g_total.load(std::memory_order_relaxed);
}
std::uint64_t alight_alloc_in_process() {
  return g_in_process.load(std::memory_order_relaxed);
}
void alight_alloc_mark_process(bool inside) {
  t_in_process = inside;
}
std::uint64_t alight_alloc_thread_in_process() {
  return t_thread_in_process;
}
std::uint64_t alight_alloc_reused_in_process() {
  return g_reused_in_process.load(std::memory_order_relaxed);
}
std::uint64_t alight_alloc_thread_reused_in_process() {
  return t_thread_reused_in_process;
}
// Bytes of real-time heap blocks created so far (0 when the pool is off or not built).
std::uint64_t alight_alloc_rt_heap_bytes() {
#if ALIGHT_COUNT_MALLOC
  return g_rt_heap.bytes_created();
#else
  return 0;
#endif
}
// Whether allocations inside process() are served by the real-time heap.
bool alight_alloc_rt_heap_on() {
#if ALIGHT_COUNT_MALLOC
  return g_rt_wanted.load(std::memory_order_relaxed) && rt_heap() != nullptr;
#else
  return false;
#endif
}
void alight_alloc_use_rt_heap([[maybe_unused]] bool on) {
#if ALIGHT_COUNT_MALLOC
  g_rt_wanted.store(on, std::memory_order_relaxed);
#endif
}
}

void* operator new(std::size_t n) {
  return allocate(n);
}
void* operator new[](std::size_t n) {
  return allocate(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  count_new();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  count_new();
  return std::malloc(n ? n : 1);
}
void* operator new(std::size_t n, std::align_val_t a) {
  return allocate_aligned(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return allocate_aligned(n, a);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
