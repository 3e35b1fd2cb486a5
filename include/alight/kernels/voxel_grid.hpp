// VoxelGrid: voxel-grid centroid downsampling (PCL 1.13 pcl::VoxelGrid semantics).
//
// Datasheet
//   Input    PointCloud (organised or not; NaN/inf points are skipped).
//   Output   one point per occupied voxel holding >= min_points_per_voxel points: the centroid of
//            its points, the per-channel mean colour (truncated, as PCL's CentroidPoint does) and
//            the most frequent label (smallest label on a tie). Points come out in PCL's order:
//            voxel index i + j·nx + k·nx·ny over the bounding box, x fastest. The output is
//            unorganised; normals are not carried.
//   Centroid exact fixed-point sums, independent of the order of the points: each coordinate
//            is summed as its offset in its voxel in steps of 2^-29 voxel (round(v·2^29/leaf)
//            in double, minus the voxel coordinate · 2^29; 9e-12 m at 5 mm), in int64, and
//            the mean is formed in double: within 2^-30 leaf of the exact mean, so at most
//            about a float ulp from a double-sum centroid (PCL sums in float). Clouds with
//            voxel coordinates beyond ±2^20 (sort path only) are summed in double in input
//            order instead.
//   Method   voxel coordinates floor(p · (1/leaf)) in float exactly as PCL computes them, so
//            boundary points land in the same voxel as in PCL. Hash path (no labels, < 2^24
//            points, every voxel coordinate within ±2^20): rows of points (an organised
//            cloud's rows) get their keys (z, y, x packed in 63 bits), fixed-point offsets
//            (x, y, z, 1 in int64), finite bits and "same key as the point to the left / above"
//            bits in one vector pass (AVX2 when the CPU has it, else SSE2; identical results;
//            eight non-finite points in a row are skipped). The point loop visits the finite
//            bits without a branch per point: a point's record is that of the point to its
//            left, else that of the point above (same column, previous row), else a new one
//            (bt/cmov selects); a run's sums stay in a register and are stored to its record.
//            No lookup of older voxels: a voxel met again gets another record (40,545 records
//            for 32,921 voxels on the table scene); after an LSD radix sort of the records
//            into PCL's order (keys relative to the records' box, as bit fields) the records
//            of one voxel are adjacent and merged, exactly, in one branch-free pass that
//            writes the output. Otherwise (labels, huge extents): 64-bit voxel keys over the
//            bounding box, LSD radix sort of all points (stable). Both paths give the same
//            output bit for bit.
//   Params   VoxelGridConfig below.
//   Deviation from PCL: PCL computes the voxel index in int32 and, when the grid holds more
//            than INT32_MAX voxels, warns and returns its input unchanged. Here keys are 64-bit
//            (up to ~2^63 voxels over the bounding box), and a cloud beyond that, or with
//            coordinates whose voxel index would not fit in int64, gets a kOutOfRange status and
//            an empty output — never a silent pass-through. PCL's min_points_per_voxel default is
//            0, which behaves like 1.
//   Memory   configure(max_points) reserves keys, indices, scratch and records (~110 bytes/point
//            of address space); the hash path touches 40 bytes per record (key, sums; 56 with
//            colour) plus 12 bytes per record of sort buffers and the row blocks (~44 bytes per
//            column of the widest row), the sort path ~24 bytes/point. run() allocates only if the
//            input exceeds max_points or `out` is below capacity.
//   Threads  one object per thread. With use_parallel (oneTBB builds) the sort path's key pass
//            runs in parallel (the hash path is serial and faster); results are identical.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

namespace voxel_detail {       // the hash path's working data (used by its row loop)
struct alignas(32) VoxelSum {  // fixed-point offset sums (2^-29 voxel) and point count of a record
  std::int64_t x, y, z;
  std::uint64_t count;
};
struct alignas(16) ColourSum {  // per-channel colour sums of a record
  std::uint32_t channel[4];
};
constexpr std::size_t kMaxRowPoints = 2048;  // points per row block
struct RowBlock {  // one row: per column its key, record and fixed-point offsets (x, y, z, 1)
  std::uint64_t key[kMaxRowPoints];
  std::uint32_t voxel[kMaxRowPoints];
  alignas(32) std::int64_t offset[kMaxRowPoints][4];     // the 1 counts the point
  std::uint64_t finite_bits[kMaxRowPoints / 64];         // bit t: point t is finite
  std::uint64_t same_as_left_bits[kMaxRowPoints / 64];   // bit t: key t == key t-1 (where both
  std::uint64_t same_as_above_bits[kMaxRowPoints / 64];  // are finite) / == previous row's key t
};
// Tests only: false makes the hash path take its SSE2 code even where the CPU has AVX2 (both
// must give the same output bit for bit). Process-wide; default true.
void allow_avx2(bool allowed);
}  // namespace voxel_detail

struct VoxelGridConfig {
  Eigen::Vector3f leaf_size_m{0.1f, 0.1f, 0.1f};  // voxel edge per axis, metres, > 0
  int min_points_per_voxel = 1;                   // voxels with fewer points are dropped
  bool use_parallel = false;                      // oneTBB path for large clouds
};

class VoxelGrid {
 public:
  Status configure(const VoxelGridConfig& config, std::size_t max_points);
  Status run(const PointCloud& in, PointCloud& out);

  const VoxelGridConfig& config() const { return config_; }
  std::size_t occupied_voxels() const { return occupied_voxels_; }  // before min_points

 private:
  // The hash path; returns false (output untouched) when a voxel coordinate is out of its
  // packed range, so the caller falls back to the sort path.
  bool run_hashed(const PointCloud& in, PointCloud& out);
  Status run_sorted(const PointCloud& in, PointCloud& out);

  using VoxelSum = voxel_detail::VoxelSum;
  using RowBlock = voxel_detail::RowBlock;
  static constexpr std::size_t kMaxRowPoints = voxel_detail::kMaxRowPoints;
  VoxelGridConfig config_;
  bool configured_ = false;
  using ColourSum = voxel_detail::ColourSum;
  // Hash path records (creation order; one per finite point at most, written past the last
  // one speculatively, so plain arrays of record_capacity_, uninitialised): packed key, sums,
  // colour sums (has_color).
  std::size_t record_capacity_ = 0;
  std::unique_ptr<std::uint64_t[]> record_key_;
  std::unique_ptr<VoxelSum[]> record_sum_;
  std::unique_ptr<ColourSum[]> record_colour_;
  // The current and the previous row, uninitialised: only the columns a cloud has are touched.
  std::unique_ptr<RowBlock[]> row_blocks_;
  std::size_t occupied_voxels_ = 0;
  std::vector<std::uint64_t> keys_, keys_tmp_;
  std::vector<std::uint32_t> index_, index_tmp_;
  std::vector<std::uint32_t> labels_scratch_;
  std::vector<std::uint32_t> histogram_;
};

// Sorts (key, value) pairs by key, stable, with `key_bits` significant bits; tmp arrays must
// be at least as large as the data. Exposed for the neighbour grid and tests.
void radix_sort_pairs(std::uint64_t* keys, std::uint32_t* values, std::uint64_t* keys_tmp,
                      std::uint32_t* values_tmp, std::size_t n, int key_bits,
                      std::vector<std::uint32_t>& histogram);

}  // namespace alight::kernels
