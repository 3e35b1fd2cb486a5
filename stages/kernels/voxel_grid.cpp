#include "alight/kernels/voxel_grid.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {
namespace {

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
  configured_ = true;
  return Status::ok();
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
