// Counts every heap allocation of the process, so a run can prove that process() makes none.
// Linked (as an object library) into the alight binary and the test programs.
//
// What is counted: the C allocator's entry points (malloc, calloc, realloc, posix_memalign,
// aligned_alloc, memalign, valloc, pvalloc), which also serve the global operator new. They
// are replaced by forwarders to glibc's own allocator (__libc_malloc and friends, exported
// for exactly this use), so OpenCV's cv::fastMalloc, C libraries and std::allocator are all
// seen, not only operator new. free() is not counted.
//
// Sanitizer builds (TSan, ASan) keep their own malloc interceptors: there only operator new
// is counted (ALIGHT_COUNT_MALLOC is 0), as before.
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <new>

#include <unistd.h>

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
thread_local bool t_in_process = false;
thread_local std::uint64_t t_thread_in_process = 0;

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
// The C allocator, counted. glibc's manual ("Replacing malloc") asks for malloc, free, calloc
// and realloc, plus the aligned variants when the program uses them.
extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void free(void* p) {
  __libc_free(p);
}
void* calloc(std::size_t count_elements, std::size_t n) {
  count();
  return __libc_calloc(count_elements, n);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t align, std::size_t n) {
  count();
  return __libc_memalign(align, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  count();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  if (align < sizeof(void*) || (align & (align - 1)) != 0) return EINVAL;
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
