// 64-bit digests of message contents, for deterministic replay: two runs (or two thread
// layouts) that produce the same messages in the same order produce the same digest.
// Every message type provides `void hash_value(Hasher&, const T&)`, found by ADL.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>
#include <type_traits>

namespace alight::engine {

// FNV-1a over bytes, finalised with a 64-bit mixer. Not cryptographic; stable across
// machines and runs.
class Hasher {
 public:
  void bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      state_ ^= p[i];
      state_ *= 0x100000001b3ull;
    }
  }
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes(&v, sizeof(T));
  }
  std::uint64_t value() const {
    std::uint64_t z = state_ + 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }

 private:
  std::uint64_t state_ = 0xcbf29ce484222325ull;
};

inline std::uint64_t combine_digest(std::uint64_t seed, std::uint64_t v) {
  return seed ^ (v + 0x9e3779b97f4a7c15ull + (seed << 6) + (seed >> 2));
}

// Built-in payloads.
inline void hash_value(Hasher& h, std::int64_t v) {
  h.pod(v);
}
inline void hash_value(Hasher& h, std::uint64_t v) {
  h.pod(v);
}
inline void hash_value(Hasher& h, double v) {
  h.pod(v);
}

}  // namespace alight::engine
