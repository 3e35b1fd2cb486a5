// Deterministic integer hashing, a PRNG and value noise for the simulator.
//
// Everything here is bit-exact on any x86-64 machine: integer arithmetic, and float
// arithmetic limited to +, -, * (no libm, no FMA contraction: drivers/ builds with
// -ffp-contract=off). std:: random distributions are implementation-defined, so they are
// never used; Rng draws its own uniforms and approximate normals.
#pragma once

#include <cstdint>

namespace alight::drivers::sim {

// splitmix64's finaliser: a good 64-bit mixer.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

constexpr std::uint32_t kHashX = 0x8da6b343u, kHashY = 0xd8163841u, kHashSeed = 0xcb1ab31fu;

// The finaliser of hash2, applied to the combined lattice key.
inline std::uint32_t hash_finalise(std::uint32_t h) {
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}

// A fast 32-bit hash of a 2D lattice point and a seed (lowbias32-style mixing).
inline std::uint32_t hash2(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  return hash_finalise(static_cast<std::uint32_t>(x) * kHashX ^
                       static_cast<std::uint32_t>(y) * kHashY ^ seed * kHashSeed);
}

// splitmix64 generator with uniform and approximately normal draws.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return mix64(state_);
  }
  // Uniform in [0, 1) with 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n).
  std::uint64_t below(std::uint64_t n) { return n ? next() % n : 0; }
  // Irwin-Hall: the sum of 12 uniforms minus 6 has mean 0, variance 1; no libm needed.
  double normal() {
    double s = 0.0;
    for (int i = 0; i < 12; ++i) s += uniform();
    return s - 6.0;
  }

 private:
  std::uint64_t state_;
};

inline int floor_to_int(float v) {
  const int i = static_cast<int>(v);
  return (v < static_cast<float>(i)) ? i - 1 : i;
}

// Value noise in [0, 1) at lattice spacing 1, smoothstep-interpolated.
inline float value_noise(float x, float y, std::uint32_t seed) {
  const int ix = floor_to_int(x), iy = floor_to_int(y);
  float fx = x - static_cast<float>(ix), fy = y - static_cast<float>(iy);
  fx = fx * fx * (3.0f - 2.0f * fx);
  fy = fy * fy * (3.0f - 2.0f * fy);
  constexpr float kScale = 1.0f / 16777216.0f;
  // hash2 of the four corners, sharing the lattice products ((i + 1) * K = i * K + K mod 2^32).
  const std::uint32_t hx0 = static_cast<std::uint32_t>(ix) * kHashX, hx1 = hx0 + kHashX;
  const std::uint32_t hy0 = static_cast<std::uint32_t>(iy) * kHashY, hy1 = hy0 + kHashY;
  const std::uint32_t hs = seed * kHashSeed;
  const float v00 = static_cast<float>(hash_finalise(hx0 ^ hy0 ^ hs) >> 8) * kScale;
  const float v10 = static_cast<float>(hash_finalise(hx1 ^ hy0 ^ hs) >> 8) * kScale;
  const float v01 = static_cast<float>(hash_finalise(hx0 ^ hy1 ^ hs) >> 8) * kScale;
  const float v11 = static_cast<float>(hash_finalise(hx1 ^ hy1 ^ hs) >> 8) * kScale;
  const float a = v00 + (v10 - v00) * fx;
  const float b = v01 + (v11 - v01) * fx;
  return a + (b - a) * fy;
}

// Fractal (fBm) value noise in [0, 1): octaves halve the scale and the amplitude.
inline float fbm(float x, float y, int octaves, std::uint32_t seed) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * value_noise(x, y, seed + 977u * static_cast<std::uint32_t>(o));
    norm += amp;
    amp *= 0.5f;
    x *= 2.0f;
    y *= 2.0f;
  }
  return sum / norm;
}

}  // namespace alight::drivers::sim
