// Lane-wise SSE2 helpers shared by the packet ray caster (raycast.cpp) and the packet shading
// passes (simulator.cpp). Each one computes, per lane, exactly what its scalar counterpart
// computes, so a packet path and the scalar path give the same bits (drivers/ builds with
// -ffp-contract=off; SSE2 is part of x86-64, so there is no run-time dispatch).
#pragma once

// The AVX2 paths (eight lanes, chosen at run time by World::use_avx2()) are compiled where GCC's
// `#pragma GCC target("avx2")` is available; elsewhere (clang, other architectures) only the
// SSE2 / scalar paths exist, which give the same bits.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define ALIGHT_SIM_AVX2 1
#else
#define ALIGHT_SIM_AVX2 0
#endif

#if defined(__SSE2__)
#include <emmintrin.h>

namespace alight::drivers::sim {

// mask ? a : b per lane (mask lanes all ones or all zeros, as the compare intrinsics give).
// std::min(a, b) is (b < a) ? b : a = _mm_min_ps(b, a), std::max(a, b) is (a < b) ? b : a =
// _mm_max_ps(b, a).
inline __m128 select(__m128 mask, __m128 a, __m128 b) {
  return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b));
}
inline __m128i select(__m128i mask, __m128i a, __m128i b) {
  return _mm_or_si128(_mm_and_si128(mask, a), _mm_andnot_si128(mask, b));
}
// static_cast<int>(std::floor(v)) for |v| < 2^31: truncate, then (v < float(i)) ? i - 1 : i
// (the compare mask is -1 where true).
inline __m128i floor_int4(__m128 v) {
  const __m128i i = _mm_cvttps_epi32(v);
  return _mm_add_epi32(i, _mm_castps_si128(_mm_cmplt_ps(v, _mm_cvtepi32_ps(i))));
}

}  // namespace alight::drivers::sim
#endif
