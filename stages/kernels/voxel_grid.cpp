#include "alight/kernels/voxel_grid.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {
namespace {

constexpr std::size_t kMaxRow = 2048;  // points per row whose keys are computed ahead (16 KiB)

// floor(v) as int64 for finite |v| < 2^63, equal to int64(std::floor(v)) but branch-free
// without SSE4.1's roundss (truncate, then step down where truncation rounded up).
inline std::int64_t floor_to_int64(float v) {
  const std::int64_t t = static_cast<std::int64_t>(v);
  return t - (static_cast<float>(t) > v ? 1 : 0);
}

}  // namespace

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
  // Hash path: at most one voxel per point, table at most half full (address space only; the
  // table in use is sized from the previous run's voxel count).
  table_capacity_ = std::bit_ceil(std::max<std::size_t>(2 * max_points, 1024));
  slots_.reserve(table_capacity_);
  voxel_key_.reserve(max_points + 1);  // voxel 0: always zero (see run_hashed)
  voxel_sum_.reserve(max_points + 1);
  voxel_color_.reserve(max_points + 1);
  centroid_.reserve(max_points);
  row_key_.reserve(2 * kMaxRow);
  row_voxel_.reserve(2 * kMaxRow);
  table_bits_ = 0;
  configured_ = true;
  return Status::ok();
}

namespace {

constexpr std::uint64_t kFreeSlot = ~std::uint64_t{0};   // key of no voxel (non-finite point)
constexpr std::uint64_t kEmptySlot = ~std::uint64_t{0};  // an empty hash slot
// The first finite point's voxel coordinates must be within ±2^24 (so the biased int32
// arithmetic of the key pass cannot wrap into range).
constexpr float kBaseLimit = 16777216.0f;

inline std::size_t slot_of(std::uint64_t key, int bits) {
  return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
}

}  // namespace

__attribute__((noinline)) void VoxelGrid::grow_table() {  // rare: kept out of the loop
  table_bits_ += 1;
  const std::size_t slots = std::size_t{1} << table_bits_;
  slots_.assign(slots, kEmptySlot);
  const std::size_t mask = slots - 1;
  for (std::uint32_t v = 1; v < voxel_key_.size(); ++v) {
    std::size_t s = slot_of(voxel_key_[v], table_bits_);
    while (slots_[s] != kEmptySlot) s = (s + 1) & mask;
    slots_[s] = (voxel_key_[v] << slot_id_bits_) | v;
  }
}

// Inlined into the point loop (a call there spilled its registers once per lookup).
__attribute__((always_inline)) inline std::uint32_t VoxelGrid::insert_voxel(
    std::uint64_t packed_key, bool color) {
  const std::size_t mask = (std::size_t{1} << table_bits_) - 1;
  std::size_t s = slot_of(packed_key, table_bits_);
  std::uint64_t* const slots = slots_.data();
  const int id_bits = slot_id_bits_;
  // A slot holds key << id_bits | voxel id: one load answers the probe.
  for (;;) {
    const std::uint64_t slot = slots[s];
    if (slot == kEmptySlot) break;
    if ((slot >> id_bits) == packed_key)
      return static_cast<std::uint32_t>(slot & ((std::uint64_t{1} << id_bits) - 1));
    s = (s + 1) & mask;
  }
  const std::uint32_t v = static_cast<std::uint32_t>(voxel_key_.size());
  slots[s] = (packed_key << id_bits) | v;
  // All within the capacities reserved in configure (at most one voxel per point).
  voxel_key_.push_back(packed_key);
  voxel_sum_.push_back({0.0, 0.0, 0.0, 0.0});
  if (color) voxel_color_.push_back({0, 0, 0, 0});
  // Keep the load at most 3/4 (the slot table's capacity was reserved for 1/2).
  if (4 * voxel_key_.size() > 3 * (std::size_t{1} << table_bits_) &&
      (std::size_t{1} << (table_bits_ + 1)) <= table_capacity_) [[unlikely]]
    grow_table();
  return v;
}

bool VoxelGrid::run_hashed(const PointCloud& in, PointCloud& out) {
  const std::size_t n_in = in.size();
  const float inv[3] = {1.0f / config_.leaf_size_m[0], 1.0f / config_.leaf_size_m[1],
                        1.0f / config_.leaf_size_m[2]};
  // Start from a table sized for the previous run's voxels (the same scene, next frame).
  const std::size_t expected = std::max<std::size_t>(occupied_voxels_hint_, 256);
  table_bits_ = std::bit_width(expected + expected / 2);  // load 1/3 to 2/3 for `expected`
  while ((std::size_t{1} << table_bits_) > table_capacity_) --table_bits_;
  slots_.assign(std::size_t{1} << table_bits_, kEmptySlot);
  // Voxel 0 is no voxel: its sums stay zero and are what a point continuing the previous
  // point's voxel reads (see accumulate).
  voxel_key_.assign(1, 0);
  voxel_sum_.assign(1, {0.0, 0.0, 0.0, 0.0});
  voxel_color_.assign(1, {0, 0, 0, 0});
  const bool color = in.has_color;
  // Points are processed in rows: an organised cloud's own rows (up to kMaxRow points), else
  // runs of kMaxRow points. A point's voxel is often that of the previous point or of the point
  // above it (same column, previous row), so each row's keys and voxel ids are kept for the
  // next one and tried before the hash table. Any remembered (key, voxel) pair is a true
  // mapping, so for an unorganised cloud "above" is merely a useless but harmless guess.
  const std::size_t width =
      in.is_organised() && std::size_t{in.width} * in.height == n_in && in.width <= kMaxRow
          ? in.width
          : std::min<std::size_t>(kMaxRow, n_in);
  row_key_.assign(2 * width, kFreeSlot);
  row_voxel_.resize(2 * width);
  std::uint64_t* cur_key = row_key_.data();
  std::uint64_t* above_key = cur_key + width;
  std::uint32_t* cur_voxel = row_voxel_.data();
  std::uint32_t* above_voxel = cur_voxel + width;
  // Key layout: voxel ids take the low bits of a slot, keys the rest, 3 axes of equal width
  // holding the voxel coordinates relative to the first finite point's (± half the range).
  // Ids 1..n_in: below 2^slot_id_bits_ - 1, so no slot is all ones (the empty mark).
  slot_id_bits_ = static_cast<int>(std::bit_width(n_in + 1));
  const int axis_bits = (64 - slot_id_bits_) / 3;  // >= 13 (n_in < 2^24)
  std::int32_t offset[3] = {0, 0, 0};  // added to a voxel coordinate: biased, in [0, 2^axis_bits)
  {
    std::size_t first = 0;
    while (first < n_in && !in.is_finite(first)) ++first;
    for (int a = 0; a < 3 && first < n_in; ++a) {
      const float f = (a == 0 ? in.x : a == 1 ? in.y : in.z)[first] * inv[a];
      if (!(std::abs(f) < kBaseLimit)) return false;
      offset[a] =
          (std::int32_t{1} << (axis_bits - 1)) - static_cast<std::int32_t>(floor_to_int64(f));
    }
  }
  const std::int64_t axis_range = std::int64_t{1} << axis_bits;
  const float* xs = in.x.data();
  const float* ys = in.y.data();
  const float* zs = in.z.data();
  const std::uint32_t* rgba = in.rgba.data();
  // Voxel coordinates of points [begin, begin + m) into keys[], branch-free (vectorisable):
  // non-finite points get kFreeSlot; returns false when a finite point is out of the packed
  // range (the whole cloud then goes to the sort path).
  auto compute_keys = [&](std::size_t begin, std::size_t m, std::uint64_t* keys) {
    int out_of_range = 0;
    std::size_t t = 0;
#ifdef __SSE2__
    const __m128 inv_x = _mm_set1_ps(inv[0]), inv_y = _mm_set1_ps(inv[1]),
                 inv_z = _mm_set1_ps(inv[2]);
    const __m128 zero = _mm_setzero_ps();
    const __m128i bias[3] = {_mm_set1_epi32(offset[0]), _mm_set1_epi32(offset[1]),
                             _mm_set1_epi32(offset[2])};
    const __m128i axis_shift[3] = {_mm_cvtsi32_si128(0), _mm_cvtsi32_si128(axis_bits),
                                   _mm_cvtsi32_si128(2 * axis_bits)};
    for (; t + 4 <= m; t += 4) {
      const __m128 px = _mm_loadu_ps(xs + begin + t), py = _mm_loadu_ps(ys + begin + t),
                   pz = _mm_loadu_ps(zs + begin + t);
      const __m128 finite = _mm_and_ps(_mm_and_ps(_mm_cmpeq_ps(_mm_sub_ps(px, px), zero),
                                                  _mm_cmpeq_ps(_mm_sub_ps(py, py), zero)),
                                       _mm_cmpeq_ps(_mm_sub_ps(pz, pz), zero));
      const __m128 f[3] = {_mm_mul_ps(px, inv_x), _mm_mul_ps(py, inv_y), _mm_mul_ps(pz, inv_z)};
      // Range check on the biased integer coordinates: in [0, 2^axis_bits) (beyond int32,
      // cvttps gives 0x80000000, far out of range for any bias below 2^25).
      __m128i coord[3], above_range = _mm_setzero_si128();
      for (int a = 0; a < 3; ++a) {
        const __m128i truncated = _mm_cvttps_epi32(f[a]);
        // floor: one less where truncation rounded up (the compare mask is -1 there).
        const __m128i floored = _mm_add_epi32(
            truncated, _mm_castps_si128(_mm_cmpgt_ps(_mm_cvtepi32_ps(truncated), f[a])));
        coord[a] = _mm_add_epi32(floored, bias[a]);
        above_range = _mm_or_si128(above_range, coord[a]);
      }
      above_range =
          _mm_and_si128(_mm_srl_epi32(above_range, axis_shift[1]), _mm_castps_si128(finite));
      out_of_range |=
          _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(above_range, _mm_setzero_si128()))) ^
          0xf;
      __m128i lo_keys = _mm_setzero_si128(), hi_keys = _mm_setzero_si128();
      for (int a = 0; a < 3; ++a) {
        lo_keys = _mm_or_si128(
            lo_keys,
            _mm_sll_epi64(_mm_unpacklo_epi32(coord[a], _mm_setzero_si128()), axis_shift[a]));
        hi_keys = _mm_or_si128(
            hi_keys,
            _mm_sll_epi64(_mm_unpackhi_epi32(coord[a], _mm_setzero_si128()), axis_shift[a]));
      }
      const __m128i not_finite = _mm_castps_si128(_mm_cmpeq_ps(finite, zero));
      lo_keys = _mm_or_si128(lo_keys, _mm_unpacklo_epi32(not_finite, not_finite));
      hi_keys = _mm_or_si128(hi_keys, _mm_unpackhi_epi32(not_finite, not_finite));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(keys + t), lo_keys);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(keys + t + 2), hi_keys);
    }
#endif
    for (; t < m; ++t) {
      const float px = xs[begin + t], py = ys[begin + t], pz = zs[begin + t];
      const bool finite = px - px == 0.0f && py - py == 0.0f && pz - pz == 0.0f;
      const float f[3] = {px * inv[0], py * inv[1], pz * inv[2]};
      bool in_range = true;
      std::uint64_t key = 0;
      for (int a = 0; a < 3; ++a) {
        const bool bounded = f[a] >= -2.0f * kBaseLimit && f[a] < 2.0f * kBaseLimit;
        const std::int64_t c = (bounded ? floor_to_int64(f[a]) : 0) + offset[a];
        in_range = in_range && bounded && c >= 0 && c < axis_range;
        key |= static_cast<std::uint64_t>(c) << (a * axis_bits);
      }
      out_of_range |= (finite && !in_range) ? 1 : 0;
      keys[t] = finite ? key : kFreeSlot;
    }
    return out_of_range == 0;
  };
#ifdef __SSE2__
  __m128d sum_xy = _mm_setzero_pd(), sum_zc = _mm_setzero_pd();  // the current voxel's
  __m128i sum_colour = _mm_setzero_si128();
#endif
  std::uint64_t last_key = kFreeSlot;
  std::uint32_t last_voxel = 0;
  // The voxel of each point: that of the previous point or of the point above (selected with
  // masks: a branch there mispredicts at every run change), else the table.
  auto accumulate = [&](auto with_color, std::size_t begin, std::size_t m) {
    double* const sums = reinterpret_cast<double*>(voxel_sum_.data());  // 4 per voxel
    std::uint32_t* const colour_sums = reinterpret_cast<std::uint32_t*>(voxel_color_.data());
    for (std::size_t t = 0; t < m; ++t) {
      const std::uint64_t key = cur_key[t];
      if (key == kFreeSlot) continue;  // not finite (they come in runs: predictable)
      const std::size_t i = begin + t;
      const std::uint64_t same_mask = std::uint64_t{0} - (key == last_key);
      std::uint32_t voxel =
          above_voxel[t] ^ ((above_voxel[t] ^ last_voxel) & static_cast<std::uint32_t>(same_mask));
      // One branch for "neither": written with && (or &), the compiler splits it in two, the
      // first of which mispredicts at every run change.
      const std::uint64_t lookup = std::min(key ^ last_key, key ^ above_key[t]);
      if (__builtin_expect(lookup != 0, 0)) voxel = insert_voxel(key, color);
      cur_voxel[t] = voxel;
      last_key = key;
      last_voxel = voxel;
      // The running sums of the current voxel stay in registers while consecutive points
      // share it (no store-to-load forwarding on the critical path) and are stored after
      // every point, so memory always holds each voxel's sums. For a repeated voxel the
      // load reads constant zeros instead of the sums just stored: new = (keep & running) +
      // (stored-or-zero + point), which is running + point or stored + point exactly (no sum
      // is ever -0), the same additions in the same order as the sort path.
#ifdef __SSE2__
      const std::size_t src_voxel = voxel & ~static_cast<std::uint32_t>(same_mask);  // or 0
      double* const dst = sums + 4 * std::size_t{voxel};
      const double* const src = sums + 4 * src_voxel;
      const __m128i keep_i = _mm_set1_epi64x(static_cast<std::int64_t>(same_mask));
      const __m128d keep = _mm_castsi128_pd(keep_i);
      const __m128 pxy = _mm_unpacklo_ps(_mm_load_ss(xs + i), _mm_load_ss(ys + i));
      const __m128 pz1 = _mm_unpacklo_ps(_mm_load_ss(zs + i), _mm_set_ss(1.0f));
      sum_xy =
          _mm_add_pd(_mm_and_pd(keep, sum_xy), _mm_add_pd(_mm_load_pd(src), _mm_cvtps_pd(pxy)));
      sum_zc =
          _mm_add_pd(_mm_and_pd(keep, sum_zc), _mm_add_pd(_mm_load_pd(src + 2), _mm_cvtps_pd(pz1)));
      _mm_store_pd(dst, sum_xy);
      _mm_store_pd(dst + 2, sum_zc);
      if constexpr (decltype(with_color)::value) {
        std::uint32_t* const cdst = colour_sums + 4 * std::size_t{voxel};
        const std::uint32_t* const csrc = colour_sums + 4 * src_voxel;
        const __m128i zero_i = _mm_setzero_si128();
        const __m128i c = _mm_unpacklo_epi16(
            _mm_unpacklo_epi8(_mm_cvtsi32_si128(static_cast<int>(rgba[i])), zero_i), zero_i);
        sum_colour = _mm_add_epi32(
            _mm_and_si128(keep_i, sum_colour),
            _mm_add_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(csrc)), c));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(cdst), sum_colour);
      }
#else
      VoxelSum& acc = voxel_sum_[voxel];
      acc.x += xs[i];
      acc.y += ys[i];
      acc.z += zs[i];
      acc.count += 1.0;
      if constexpr (decltype(with_color)::value) {
        const std::uint32_t c = rgba[i];
        std::uint32_t* cs = colour_sums + 4 * std::size_t{voxel};
        cs[0] += c & 0xffu;
        cs[1] += (c >> 8) & 0xffu;
        cs[2] += (c >> 16) & 0xffu;
        cs[3] += c >> 24;
      }
#endif
    }
  };
  for (std::size_t begin = 0; begin < n_in; begin += width) {
    const std::size_t m = std::min(width, n_in - begin);
    if (!compute_keys(begin, m, cur_key)) return false;
    if (color)
      accumulate(std::true_type{}, begin, m);
    else
      accumulate(std::false_type{}, begin, m);
    std::swap(cur_key, above_key);
    std::swap(cur_voxel, above_voxel);
  }
  const std::size_t voxels = voxel_key_.size() - 1;  // ids 1..voxels
  occupied_voxels_ = voxels;
  occupied_voxels_hint_ = voxels;
  if (voxels == 0) return true;

  // PCL's order is (z, y, x) lexicographic, which the packed key already is; re-key relative
  // to the occupied voxels' box to sort fewer digits.
  const std::uint64_t axis_mask = (std::uint64_t{1} << axis_bits) - 1;
  std::uint64_t lo[3] = {axis_mask, axis_mask, axis_mask}, hi[3] = {0, 0, 0};
  for (std::size_t v = 1; v <= voxels; ++v) {
    const std::uint64_t k = voxel_key_[v];
    for (int a = 0; a < 3; ++a) {
      const std::uint64_t c = (k >> (a * axis_bits)) & axis_mask;
      lo[a] = std::min(lo[a], c);
      hi[a] = std::max(hi[a], c);
    }
  }
  const std::uint64_t nx = hi[0] - lo[0] + 1, nxy = nx * (hi[1] - lo[1] + 1);
  const std::uint64_t max_key = nxy * (hi[2] - lo[2] + 1) - 1;  // < 2^63
  const int key_bits = max_key == 0 ? 1 : 64 - std::countl_zero(max_key);
  // One sequential pass over the voxels (insertion order) drops those below min_points and
  // turns the rest into their output record, so the sort moves only kept voxels and the output
  // pass gathers 16-byte records instead of the 32 + 16-byte sums.
  const std::uint32_t min_pts =
      static_cast<std::uint32_t>(std::max(1, config_.min_points_per_voxel));
  keys_.resize(voxels);
  index_.resize(voxels);
  keys_tmp_.resize(voxels);
  index_tmp_.resize(voxels);
  centroid_.resize(voxels);
  std::size_t kept = 0;
  for (std::size_t v = 1; v <= voxels; ++v) {
    const VoxelSum& acc = voxel_sum_[v];
    if (acc.count < min_pts) continue;
    const std::uint64_t k = voxel_key_[v];
    keys_[kept] = ((k & axis_mask) - lo[0]) + (((k >> axis_bits) & axis_mask) - lo[1]) * nx +
                  ((k >> (2 * axis_bits)) - lo[2]) * nxy;
    index_[kept] = static_cast<std::uint32_t>(kept);
    const double inv_count = 1.0 / acc.count;
    Centroid& c = centroid_[kept];
    c.x = static_cast<float>(acc.x * inv_count);
    c.y = static_cast<float>(acc.y * inv_count);
    c.z = static_cast<float>(acc.z * inv_count);
    std::uint32_t packed = 0;
    if (color) {
      const std::uint32_t* cs = voxel_color_[v].data();
      for (int ch = 0; ch < 4; ++ch)
        packed |= static_cast<std::uint32_t>(static_cast<double>(cs[ch]) * inv_count) << (8 * ch);
    }
    c.rgba = packed;
    ++kept;
  }
  radix_sort_pairs(keys_.data(), index_.data(), keys_tmp_.data(), index_tmp_.data(), kept, key_bits,
                   histogram_);
  out.resize(kept);
  float* const ox = out.x.data();
  float* const oy = out.y.data();
  float* const oz = out.z.data();
  for (std::size_t r = 0; r < kept; ++r) {
    const Centroid& c = centroid_[index_[r]];
    ox[r] = c.x;
    oy[r] = c.y;
    oz[r] = c.z;
  }
  if (out.has_color) {
    std::uint32_t* const orgba = out.rgba.data();
    for (std::size_t r = 0; r < kept; ++r) orgba[r] = centroid_[index_[r]].rgba;
  }
  return true;
}

Status VoxelGrid::run(const PointCloud& in, PointCloud& out) {
  if (!configured_) return Status(StatusCode::kFailedPrecondition, "voxel: run before configure");
  out.copy_layout_from(in);
  out.has_normals = false;
  out.clear();
  occupied_voxels_ = 0;
  const std::size_t n_in = in.size();
  if (n_in > std::numeric_limits<std::uint32_t>::max())
    return Status(StatusCode::kOutOfRange, "voxel: more than 2^32-1 input points");
  // The hash path reserves one voxel per point (only within the configured capacity) and sums
  // colour channels in uint32 (exact below 2^24 points: 255 · 2^24 < 2^32).
  if (!in.has_label && n_in < voxel_key_.capacity() && n_in < (std::size_t{1} << 24) &&
      run_hashed(in, out))
    return Status::ok();
  occupied_voxels_ = 0;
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
      double sx = 0, sy = 0, sz = 0;
      for (std::size_t t = i; t < j; ++t) {
        const std::uint32_t p = index_[t];
        sx += in.x[p];
        sy += in.y[p];
        sz += in.z[p];
      }
      const double inv_count = 1.0 / static_cast<double>(j - i);
      out.x[o] = static_cast<float>(sx * inv_count);
      out.y[o] = static_cast<float>(sy * inv_count);
      out.z[o] = static_cast<float>(sz * inv_count);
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
        std::uint32_t packed = 0;
        for (int ch = 0; ch < 4; ++ch)
          packed |= static_cast<std::uint32_t>(static_cast<double>(c[ch]) * inv_count) << (8 * ch);
        out.rgba[o] = packed;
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
