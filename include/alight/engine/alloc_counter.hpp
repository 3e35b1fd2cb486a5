// Heap-allocation accounting, so a run can prove that process() does not allocate.
//
// The counter itself lives in the object library alight_alloc_counter, which replaces the
// C allocator's entry points (malloc, calloc, realloc and the aligned ones, forwarding to
// glibc's) and the global operator new/delete; sanitizer builds count operator new only.
// Inside process() it serves requests from a real-time heap (engine/alloc_counter/rt_heap.hpp):
// a block reused from its free lists is not a heap allocation and is counted apart. The engine
// sees it through weak symbols: a program that does not link it still runs, and reports allocation
// counts as unavailable.
#pragma once

#include <cstdint>

extern "C" {
// Total heap allocations in the process so far.
std::uint64_t alight_alloc_total() __attribute__((weak));
// Calls made while the calling thread was inside a stage's process().
std::uint64_t alight_alloc_in_process() __attribute__((weak));
// Calls made inside process() by the calling thread (attributes allocations to stages).
std::uint64_t alight_alloc_thread_in_process() __attribute__((weak));
// Marks the calling thread as inside (true) or outside (false) a process() call.
void alight_alloc_mark_process(bool inside) __attribute__((weak));
// Requests inside process() that the real-time heap served from a free list (not counted
// as allocations above): all threads, and the calling thread.
std::uint64_t alight_alloc_reused_in_process() __attribute__((weak));
std::uint64_t alight_alloc_thread_reused_in_process() __attribute__((weak));
// Whether the real-time heap serves allocations inside process(), and its blocks' bytes.
bool alight_alloc_rt_heap_on() __attribute__((weak));
// Turns the real-time heap on or off for the requests that follow (blocks already taken stay
// valid and go back to it when freed).
void alight_alloc_use_rt_heap(bool on) __attribute__((weak));
std::uint64_t alight_alloc_rt_heap_bytes() __attribute__((weak));
}

namespace alight::engine {

// Sanitizer builds keep the sanitizer's own malloc: the counter then sees operator new only, and
// there is no real-time heap (GCC defines __SANITIZE_*; Clang has __has_feature).
inline constexpr bool kSanitizerBuild =
#if defined(__SANITIZE_THREAD__) || defined(__SANITIZE_ADDRESS__)
    true;
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer) || __has_feature(address_sanitizer)
    true;
#else
    false;
#endif
#else
    false;
#endif

inline bool alloc_counter_available() {
  return alight_alloc_total != nullptr;
}
inline std::uint64_t alloc_total() {
  return alloc_counter_available() ? alight_alloc_total() : 0;
}
inline std::uint64_t alloc_in_process() {
  return alloc_counter_available() ? alight_alloc_in_process() : 0;
}
inline std::uint64_t alloc_thread_in_process() {
  return alight_alloc_thread_in_process ? alight_alloc_thread_in_process() : 0;
}
inline std::uint64_t alloc_reused_in_process() {
  return alight_alloc_reused_in_process ? alight_alloc_reused_in_process() : 0;
}
inline std::uint64_t alloc_thread_reused_in_process() {
  return alight_alloc_thread_reused_in_process ? alight_alloc_thread_reused_in_process() : 0;
}
inline bool alloc_rt_heap_on() {
  return alight_alloc_rt_heap_on ? alight_alloc_rt_heap_on() : false;
}
inline std::uint64_t alloc_rt_heap_bytes() {
  return alight_alloc_rt_heap_bytes ? alight_alloc_rt_heap_bytes() : 0;
}
inline void alloc_use_rt_heap(bool on) {
  if (alight_alloc_use_rt_heap) alight_alloc_use_rt_heap(on);
}
inline void alloc_mark_process(bool inside) {
  if (alight_alloc_mark_process) alight_alloc_mark_process(inside);
}

}  // namespace alight::engine
