// VoxelGrid: voxel-grid centroid downsampling (PCL 1.13 pcl::VoxelGrid semantics).
//
// Datasheet
//   Input    PointCloud (organised or not; NaN/inf points are skipped).
//   Output   one point per occupied voxel holding ≥ min_points_per_voxel points: the centroid of
//            its points (summed in double), the per-channel mean colour (truncated, as PCL's
//            CentroidPoint does) and the most frequent label (smallest label on a tie). Points
//            come out in PCL's order: voxel index i + j·nx + k·nx·ny over the bounding box,
//            x fastest. The output is unorganised; normals are not carried.
//   Method   voxel coordinates floor(p · (1/leaf)) in float exactly as PCL computes them, so
//            boundary points land in the same voxel as in PCL. Fast path (no labels, < 2^24 points,
//            every voxel coordinate within ±2^20): one pass over the input packs (z, y, x) voxel
//            coordinates into a 63-bit key and accumulates each point into its voxel through an
//            open-addressing hash table (slots hold voxel ids, linear probing, grown ×2 at 3/4
//            load; a point in the voxel of the previous point, or of the point above it in an
//            organised cloud, skips the lookup; a run of points in one voxel is summed in
//            registers, the select branch-free), in input order; then only the occupied voxels are
//            radix-sorted into PCL's order. Otherwise (labels, huge extents): 64-bit voxel keys
//            over the bounding box, LSD radix sort of all points (stable). Both paths sum every
//            voxel's points in input order, so their outputs are bit-identical.
//   Params   VoxelGridConfig below.
//   Deviation from PCL: PCL computes the voxel index in int32 and, when the grid holds more
//            than INT32_MAX voxels, warns and returns its input unchanged. Here keys are 64-bit
//            (up to ~2^63 voxels over the bounding box), and a cloud beyond that, or with
//            coordinates whose voxel index would not fit in int64, gets a kOutOfRange status and
//            an empty output — never a silent pass-through. PCL's min_points_per_voxel default is
//            0, which behaves like 1.
//   Memory   configure(max_points) reserves keys, indices, scratch and the hash table (~100
//            bytes/point of address space); the fast path touches only ~90 bytes per occupied
//            voxel, hash table (6 to 12 bytes per voxel) and sort buffers included, the sort path
//            ~24 bytes/point. run() allocates only if the input exceeds max_points or `out` is
//            below capacity.
//   Threads  one object per thread. With use_parallel (oneTBB builds) the sort path's key pass
//            runs in parallel (the hash path is serial and faster); results are identical.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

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
  std::uint32_t insert_voxel(std::uint64_t packed_key, bool color);
  void grow_table();

  struct alignas(16) VoxelSum {  // two SSE2 registers: (x, y) and (z, count)
    double x, y, z;
    double count;  // exact below 2^53
  };
  struct Centroid {  // a kept voxel's output point, in insertion order before the sort
    float x, y, z;
    std::uint32_t rgba;
  };
  VoxelGridConfig config_;
  bool configured_ = false;
  std::size_t table_capacity_ = 0;  // hash slots reserved (power of two)
  int table_bits_ = 0;
  int slot_id_bits_ = 1;                  // low bits of a slot holding the voxel id
  std::vector<std::uint64_t> slots_;      // hash slots: key << slot_id_bits_ | voxel id, ~0 free
  std::vector<std::uint64_t> voxel_key_;  // packed key per voxel id (insertion order)
  std::vector<VoxelSum> voxel_sum_;
  std::vector<Centroid> centroid_;
  std::vector<std::uint64_t> row_key_;    // organised input: previous row's voxel keys
  std::vector<std::uint32_t> row_voxel_;  // and ids, per column
  std::vector<std::array<std::uint32_t, 4>> voxel_color_;  // channel sums per voxel (has_color)
  std::size_t occupied_voxels_ = 0;
  std::size_t occupied_voxels_hint_ = 0;  // previous run's, sizes the hash table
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
