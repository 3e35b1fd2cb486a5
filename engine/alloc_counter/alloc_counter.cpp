// Replaces the global operator new/delete with counting versions backed by malloc/free.
// Linked (as an object library) into the alight binary and the test programs.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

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

void* allocate(std::size_t n) {
  count();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}

void* allocate_aligned(std::size_t n, std::align_val_t align) {
  count();
  const std::size_t a = static_cast<std::size_t>(align);
  const std::size_t size = (n + a - 1) / a * a;
  if (void* p = std::aligned_alloc(a, size ? size : a)) return p;
  throw std::bad_alloc();
}
}  // namespace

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
  count();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  count();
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
