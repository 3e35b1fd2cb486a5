#include "alight/kernels/voxel_grid.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#ifdef __SSE2__
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {
namespace {

constexpr std::size_t kMaxRow = 2048;                // points per row whose keys are computed ahead
constexpr std::uint64_t kNoKey = ~std::uint64_t{0};  // key of no voxel (non-finite point)
constexpr int kPackedBits = 21;                      // per axis: voxel coordinates in [-2^20, 2^20)
constexpr std::int32_t kPackedBias = 1 << (kPackedBits - 1);
constexpr std::uint64_t kPackedMask = (std::uint64_t{1} << kPackedBits) - 1;
// Fixed-point sums: a coordinate v in the voxel of integer coordinate c (per axis) is summed
// as round(v · (2^29 / leaf)) - c · 2^29 (the product in double, rounded to nearest even):
// its offset in the voxel in steps of 2^-29 voxel. With |c| <= 2^20 the offset lies in
// (-1, 2) voxels, so it fits int32 and 2^32 of them fit an int64 sum.
constexpr int kFixedBits = 29;
constexpr double kFixedScale = 536870912.0;  // 2^29
constexpr double kFixedUnit = 1.0 / kFixedScale;
// Adding 1.5 · 2^52 rounds a double below 2^51 to an integer (to nearest even, as
// nearbyint) held in the low mantissa bits: the vector paths take its low 32 bits.
constexpr double kRoundMagic = 6755399441055744.0;

// floor(v) as int64 for finite |v| < 2^63, equal to int64(std::floor(v)) but branch-free
// without SSE4.1's roundss (truncate, then step down where truncation rounded up).
inline std::int64_t floor_to_int64(float v) {
  const std::int64_t t = static_cast<std::int64_t>(v);
  return t - (static_cast<float>(t) > v ? 1 : 0);
}

// The hash path computes the same values four or eight at a time; all paths agree bit for
// bit. `scaled_inv_leaf` is 2^29 / leaf.
inline std::int64_t fixed_offset(float v, double scaled_inv_leaf, std::int64_t c) {
  return static_cast<std::int64_t>(std::nearbyint(static_cast<double>(v) * scaled_inv_leaf)) -
         c * (std::int64_t{1} << kFixedBits);
}

// One division per voxel (1 / count) for the centroid and the colour: three more per voxel
// were ~10 % of the hash path.
inline float fixed_centroid(std::int64_t c, std::int64_t sum, double inv_count, double leaf) {
  return static_cast<float>(
      (static_cast<double>(c) + static_cast<double>(sum) * kFixedUnit * inv_count) * leaf);
}

// Per-channel mean, truncated as PCL's CentroidPoint does.
template <typename Sum>
inline std::uint32_t mean_colour(const Sum* channel_sums, double inv_count) {
  std::uint32_t packed = 0;
  for (int ch = 0; ch < 4; ++ch)
    packed |= static_cast<std::uint32_t>(static_cast<double>(channel_sums[ch]) * inv_count)
              << (8 * ch);
  return packed;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define ALIGHT_VOXEL_AVX2 1
// The hash path's key pass eight points at a time (AVX2, chosen at run time): the same
// arithmetic as the SSE2 and scalar code (floor, then offsets by mulpd, subpd, mulpd,
// cvtpd2dq), so the same keys and offsets bit for bit. Handles m rounded down to a multiple of
// 8; returns non-zero when a finite point is out of the packed range. Sets the finite points'
// bits in `finite_bits` (zeroed by the caller); eight non-finite points in a row are skipped
// (their keys and offsets are left as they were: the point loop never reads them).
__attribute__((target("avx2"))) int voxel_keys_avx2(
    const float* const coords[3], std::size_t m, const float inv[3], const double inv_d[3],
    std::uint64_t* keys, std::int64_t (*offsets)[4], std::uint64_t* finite_bits,
    const std::uint64_t* above_keys, std::uint64_t* left_bits, std::uint64_t* above_bits) {
  int out_of_range = 0;
  const __m256 zero = _mm256_setzero_ps();
  const __m256i bias = _mm256_set1_epi32(kPackedBias);
  const __m256d magic = _mm256_set1_pd(kRoundMagic);
  const __m256i low_dwords = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
  const __m256i ones = _mm256_set1_epi32(1);
  __m256i last_keys = _mm256_set1_epi64x(-1);  // the previous computed group's keys 4..7
  for (std::size_t t = 0; t + 8 <= m; t += 8) {
    __m256 p[3];
    __m256 finite = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    for (int a = 0; a < 3; ++a) {
      p[a] = _mm256_loadu_ps(coords[a] + t);
      finite = _mm256_and_ps(finite, _mm256_cmp_ps(_mm256_sub_ps(p[a], p[a]), zero, _CMP_EQ_OQ));
    }
    const int finite_mask = _mm256_movemask_ps(finite);
    if (finite_mask == 0) continue;  // NaN comes in runs (invalid depth): predictable
    finite_bits[t >> 6] |= static_cast<std::uint64_t>(finite_mask) << (t & 63);
    __m256i coord[3], offset[3], above_range = _mm256_setzero_si256();
    for (int a = 0; a < 3; ++a) {
      const __m256 f = _mm256_mul_ps(p[a], _mm256_set1_ps(inv[a]));
      const __m256i floored = _mm256_cvttps_epi32(_mm256_floor_ps(f));
      coord[a] = _mm256_add_epi32(floored, bias);
      above_range = _mm256_or_si256(above_range, coord[a]);
      const __m256d inv_a = _mm256_set1_pd(inv_d[a]);
      const __m256d lo =
          _mm256_add_pd(_mm256_mul_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(p[a])), inv_a), magic);
      const __m256d hi = _mm256_add_pd(
          _mm256_mul_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(p[a], 1)), inv_a), magic);
      const __m256i rounded = _mm256_set_m128i(
          _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(hi), low_dwords)),
          _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(lo), low_dwords)));
      offset[a] = _mm256_sub_epi32(rounded, _mm256_slli_epi32(floored, kFixedBits));
    }
    // Interleave to (x, y, z, 1) per point, widened to int64: one 32-byte add per point in
    // the point loop.
    const __m256i xy_lo = _mm256_unpacklo_epi32(offset[0], offset[1]);  // points 0 1 | 4 5
    const __m256i xy_hi = _mm256_unpackhi_epi32(offset[0], offset[1]);  // points 2 3 | 6 7
    const __m256i z1_lo = _mm256_unpacklo_epi32(offset[2], ones);
    const __m256i z1_hi = _mm256_unpackhi_epi32(offset[2], ones);
    const __m256i p04 = _mm256_unpacklo_epi64(xy_lo, z1_lo);
    const __m256i p15 = _mm256_unpackhi_epi64(xy_lo, z1_lo);
    const __m256i p26 = _mm256_unpacklo_epi64(xy_hi, z1_hi);
    const __m256i p37 = _mm256_unpackhi_epi64(xy_hi, z1_hi);
    __m256i* const out = reinterpret_cast<__m256i*>(offsets + t);
    _mm256_store_si256(out + 0, _mm256_cvtepi32_epi64(_mm256_castsi256_si128(p04)));
    _mm256_store_si256(out + 1, _mm256_cvtepi32_epi64(_mm256_castsi256_si128(p15)));
    _mm256_store_si256(out + 2, _mm256_cvtepi32_epi64(_mm256_castsi256_si128(p26)));
    _mm256_store_si256(out + 3, _mm256_cvtepi32_epi64(_mm256_castsi256_si128(p37)));
    _mm256_store_si256(out + 4, _mm256_cvtepi32_epi64(_mm256_extracti128_si256(p04, 1)));
    _mm256_store_si256(out + 5, _mm256_cvtepi32_epi64(_mm256_extracti128_si256(p15, 1)));
    _mm256_store_si256(out + 6, _mm256_cvtepi32_epi64(_mm256_extracti128_si256(p26, 1)));
    _mm256_store_si256(out + 7, _mm256_cvtepi32_epi64(_mm256_extracti128_si256(p37, 1)));
    above_range =
        _mm256_and_si256(_mm256_srli_epi32(above_range, kPackedBits), _mm256_castps_si256(finite));
    out_of_range |= _mm256_movemask_ps(_mm256_castsi256_ps(
                        _mm256_cmpeq_epi32(above_range, _mm256_setzero_si256()))) ^
                    0xff;
    const __m256i not_finite = _mm256_castps_si256(_mm256_cmp_ps(finite, zero, _CMP_EQ_OQ));
    __m256i lo_keys = _mm256_cvtepi32_epi64(_mm256_castsi256_si128(not_finite));
    __m256i hi_keys = _mm256_cvtepi32_epi64(_mm256_extracti128_si256(not_finite, 1));
    for (int a = 0; a < 3; ++a) {
      lo_keys = _mm256_or_si256(
          lo_keys, _mm256_slli_epi64(_mm256_cvtepu32_epi64(_mm256_castsi256_si128(coord[a])),
                                     a * kPackedBits));
      hi_keys = _mm256_or_si256(
          hi_keys, _mm256_slli_epi64(_mm256_cvtepu32_epi64(_mm256_extracti128_si256(coord[a], 1)),
                                     a * kPackedBits));
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(keys + t), lo_keys);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(keys + t + 4), hi_keys);
    // Equal keys left (keys shifted by one lane; the previous group's last key, stale after
    // a skipped group, is masked by its finite bit later) and above.
    const __m256i left_lo = _mm256_blend_epi32(_mm256_permute4x64_epi64(lo_keys, 0x93),
                                               _mm256_permute4x64_epi64(last_keys, 0xff), 0x03);
    const __m256i left_hi = _mm256_blend_epi32(_mm256_permute4x64_epi64(hi_keys, 0x93),
                                               _mm256_permute4x64_epi64(lo_keys, 0xff), 0x03);
    last_keys = hi_keys;
    const int left = _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(lo_keys, left_lo))) |
                     _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(hi_keys, left_hi)))
                         << 4;
    const __m256i* const up = reinterpret_cast<const __m256i*>(above_keys + t);
    const int above =
        _mm256_movemask_pd(
            _mm256_castsi256_pd(_mm256_cmpeq_epi64(lo_keys, _mm256_loadu_si256(up)))) |
        _mm256_movemask_pd(
            _mm256_castsi256_pd(_mm256_cmpeq_epi64(hi_keys, _mm256_loadu_si256(up + 1))))
            << 4;
    left_bits[t >> 6] |= static_cast<std::uint64_t>(left) << (t & 63);
    above_bits[t >> 6] |= static_cast<std::uint64_t>(above) << (t & 63);
  }
  return out_of_range;
}
#endif

// Lane types for the record updates: GCC vector extensions, so one source compiles to SSE2
// (the baseline build) and to AVX2 in the dispatched copy.
typedef std::int64_t Sum4 __attribute__((vector_size(32), may_alias));
typedef std::uint32_t Channels4 __attribute__((vector_size(16), may_alias));

// Packed rgba → four uint32 channels (byte c → lane c). GCC's own lowering of the byte
// widening is scalar; SSE2's unpacks are in both copies of the point loop.
inline Channels4 channels_of(std::uint32_t rgba) {
#ifdef __SSE2__
  const __m128i zero = _mm_setzero_si128();
  const __m128i c =
      _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(static_cast<int>(rgba)), zero), zero);
  Channels4 out;
  std::memcpy(&out, &c, sizeof out);
  return out;
#else
  return Channels4{rgba & 0xffu, (rgba >> 8) & 0xffu, (rgba >> 16) & 0xffu, rgba >> 24};
#endif
}

// Read instead of a new record's (unwritten) sums.
constexpr voxel_detail::VoxelSum kZeroSum{0, 0, 0, 0};
constexpr voxel_detail::ColourSum kZeroColour{{0, 0, 0, 0}};

// The point loop's state across rows.
struct RowLoopState {
  std::uint32_t records = 0;  // records created so far
  std::uint64_t* record_key;
  voxel_detail::VoxelSum* record_sum;
  voxel_detail::ColourSum* record_colour;
};

// Branch-free selects on bit `pos` of `word`: bt + cmov / sbb on x86-64 (GCC turns
// ?: on these into branches, which mispredict at every run change and every new voxel).
#if defined(__x86_64__) && defined(__GNUC__)
template <typename T>
inline T pick(std::uint64_t word, std::uint64_t pos, T if_set, T if_clear) {
  static_assert(sizeof(T) == 8 || sizeof(T) == 4);
  asm("bt %[pos], %[word]\n\tcmovc %[set], %[out]"
      : [out] "+r"(if_clear)
      : [pos] "r"(pos), [word] "r"(word), [set] "r"(if_set)
      : "cc");
  return if_clear;
}
inline std::int64_t bit_mask(std::uint64_t word, std::uint64_t pos) {  // bit set: all ones
  std::int64_t mask;
  asm("bt %[pos], %[word]\n\tsbb %[out], %[out]"
      : [out] "=r"(mask)
      : [pos] "r"(pos), [word] "r"(word)
      : "cc");
  return mask;
}
#else
template <typename T>
inline T pick(std::uint64_t word, std::uint64_t pos, T if_set, T if_clear) {
  if constexpr (std::is_pointer_v<T>) {
    const std::uintptr_t mask = std::uintptr_t{0} - ((word >> pos) & 1);
    const auto a = reinterpret_cast<std::uintptr_t>(if_clear);
    const auto b = reinterpret_cast<std::uintptr_t>(if_set);
    return reinterpret_cast<T>(a ^ ((a ^ b) & mask));
  } else {
    const T mask = T{0} - static_cast<T>((word >> pos) & 1);
    return if_clear ^ ((if_clear ^ if_set) & mask);
  }
}
inline std::int64_t bit_mask(std::uint64_t word, std::uint64_t pos) {
  return -static_cast<std::int64_t>((word >> pos) & 1);
}
#endif

// One row's finite points (visited through the key pass's finite bits: the ~98 k NaN points
// of the table scene cost nothing here), without a branch per point and without comparing
// keys (the key pass did, eight at a time): a point's record is that of the point to its left
// (same key, both finite), else that of the point above (same column, previous row), else a
// new one. The new record's key is written at every point, past the last record, and kept by
// counting it. There is no lookup of older voxels: a voxel met again gets another record
// (40,545 records for 32,921 voxels on the table scene), merged after the sort, exactly,
// since the sums are integers (a lookup's branch mispredicted at most new voxels, and cost
// more than the merge of the extra records).
// A record's sums are stored (not added) at every point: the running sums of the current run
// of points in one voxel stay in a register (a read-modify-write per point chained a run's
// points at store-forwarding latency). A run starts from the sums stored in the record above
// or from zero (a new record; read from kZeroSum, as is any point within a run, so no load
// waits for a recent store).
template <bool kColor>
__attribute__((always_inline)) inline void accumulate_row(RowLoopState& s,
                                                          voxel_detail::RowBlock* row,
                                                          const voxel_detail::RowBlock* prev,
                                                          std::size_t m,
                                                          const std::uint32_t* rgba) {
  std::uint64_t* const record_key = s.record_key;
  voxel_detail::VoxelSum* const sums = s.record_sum;
  voxel_detail::ColourSum* const colours = s.record_colour;
  std::uint32_t records = s.records;
  std::uint32_t last_voxel = 0;
  Sum4 run_sum{};
  Channels4 run_colour{};
  const std::size_t words = (m + 63) / 64;
  std::uint64_t finite_before = 0;  // the previous word's top finite bit, at bit 0
  for (std::size_t w = 0; w < words; ++w) {
    const std::uint64_t finite = row->finite_bits[w];
    const std::uint64_t left_finite = (finite << 1) | finite_before;
    finite_before = finite >> 63;
    const std::uint64_t same = row->same_as_left_bits[w] & finite & left_finite;
    const std::uint64_t from_above = row->same_as_above_bits[w] & finite & ~same;
    // (Everything per column addressed from `row` and `prev` and t: few live registers.)
    std::uint64_t bits = finite;
    while (bits != 0) {
      const std::uint64_t pos = static_cast<std::uint64_t>(std::countr_zero(bits));
      const std::size_t t = w * 64 + pos;
      bits &= bits - 1;
      std::uint32_t voxel = pick(from_above, pos, prev->voxel[t], records);
      voxel = pick(same, pos, last_voxel, voxel);
      record_key[records] = row->key[t];
      records += voxel == records ? 1u : 0u;  // a new record (older ones are below)
      row->voxel[t] = voxel;
      last_voxel = voxel;
      const std::int64_t keep = bit_mask(same, pos);
      const Sum4* const sum_from = reinterpret_cast<const Sum4*>(pick(
          from_above, pos, static_cast<const voxel_detail::VoxelSum*>(&sums[voxel]), &kZeroSum));
      run_sum = (run_sum & keep) + *sum_from + *reinterpret_cast<const Sum4*>(row->offset[t]);
      *reinterpret_cast<Sum4*>(&sums[voxel]) = run_sum;
      if constexpr (kColor) {
        const Channels4* const colour_from = reinterpret_cast<const Channels4*>(
            pick(from_above, pos, static_cast<const voxel_detail::ColourSum*>(&colours[voxel]),
                 &kZeroColour));
        run_colour =
            (run_colour & static_cast<std::uint32_t>(keep)) + *colour_from + channels_of(rgba[t]);
        *reinterpret_cast<Channels4*>(&colours[voxel]) = run_colour;
      }
    }
  }
  s.records = records;
}

template <bool kColor>
void accumulate_row_baseline(RowLoopState& s, voxel_detail::RowBlock* row,
                             const voxel_detail::RowBlock* prev, std::size_t m,
                             const std::uint32_t* rgba) {
  accumulate_row<kColor>(s, row, prev, m, rgba);
}

#ifdef ALIGHT_VOXEL_AVX2
template <bool kColor>
__attribute__((target("avx2"))) void accumulate_row_avx2(RowLoopState& s,
                                                         voxel_detail::RowBlock* row,
                                                         const voxel_detail::RowBlock* prev,
                                                         std::size_t m, const std::uint32_t* rgba) {
  accumulate_row<kColor>(s, row, prev, m, rgba);
}
#endif

// Per axis, the smallest and largest packed (biased) voxel coordinate of n keys; in 32-bit
// lanes (coordinates are 21 bits), which the AVX2 copy vectorises.
__attribute__((always_inline)) inline void key_box(const std::uint64_t* keys, std::size_t n,
                                                   std::uint32_t lo[3], std::uint32_t hi[3]) {
  std::uint32_t lo_x = ~0u, lo_y = ~0u, lo_z = ~0u, hi_x = 0, hi_y = 0, hi_z = 0;
  for (std::size_t v = 0; v < n; ++v) {
    const std::uint64_t k = keys[v];
    const auto x = static_cast<std::uint32_t>(k & kPackedMask);
    const auto y = static_cast<std::uint32_t>((k >> kPackedBits) & kPackedMask);
    const auto z = static_cast<std::uint32_t>(k >> (2 * kPackedBits));
    lo_x = std::min(lo_x, x);
    lo_y = std::min(lo_y, y);
    lo_z = std::min(lo_z, z);
    hi_x = std::max(hi_x, x);
    hi_y = std::max(hi_y, y);
    hi_z = std::max(hi_z, z);
  }
  lo[0] = lo_x, lo[1] = lo_y, lo[2] = lo_z;
  hi[0] = hi_x, hi[1] = hi_y, hi[2] = hi_z;
}

// Keys relative to the box as bit fields (z, y, x), and the identity permutation.
__attribute__((always_inline)) inline void relative_keys(const std::uint64_t* keys, std::size_t n,
                                                         const std::uint64_t lo[3], int shift_y,
                                                         int shift_z, std::uint64_t* out,
                                                         std::uint32_t* index) {
  const std::uint64_t lo_x = lo[0], lo_y = lo[1], lo_z = lo[2];
  for (std::size_t v = 0; v < n; ++v) {
    const std::uint64_t k = keys[v];
    out[v] = ((k & kPackedMask) - lo_x) | ((((k >> kPackedBits) & kPackedMask) - lo_y) << shift_y) |
             (((k >> (2 * kPackedBits)) - lo_z) << shift_z);
  }
  for (std::size_t v = 0; v < n; ++v) index[v] = static_cast<std::uint32_t>(v);
}

void key_box_baseline(const std::uint64_t* keys, std::size_t n, std::uint32_t lo[3],
                      std::uint32_t hi[3]) {
  key_box(keys, n, lo, hi);
}
void relative_keys_baseline(const std::uint64_t* keys, std::size_t n, const std::uint64_t lo[3],
                            int shift_y, int shift_z, std::uint64_t* out, std::uint32_t* index) {
  relative_keys(keys, n, lo, shift_y, shift_z, out, index);
}
#ifdef ALIGHT_VOXEL_AVX2
__attribute__((target("avx2"))) void key_box_avx2(const std::uint64_t* keys, std::size_t n,
                                                  std::uint32_t lo[3], std::uint32_t hi[3]) {
  key_box(keys, n, lo, hi);
}
__attribute__((target("avx2"))) void relative_keys_avx2(const std::uint64_t* keys, std::size_t n,
                                                        const std::uint64_t lo[3], int shift_y,
                                                        int shift_z, std::uint64_t* out,
                                                        std::uint32_t* index) {
  relative_keys(keys, n, lo, shift_y, shift_z, out, index);
}
#endif

// The merge's inputs: records sorted by relative key (bit fields z, y, x), and the output.
struct MergeArgs {
  const std::uint64_t* keys;
  const std::uint32_t* index;
  std::size_t records;
  const voxel_detail::VoxelSum* sums;
  const voxel_detail::ColourSum* colours;
  float *out_x, *out_y, *out_z;
  std::uint32_t* out_rgba;
  std::uint32_t* counts;  // per voxel
  double leaf[3];
  std::int64_t base[3];  // voxel coordinate of relative coordinate 0
  std::uint64_t mask_x, mask_y;
  int shift_y, shift_z;
};

typedef std::int32_t Lanes4i __attribute__((vector_size(16)));
typedef double Lanes4d __attribute__((vector_size(32)));

// Mean colour as mean_colour (channel sum in double, times 1 / count, truncated), four
// channels at once: the same products, so the same bytes.
inline std::uint32_t mean_colour_lanes(Channels4 sums, double inv_count) {
  // uint32 → double exactly: flip the sign bit, convert signed, add 2^31 back.
  const Lanes4i biased = (Lanes4i)(sums ^ 0x80000000u);
  const Lanes4d channel = __builtin_convertvector(biased, Lanes4d) + 2147483648.0;
  const Lanes4i mean = __builtin_convertvector(channel * inv_count, Lanes4i);  // truncates
#ifdef __SSE2__
  __m128i packed;
  std::memcpy(&packed, &mean, sizeof packed);
  packed = _mm_packus_epi16(_mm_packs_epi32(packed, packed), packed);  // each lane <= 255
  return static_cast<std::uint32_t>(_mm_cvtsi128_si32(packed));
#else
  return static_cast<std::uint32_t>(mean[0]) | static_cast<std::uint32_t>(mean[1]) << 8 |
         static_cast<std::uint32_t>(mean[2]) << 16 | static_cast<std::uint32_t>(mean[3]) << 24;
#endif
}

// Merges the records of each voxel (adjacent after the sort) and writes the voxels in one
// branch-free pass: a running sum over the sorted records, restarted at each new key, whose
// centroid is stored at every record to its voxel's output slot (the last store, made with
// the voxel's total, stays). Returns the number of voxels.
template <bool kColor>
__attribute__((always_inline)) inline std::size_t merge_records(const MergeArgs& a) {
  constexpr std::size_t kAhead = 16;  // records gathered in sorted order: prefetched
  std::size_t u = ~std::size_t{0};
  std::uint64_t previous = kNoKey;  // the relative keys are < 2^63
  Sum4 run{};
  Channels4 run_colour{};
  for (std::size_t r = 0; r < a.records; ++r) {
    if (r + kAhead < a.records) {
      __builtin_prefetch(&a.sums[a.index[r + kAhead]]);
      if constexpr (kColor) __builtin_prefetch(&a.colours[a.index[r + kAhead]]);
    }
    const std::uint64_t key = a.keys[r];
    const std::uint32_t v = a.index[r];
    const std::int64_t keep = -static_cast<std::int64_t>(key == previous);
    u += static_cast<std::size_t>(keep + 1);
    previous = key;
    run = (run & keep) + *reinterpret_cast<const Sum4*>(&a.sums[v]);
    const double inv_count = 1.0 / static_cast<double>(run[3]);
    a.out_x[u] = fixed_centroid(a.base[0] + static_cast<std::int64_t>(key & a.mask_x), run[0],
                                inv_count, a.leaf[0]);
    a.out_y[u] =
        fixed_centroid(a.base[1] + static_cast<std::int64_t>((key >> a.shift_y) & a.mask_y), run[1],
                       inv_count, a.leaf[1]);
    a.out_z[u] = fixed_centroid(a.base[2] + static_cast<std::int64_t>(key >> a.shift_z), run[2],
                                inv_count, a.leaf[2]);
    a.counts[u] = static_cast<std::uint32_t>(run[3]);
    if constexpr (kColor) {
      run_colour = (run_colour & static_cast<std::uint32_t>(keep)) +
                   *reinterpret_cast<const Channels4*>(&a.colours[v]);
      a.out_rgba[u] = mean_colour_lanes(run_colour, inv_count);
    }
  }
  return u + 1;
}

template <bool kColor>
std::size_t merge_records_baseline(const MergeArgs& a) {
  return merge_records<kColor>(a);
}

#ifdef ALIGHT_VOXEL_AVX2
template <bool kColor>
__attribute__((target("avx2"))) std::size_t merge_records_avx2(const MergeArgs& a) {
  return merge_records<kColor>(a);
}
#endif

std::atomic<bool> g_avx2_allowed{true};

}  // namespace

namespace voxel_detail {
void allow_avx2(bool allowed) {
  g_avx2_allowed.store(allowed, std::memory_order_relaxed);
}
}  // namespace voxel_detail

void radix_sort_pairs(std::uint64_t* keys, std::uint32_t* values, std::uint64_t* keys_tmp,
                      std::uint32_t* values_tmp, std::size_t n, int key_bits,
                      std::vector<std::uint32_t>& histogram) {
  // Fewest passes of at most 13-bit digits (a 24-bit key: 2 passes of 12 bits, not 3 of 11).
  constexpr int kMaxDigitBits = 13;
  const int passes = std::max(1, (key_bits + kMaxDigitBits - 1) / kMaxDigitBits);
  const int digit_bits = (key_bits + passes - 1) / passes;
  const std::size_t buckets = std::size_t{1} << std::max(1, digit_bits);
  const std::uint64_t mask = buckets - 1;
  if (histogram.size() < passes * buckets) histogram.resize(passes * buckets);
  // All digit histograms in one read of the keys (the scatters are the bandwidth cost).
  std::uint32_t* hist = histogram.data();
  std::memset(hist, 0, passes * buckets * sizeof(std::uint32_t));
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t k = keys[i];
    for (int pass = 0; pass < passes; ++pass)
      ++hist[pass * buckets + ((k >> (pass * digit_bits)) & mask)];
  }
  std::uint64_t* src_k = keys;
  std::uint32_t* src_v = values;
  std::uint64_t* dst_k = keys_tmp;
  std::uint32_t* dst_v = values_tmp;
  for (int pass = 0; pass < passes; ++pass) {
    const int shift = pass * digit_bits;
    std::uint32_t* h = hist + pass * buckets;
    if (n > 0 && h[(src_k[0] >> shift) & mask] == n) continue;  // one digit: no-op
    std::uint32_t sum = 0;
    for (std::size_t b = 0; b < buckets; ++b) {
      const std::uint32_t c = h[b];
      h[b] = sum;
      sum += c;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t k = src_k[i];
      const std::uint32_t pos = h[(k >> shift) & mask]++;
      dst_k[pos] = k;
      dst_v[pos] = src_v[i];
    }
    std::swap(src_k, dst_k);
    std::swap(src_v, dst_v);
  }
  if (src_k != keys) {
    std::memcpy(keys, src_k, n * sizeof(std::uint64_t));
    std::memcpy(values, src_v, n * sizeof(std::uint32_t));
  }
}

Status VoxelGrid::configure(const VoxelGridConfig& config, std::size_t max_points) {
  for (int a = 0; a < 3; ++a) {
    if (!(config.leaf_size_m[a] > 0.0f) || !std::isfinite(config.leaf_size_m[a]))
      return Status::make(StatusCode::kInvalidArgument,
                          "voxel: leaf_size_m[%d] = %g must be a positive finite number", a,
                          static_cast<double>(config.leaf_size_m[a]));
  }
  if (config.min_points_per_voxel < 0)
    return Status::make(StatusCode::kInvalidArgument,
                        "voxel: min_points_per_voxel = %d must be >= 0",
                        config.min_points_per_voxel);
  if (max_points > std::numeric_limits<std::uint32_t>::max())
    return Status(StatusCode::kOutOfRange, "voxel: max_points exceeds 2^32-1");
  config_ = config;
  keys_.reserve(max_points);
  keys_tmp_.reserve(max_points);
  index_.reserve(max_points);
  index_tmp_.reserve(max_points);
  labels_scratch_.reserve(max_points);
  histogram_.resize(std::size_t{5} << 13);  // 64-bit keys: up to 5 digits of 13 bits
  // Hash path: at most one record per finite point (address space only: the pages touched
  // are those of the records a run creates).
  if (record_capacity_ < max_points) {  // uninitialised: only the pages a run writes are touched
    record_capacity_ = max_points;
    record_key_ = std::make_unique_for_overwrite<std::uint64_t[]>(max_points);
    record_sum_ = std::make_unique_for_overwrite<VoxelSum[]>(max_points);
    record_colour_ = std::make_unique_for_overwrite<ColourSum[]>(max_points);
  }
  static_assert(kMaxRow == kMaxRowPoints);
  if (!row_blocks_) row_blocks_ = std::make_unique_for_overwrite<RowBlock[]>(2);
  configured_ = true;
  return Status::ok();
}

// The voxel of each finite point, in input order: that of the point to its left or of the
// point above it (organised clouds: same column, previous row), else a new record (see
// accumulate_row); records of one voxel are merged after the sort, exactly, because the sums
// are integers.
bool VoxelGrid::run_hashed(const PointCloud& in, PointCloud& out) {
  const std::size_t n_in = in.size();
  const float inv[3] = {1.0f / config_.leaf_size_m[0], 1.0f / config_.leaf_size_m[1],
                        1.0f / config_.leaf_size_m[2]};
  const double inv_d[3] = {kFixedScale / config_.leaf_size_m[0],  // 2^29 / leaf
                           kFixedScale / config_.leaf_size_m[1],
                           kFixedScale / config_.leaf_size_m[2]};
  const bool color = in.has_color;
#ifdef ALIGHT_VOXEL_AVX2
  static const bool cpu_has_avx2 = __builtin_cpu_supports("avx2");
  const bool has_avx2 = cpu_has_avx2 && g_avx2_allowed.load(std::memory_order_relaxed);
#endif
  // Points are processed in rows: an organised cloud's own rows (up to kMaxRow points), else
  // runs of kMaxRow points. Each row's keys and voxels are kept for the next one; any kept
  // (key, voxel) pair is a true mapping, so for an unorganised cloud "above" is merely a
  // useless but harmless guess. Columns whose points are skipped by the key pass (eight
  // non-finite points) keep an older row's pair: also a true mapping of this run.
  const std::size_t width =
      in.is_organised() && std::size_t{in.width} * in.height == n_in && in.width <= kMaxRow
          ? in.width
          : std::min<std::size_t>(kMaxRow, n_in);
  // Fixed strides within a block: the point loop addresses all its per-column data from two
  // base registers (one pointer per array spilled three of them to the stack).
  RowBlock* cur = &row_blocks_[0];
  RowBlock* above = &row_blocks_[1];
  std::fill(above->key, above->key + width, kNoKey);
  std::fill(cur->key, cur->key + width, kNoKey);
  // (Read, though not used, by the point loop's selects wherever the row above had no point.)
  std::fill(above->voxel, above->voxel + width, 0u);
  std::fill(cur->voxel, cur->voxel + width, 0u);
  const float* xs = in.x.data();
  const float* ys = in.y.data();
  const float* zs = in.z.data();
  const std::uint32_t* rgba = in.rgba.data();

  // Keys and fixed-point offsets of points [begin, begin + m), branch-free (vectorised) but
  // for runs of non-finite points, and their finite bits: non-finite points in a computed
  // group get kNoKey; false when a finite point's voxel coordinate is out of the packed range
  // (the cloud then goes to the sort path).
  auto compute_keys = [&](std::size_t begin, std::size_t m) {
    std::uint64_t* const cur_key = cur->key;
    std::int64_t(*const offsets)[4] = cur->offset;
    std::uint64_t* const finite_bits = cur->finite_bits;
    std::uint64_t* const left_bits = cur->same_as_left_bits;
    std::uint64_t* const above_bits = cur->same_as_above_bits;
    const std::size_t words = (m + 63) / 64;
    std::fill(finite_bits, finite_bits + words, std::uint64_t{0});
    std::fill(left_bits, left_bits + words, std::uint64_t{0});
    std::fill(above_bits, above_bits + words, std::uint64_t{0});
    std::size_t compared = 0;  // points [0, compared) have their equality bits
    const float* const coords[3] = {xs + begin, ys + begin, zs + begin};
    int out_of_range = 0;
    std::size_t t = 0;
#ifdef ALIGHT_VOXEL_AVX2
    if (has_avx2) {
      out_of_range = voxel_keys_avx2(coords, m, inv, inv_d, cur_key, offsets, finite_bits,
                                     above->key, left_bits, above_bits);
      t = m & ~std::size_t{7};
      compared = t;
    }
#endif
#ifdef __SSE2__
    const __m128 zero = _mm_setzero_ps();
    const __m128i bias = _mm_set1_epi32(kPackedBias);
    const __m128d magic = _mm_set1_pd(kRoundMagic);
    const __m128i ones = _mm_set1_epi32(1);
    for (; t + 4 <= m; t += 4) {
      __m128 p[3], finite = _mm_castsi128_ps(_mm_set1_epi32(-1));
      for (int a = 0; a < 3; ++a) {
        p[a] = _mm_loadu_ps(coords[a] + t);
        finite = _mm_and_ps(finite, _mm_cmpeq_ps(_mm_sub_ps(p[a], p[a]), zero));
      }
      const int finite_mask = _mm_movemask_ps(finite);
      if (finite_mask == 0) continue;
      finite_bits[t >> 6] |= static_cast<std::uint64_t>(finite_mask) << (t & 63);
      // Range check on the biased integer coordinates: in [0, 2^21) exactly when the voxel
      // coordinate is in [-2^20, 2^20) (beyond int32, cvttps gives 0x80000000, also caught).
      __m128i coord[3], offset[3], above_range = _mm_setzero_si128();
      for (int a = 0; a < 3; ++a) {
        const __m128 f = _mm_mul_ps(p[a], _mm_set1_ps(inv[a]));
        const __m128i truncated = _mm_cvttps_epi32(f);
        // floor: one less where truncation rounded up (the compare mask is -1 there).
        const __m128i floored =
            _mm_add_epi32(truncated, _mm_castps_si128(_mm_cmpgt_ps(_mm_cvtepi32_ps(truncated), f)));
        coord[a] = _mm_add_epi32(floored, bias);
        above_range = _mm_or_si128(above_range, coord[a]);
        // Offsets as fixed_offset: low 32 bits of round(p · 2^29 / leaf) minus floor · 2^29
        // (wrapping int32 arithmetic; the true offset fits).
        const __m128d inv_a = _mm_set1_pd(inv_d[a]);
        const __m128d lo = _mm_add_pd(_mm_mul_pd(_mm_cvtps_pd(p[a]), inv_a), magic);
        const __m128d hi =
            _mm_add_pd(_mm_mul_pd(_mm_cvtps_pd(_mm_movehl_ps(p[a], p[a])), inv_a), magic);
        const __m128i rounded = _mm_unpacklo_epi64(_mm_shuffle_epi32(_mm_castpd_si128(lo), 0x08),
                                                   _mm_shuffle_epi32(_mm_castpd_si128(hi), 0x08));
        offset[a] = _mm_sub_epi32(rounded, _mm_slli_epi32(floored, kFixedBits));
      }
      const __m128i xy_lo = _mm_unpacklo_epi32(offset[0], offset[1]);  // points 0 1
      const __m128i xy_hi = _mm_unpackhi_epi32(offset[0], offset[1]);  // points 2 3
      const __m128i z1_lo = _mm_unpacklo_epi32(offset[2], ones);
      const __m128i z1_hi = _mm_unpackhi_epi32(offset[2], ones);
      __m128i* const out = reinterpret_cast<__m128i*>(offsets + t);
      const __m128i point[4] = {_mm_unpacklo_epi64(xy_lo, z1_lo), _mm_unpackhi_epi64(xy_lo, z1_lo),
                                _mm_unpacklo_epi64(xy_hi, z1_hi), _mm_unpackhi_epi64(xy_hi, z1_hi)};
      for (int q = 0; q < 4; ++q) {  // widened to int64 (sign-extended)
        const __m128i sign = _mm_srai_epi32(point[q], 31);
        _mm_store_si128(out + 2 * q, _mm_unpacklo_epi32(point[q], sign));
        _mm_store_si128(out + 2 * q + 1, _mm_unpackhi_epi32(point[q], sign));
      }
      above_range =
          _mm_and_si128(_mm_srli_epi32(above_range, kPackedBits), _mm_castps_si128(finite));
      out_of_range |=
          _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(above_range, _mm_setzero_si128()))) ^
          0xf;
      __m128i lo_keys = _mm_setzero_si128(), hi_keys = _mm_setzero_si128();
      for (int a = 0; a < 3; ++a) {
        lo_keys = _mm_or_si128(
            lo_keys,
            _mm_slli_epi64(_mm_unpacklo_epi32(coord[a], _mm_setzero_si128()), a * kPackedBits));
        hi_keys = _mm_or_si128(
            hi_keys,
            _mm_slli_epi64(_mm_unpackhi_epi32(coord[a], _mm_setzero_si128()), a * kPackedBits));
      }
      const __m128i not_finite = _mm_castps_si128(_mm_cmpeq_ps(finite, zero));
      lo_keys = _mm_or_si128(lo_keys, _mm_unpacklo_epi32(not_finite, not_finite));
      hi_keys = _mm_or_si128(hi_keys, _mm_unpackhi_epi32(not_finite, not_finite));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(cur_key + t), lo_keys);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(cur_key + t + 2), hi_keys);
    }
#endif
    constexpr float kLimit = static_cast<float>(kPackedBias);
    for (; t < m; ++t) {
      bool finite = true, in_range = true;
      std::uint64_t key = 0;
      for (int a = 0; a < 3; ++a) {
        const float v = coords[a][t];
        finite = finite && v - v == 0.0f;
        const float f = v * inv[a];
        const bool bounded = f >= -kLimit && f < kLimit;
        in_range = in_range && bounded;
        const std::int64_t c = bounded ? floor_to_int64(f) : 0;
        // (Wrapped to int32 as the vector paths do; the true offset fits.)
        offsets[t][a] = bounded ? static_cast<std::int32_t>(fixed_offset(v, inv_d[a], c)) : 0;
        key |= static_cast<std::uint64_t>(c + kPackedBias) << (a * kPackedBits);
      }
      offsets[t][3] = 1;
      out_of_range |= (finite && !in_range) ? 1 : 0;
      cur_key[t] = finite ? key : kNoKey;
      finite_bits[t >> 6] |= static_cast<std::uint64_t>(finite ? 1 : 0) << (t & 63);
    }
    // The equality bits the vector pass did not set (scalar: only the baseline path's cost).
    for (std::size_t i = compared; i < m; ++i) {
      const std::uint64_t bit = std::uint64_t{1} << (i & 63);
      if (i > 0 && cur_key[i] == cur_key[i - 1]) left_bits[i >> 6] |= bit;
      if (cur_key[i] == above->key[i]) above_bits[i >> 6] |= bit;
    }
    return out_of_range == 0;
  };

  RowLoopState state{.record_key = record_key_.get(),
                     .record_sum = record_sum_.get(),
                     .record_colour = record_colour_.get()};
  for (std::size_t begin = 0; begin < n_in; begin += width) {
    const std::size_t m = std::min(width, n_in - begin);
    if (!compute_keys(begin, m)) return false;
    const std::uint32_t* const row_rgba = color ? rgba + begin : nullptr;
#ifdef ALIGHT_VOXEL_AVX2
    if (has_avx2) {
      if (color)
        accumulate_row_avx2<true>(state, cur, above, m, row_rgba);
      else
        accumulate_row_avx2<false>(state, cur, above, m, row_rgba);
    } else
#endif
    {
      if (color)
        accumulate_row_baseline<true>(state, cur, above, m, row_rgba);
      else
        accumulate_row_baseline<false>(state, cur, above, m, row_rgba);
    }
    std::swap(cur, above);
  }
  const std::size_t records = state.records;
  if (records == 0) {
    out.clear();
    return true;
  }

  // PCL's order is (z, y, x) lexicographic, which the packed key already is; re-key relative
  // to the occupied voxels' box to sort fewer digits.
  const std::uint64_t* const record_key = record_key_.get();
  std::uint32_t lo32[3], hi32[3];
#ifdef ALIGHT_VOXEL_AVX2
  if (has_avx2)
    key_box_avx2(record_key, records, lo32, hi32);
  else
#endif
    key_box_baseline(record_key, records, lo32, hi32);
  const std::uint64_t lo[3] = {lo32[0], lo32[1], lo32[2]}, hi[3] = {hi32[0], hi32[1], hi32[2]};
  // Bit fields (z, y, x) relative to that box: sorted in PCL's order, decoded by shifts.
  const int bits_x = std::bit_width(hi[0] - lo[0]), bits_y = std::bit_width(hi[1] - lo[1]);
  const int bits_z = std::bit_width(hi[2] - lo[2]);
  const int shift_y = bits_x, shift_z = bits_x + bits_y;
  const int key_bits = std::max(1, bits_x + bits_y + bits_z);
  keys_.resize(records);
  index_.resize(records);
  keys_tmp_.resize(records);
  index_tmp_.resize(records);
#ifdef ALIGHT_VOXEL_AVX2
  if (has_avx2)
    relative_keys_avx2(record_key, records, lo, shift_y, shift_z, keys_.data(), index_.data());
  else
#endif
    relative_keys_baseline(record_key, records, lo, shift_y, shift_z, keys_.data(), index_.data());
  radix_sort_pairs(keys_.data(), index_.data(), keys_tmp_.data(), index_tmp_.data(), records,
                   key_bits, histogram_);

  // Merge the records of each voxel and write the voxels (merge_records); point counts go to
  // index_tmp_ (free after the sort).
  const VoxelSum* const rec_sum = record_sum_.get();
  const ColourSum* const rec_colour = record_colour_.get();
  out.resize(records);  // an upper bound; within capacity once warm; every slot is written
  float* const out_x = out.x.data();
  float* const out_y = out.y.data();
  float* const out_z = out.z.data();
  std::uint32_t* const out_rgba = out.rgba.data();
  std::uint32_t* const counts = index_tmp_.data();
  const double leaf[3] = {config_.leaf_size_m[0], config_.leaf_size_m[1], config_.leaf_size_m[2]};
  const std::int64_t base[3] = {static_cast<std::int64_t>(lo[0]) - kPackedBias,
                                static_cast<std::int64_t>(lo[1]) - kPackedBias,
                                static_cast<std::int64_t>(lo[2]) - kPackedBias};
  const MergeArgs args{.keys = keys_.data(),
                       .index = index_.data(),
                       .records = records,
                       .sums = rec_sum,
                       .colours = rec_colour,
                       .out_x = out_x,
                       .out_y = out_y,
                       .out_z = out_z,
                       .out_rgba = out_rgba,
                       .counts = counts,
                       .leaf = {leaf[0], leaf[1], leaf[2]},
                       .base = {base[0], base[1], base[2]},
                       .mask_x = (std::uint64_t{1} << bits_x) - 1,
                       .mask_y = (std::uint64_t{1} << bits_y) - 1,
                       .shift_y = shift_y,
                       .shift_z = shift_z};
  std::size_t u = 0;
#ifdef ALIGHT_VOXEL_AVX2
  if (has_avx2)
    u = color ? merge_records_avx2<true>(args) : merge_records_avx2<false>(args);
  else
#endif
    u = color ? merge_records_baseline<true>(args) : merge_records_baseline<false>(args);
  const std::size_t voxels = u;
  std::size_t kept = voxels;
  const std::uint32_t min_pts =
      static_cast<std::uint32_t>(std::max(1, config_.min_points_per_voxel));
  if (min_pts > 1) {  // drop the voxels with fewer points, keeping the order
    kept = 0;
    for (std::size_t o = 0; o < voxels; ++o) {
      if (counts[o] < min_pts) continue;
      out_x[kept] = out_x[o];
      out_y[kept] = out_y[o];
      out_z[kept] = out_z[o];
      if (color) out_rgba[kept] = out_rgba[o];
      ++kept;
    }
  }
  out.resize(kept);
  occupied_voxels_ = voxels;
  return true;
}

Status VoxelGrid::run(const PointCloud& in, PointCloud& out) {
  if (!configured_) return Status(StatusCode::kFailedPrecondition, "voxel: run before configure");
  out.copy_layout_from(in);
  out.has_normals = false;
  occupied_voxels_ = 0;
  const std::size_t n_in = in.size();
  if (n_in > std::numeric_limits<std::uint32_t>::max()) {
    out.clear();
    return Status(StatusCode::kOutOfRange, "voxel: more than 2^32-1 input points");
  }
  // (Not cleared first: the hash path resizes `out` from its previous size, so only the
  // points beyond it are zero-filled before being written.)
  // The hash path reserves one record per point (only within the configured capacity) and
  // sums colour channels in uint32 (exact below 2^24 points: 255 · 2^24 < 2^32).
  if (!in.has_label && n_in <= record_capacity_ && n_in < (std::size_t{1} << 24) &&
      run_hashed(in, out))
    return Status::ok();
  occupied_voxels_ = 0;
  out.clear();
  return run_sorted(in, out);
}

Status VoxelGrid::run_sorted(const PointCloud& in, PointCloud& out) {
  const std::size_t n_in = in.size();

  // Bounding box of the finite points.
  float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                 std::numeric_limits<float>::max()};
  float hi[3] = {-lo[0], -lo[1], -lo[2]};
  std::size_t n = 0;
  for (std::size_t i = 0; i < n_in; ++i) {
    if (!in.is_finite(i)) continue;
    ++n;
    lo[0] = std::min(lo[0], in.x[i]);
    hi[0] = std::max(hi[0], in.x[i]);
    lo[1] = std::min(lo[1], in.y[i]);
    hi[1] = std::max(hi[1], in.y[i]);
    lo[2] = std::min(lo[2], in.z[i]);
    hi[2] = std::max(hi[2], in.z[i]);
  }
  if (n == 0) return Status::ok();

  // PCL: inverse leaf in float, voxel coordinate floor(p * inverse) in float.
  float inv[3];
  std::int64_t min_b[3], div_b[3];
  bool fixed = true;
  const double inv_d[3] = {kFixedScale / config_.leaf_size_m[0],  // 2^29 / leaf
                           kFixedScale / config_.leaf_size_m[1],
                           kFixedScale / config_.leaf_size_m[2]};
  const double leaf[3] = {config_.leaf_size_m[0], config_.leaf_size_m[1], config_.leaf_size_m[2]};
  constexpr double kMaxIndex = 4.0e18;  // comfortably inside int64
  for (int a = 0; a < 3; ++a) {
    inv[a] = 1.0f / config_.leaf_size_m[a];
    const float lo_s = std::floor(lo[a] * inv[a]);
    const float hi_s = std::floor(hi[a] * inv[a]);
    if (!std::isfinite(lo_s) || !std::isfinite(hi_s) || std::abs(double(lo_s)) > kMaxIndex ||
        std::abs(double(hi_s)) > kMaxIndex)
      return Status::make(StatusCode::kOutOfRange,
                          "voxel: coordinates up to %g m on axis %d are too large for leaf %g m",
                          std::max(std::abs(double(lo[a])), std::abs(double(hi[a]))), a,
                          double(config_.leaf_size_m[a]));
    min_b[a] = static_cast<std::int64_t>(lo_s);
    div_b[a] = static_cast<std::int64_t>(hi_s) - min_b[a] + 1;
    // Fixed-point sums (as the hash path) while every voxel coordinate is within its range.
    fixed =
        fixed && lo_s >= -static_cast<float>(kPackedBias) && hi_s < static_cast<float>(kPackedBias);
  }
  const double cells_estimate =
      static_cast<double>(div_b[0]) * static_cast<double>(div_b[1]) * static_cast<double>(div_b[2]);
  if (cells_estimate > 9.0e18)
    return Status::make(StatusCode::kOutOfRange,
                        "voxel: grid of %lld x %lld x %lld voxels exceeds 2^63; use a larger leaf",
                        static_cast<long long>(div_b[0]), static_cast<long long>(div_b[1]),
                        static_cast<long long>(div_b[2]));
  const std::uint64_t mul_y = static_cast<std::uint64_t>(div_b[0]);
  const std::uint64_t mul_z = mul_y * static_cast<std::uint64_t>(div_b[1]);
  const std::uint64_t max_key = mul_z * static_cast<std::uint64_t>(div_b[2]) - 1;
  const int key_bits = max_key == 0 ? 1 : 64 - std::countl_zero(max_key);

  keys_.resize(n);
  index_.resize(n);
  keys_tmp_.resize(n);
  index_tmp_.resize(n);

  auto key_of = [&](std::size_t i) {
    const std::int64_t ix = floor_to_int64(in.x[i] * inv[0]) - min_b[0];
    const std::int64_t iy = floor_to_int64(in.y[i] * inv[1]) - min_b[1];
    const std::int64_t iz = floor_to_int64(in.z[i] * inv[2]) - min_b[2];
    return static_cast<std::uint64_t>(ix) + static_cast<std::uint64_t>(iy) * mul_y +
           static_cast<std::uint64_t>(iz) * mul_z;
  };

  if (n == n_in) {  // dense: keys at their own position, possibly in parallel
    auto body = [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        keys_[i] = key_of(i);
        index_[i] = static_cast<std::uint32_t>(i);
      }
    };
#ifdef ALIGHT_HAVE_TBB
    if (config_.use_parallel && n >= 50000) {
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(0, n, 16384),
          [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
    } else {
      body(0, n);
    }
#else
    body(0, n);
#endif
  } else {
    std::size_t w = 0;
    for (std::size_t i = 0; i < n_in; ++i) {
      if (!in.is_finite(i)) continue;
      keys_[w] = key_of(i);
      index_[w] = static_cast<std::uint32_t>(i);
      ++w;
    }
  }

  radix_sort_pairs(keys_.data(), index_.data(), keys_tmp_.data(), index_tmp_.data(), n, key_bits,
                   histogram_);

  // Find the voxel runs once (their starts go to the sort's now free scratch), counting the
  // kept voxels to size the output once.
  const std::size_t min_pts = static_cast<std::size_t>(std::max(1, config_.min_points_per_voxel));
  std::uint32_t* run_start = index_tmp_.data();
  std::size_t runs = 0, kept = 0;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i + 1;
    const std::uint64_t key = keys_[i];
    while (j < n && keys_[j] == key) ++j;
    run_start[runs++] = static_cast<std::uint32_t>(i);
    kept += j - i >= min_pts ? 1 : 0;
    i = j;
  }
  occupied_voxels_ = runs;
  out.resize(kept);

  std::size_t o = 0;
  for (std::size_t r = 0; r < runs; ++r) {
    const std::size_t i = run_start[r];
    const std::size_t j = r + 1 < runs ? run_start[r + 1] : n;
    if (j - i >= min_pts) {
      const double inv_count = 1.0 / static_cast<double>(j - i);
      if (fixed) {  // the hash path's sums, exactly
        const std::uint32_t first = index_[i];
        const std::int64_t c[3] = {floor_to_int64(in.x[first] * inv[0]),
                                   floor_to_int64(in.y[first] * inv[1]),
                                   floor_to_int64(in.z[first] * inv[2])};
        std::int64_t sx = 0, sy = 0, sz = 0;
        for (std::size_t t = i; t < j; ++t) {
          const std::uint32_t p = index_[t];
          sx += fixed_offset(in.x[p], inv_d[0], c[0]);
          sy += fixed_offset(in.y[p], inv_d[1], c[1]);
          sz += fixed_offset(in.z[p], inv_d[2], c[2]);
        }
        out.x[o] = fixed_centroid(c[0], sx, inv_count, leaf[0]);
        out.y[o] = fixed_centroid(c[1], sy, inv_count, leaf[1]);
        out.z[o] = fixed_centroid(c[2], sz, inv_count, leaf[2]);
      } else {  // beyond the fixed-point range: double sums in input order
        double sx = 0, sy = 0, sz = 0;
        for (std::size_t t = i; t < j; ++t) {
          const std::uint32_t p = index_[t];
          sx += in.x[p];
          sy += in.y[p];
          sz += in.z[p];
        }
        out.x[o] = static_cast<float>(sx * inv_count);
        out.y[o] = static_cast<float>(sy * inv_count);
        out.z[o] = static_cast<float>(sz * inv_count);
      }
      if (out.has_color) {
        // Integer sums are exact (and equal to the double sums PCL forms): < 2^40 ≪ 2^53.
        std::uint64_t c0 = 0, c1 = 0, c2 = 0, c3 = 0;
        for (std::size_t t = i; t < j; ++t) {
          const std::uint32_t v = in.rgba[index_[t]];
          c0 += v & 0xffu;
          c1 += (v >> 8) & 0xffu;
          c2 += (v >> 16) & 0xffu;
          c3 += v >> 24;
        }
        const std::uint64_t c[4] = {c0, c1, c2, c3};
        out.rgba[o] = mean_colour(c, inv_count);
      }
      if (out.has_label) {
        labels_scratch_.resize(j - i);
        for (std::size_t t = i; t < j; ++t) labels_scratch_[t - i] = in.label[index_[t]];
        std::sort(labels_scratch_.begin(), labels_scratch_.end());
        std::uint32_t best = labels_scratch_[0];
        std::size_t best_count = 0;
        for (std::size_t a = 0; a < labels_scratch_.size();) {
          std::size_t b = a + 1;
          while (b < labels_scratch_.size() && labels_scratch_[b] == labels_scratch_[a]) ++b;
          if (b - a > best_count) {
            best_count = b - a;
            best = labels_scratch_[a];
          }
          a = b;
        }
        out.label[o] = best;
      }
      ++o;
    }
  }
  return Status::ok();
}

}  // namespace alight::kernels
