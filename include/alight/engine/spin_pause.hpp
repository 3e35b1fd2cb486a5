// One spin-wait hint for busy-wait loops, on every target alight builds for.
#pragma once

namespace alight::engine {

// Tells the core it is polling (x86 `pause`, ARM `yield`), which lowers the rate at which it
// asks for a cache line that another core is writing and frees the pipeline for a sibling
// thread. A no-op elsewhere.
inline void spin_pause() noexcept {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__) || defined(__arm__)
  asm volatile("yield" ::: "memory");
#endif
}

}  // namespace alight::engine
