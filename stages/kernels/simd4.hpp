// Four-lane float/int vectors for the kernels' inner loops (private to stages/kernels).
//
// GCC/Clang vector extensions: SSE2 on x86-64, NEON on AArch64, plain scalar code elsewhere.
// Lane arithmetic is IEEE single precision exactly as the scalar code's (ISO C++ mode: no FMA
// contraction), so a vectorised loop gives the scalar loop's per-element results.
#pragma once

#include <cstdint>
#include <cstring>

namespace alight::kernels::simd {

using Float4 = float __attribute__((vector_size(16)));
using Int4 = std::int32_t __attribute__((vector_size(16)));

inline Float4 splat(float v) {
  return Float4{v, v, v, v};
}
inline Int4 splat_int(std::int32_t v) {
  return Int4{v, v, v, v};
}
inline Float4 load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
// Lanes i, i+1, i+2, i+3 below `end` (all ones), the others zero.
inline Int4 lanes_below(std::int32_t i, std::int32_t end) {
  return (splat_int(i) + Int4{0, 1, 2, 3}) < splat_int(end);
}

}  // namespace alight::kernels::simd
