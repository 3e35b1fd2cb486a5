// NeighborGrid: a uniform-grid spatial index for exact radius and k-nearest-neighbour search.
//
// Datasheet
//   Build    the finite points of a PointCloud are counting-sorted into a dense grid of cubic
//            cells over their bounding box; positions are copied cell-contiguous (x, y, z float
//            arrays, padded by 4) next to their original indices, so a search streams through
//            memory and tests four candidates per step (simd4.hpp; same float arithmetic).
//   Search   radius search visits every point with squared distance < r² (strict, as FLANN);
//            kNN expands shells of cells until the k-th distance is proven (exact, not
//            approximate); the distances-only kNN scans the box of a hinted radius (the previous
//            query's k-th distance) and keeps only candidates inside it, widening on a miss.
//            Squared distances are float sums ((dx²+dy²)+dz²), the same arithmetic as FLANN's L2,
//            so results tie-break and threshold like PCL's KdTree.
//   Params   cell size in metres at build(); the number of cells is capped at
//            max(16·points, 2^18) by enlarging the cell, which keeps memory O(points) for any
//            extent (searches stay exact, just slower for tiny radii in huge boxes).
//   Memory   reserve(max_points) reserves ~20 bytes/point + 64 bytes/point of cells (address
//            space; only the cells of the current bounding box are touched);
//            build()/search never allocate within that.
//   Threads  build() is single-threaded; searches are const and may run concurrently.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

class NeighborGrid {
 public:
  void reserve(std::size_t max_points);

  // Indexes the finite points of `cloud` with cells of `cell_size_m` (enlarged to respect the
  // cell cap). Fails on an invalid cell size; an all-NaN cloud gives an empty index.
  Status build(const PointCloud& cloud, float cell_size_m);

  // Picks a cell size for kNN with k neighbours: about k/2 points per occupied cell (assumes a
  // locally 2D, surface-like distribution, which stereo and depth clouds are), then builds.
  Status build_for_knn(const PointCloud& cloud, int k);

  std::size_t size() const { return sorted_index_.size(); }
  // Original indices of the indexed points in cell order: visiting queries in this order keeps
  // neighbouring cells in cache (2-3x faster than input order on stereo clouds).
  const std::vector<std::uint32_t>& cell_order() const { return sorted_index_; }
  float cell_size_m() const { return cell_; }

  // Calls visit(original_index, squared_distance) for every indexed point with d² < radius².
  template <typename Visit>
  void for_each_within(float qx, float qy, float qz, float radius_m, Visit&& visit) const;

  // Writes p - q (float, as three arrays of cap + 1 entries) for the first `cap` indexed points
  // with d² < radius², in for_each_within's order. Returns how many points are within the
  // radius (more than cap means truncated). Branch-free in the distance test and reads only the
  // cell-ordered copy, so it is much faster than for_each_within.
  int gather_offsets_within(float qx, float qy, float qz, float radius_m, int cap, float* dx,
                            float* dy, float* dz) const;
  // Same, p - q exact in double, x y z interleaved (3·cap doubles).
  int gather_offsets_within(float qx, float qy, float qz, float radius_m, int cap,
                            double* offsets) const;

  // The k nearest indexed points of q (q itself included when indexed), sorted by increasing
  // squared distance (ties by original index). Returns how many were found (< k only when the
  // index holds fewer than k points). Outputs must hold k entries.
  int nearest_k(float qx, float qy, float qz, int k, std::uint32_t* out_index,
                float* out_sq_dist) const;

  // The k smallest squared distances from q to indexed points, ascending, without indices
  // (what outlier removal needs; faster: candidates are selected with nth_element). `scratch`
  // must hold size() + 4 floats. Returns how many were found.
  int nearest_k_sq_dist(float qx, float qy, float qz, int k, float* out_sq_dist,
                        float* scratch) const;
  // Same, seeded with `radius_hint` (metres, <= 0: none), the expected k-th distance: the
  // search scans the box q ± hint first and widens only when that cannot prove the answer.
  // On return the hint is set from this query's k-th distance, so a caller visiting queries in
  // cell_order() passes it on from one query to the next. Results do not depend on the hint.
  // With KnnOrder::kAny the k distances come in no particular order (skips the sort).
  enum class KnnOrder { kAscending, kAny };
  int nearest_k_sq_dist(float qx, float qy, float qz, int k, float* out_sq_dist, float* scratch,
                        float& radius_hint, KnnOrder order = KnnOrder::kAscending) const;

 private:
  int cell_coord(float v, int axis) const {
    const float c = std::floor((v - origin_[axis]) * inv_cell_);
    if (!(c >= 0.0f)) return 0;
    return c >= static_cast<float>(dims_[axis]) ? dims_[axis] - 1 : static_cast<int>(c);
  }
  // Scans cells x0..x1 of row (y, z), updating the sorted top-k lists.
  void scan_row_knn(int x0, int x1, int y, int z, float qx, float qy, float qz, int k,
                    std::uint32_t* idx, float* d2, int& found) const;

  float cell_ = 0, inv_cell_ = 0;
  float origin_[3] = {0, 0, 0};
  int dims_[3] = {0, 0, 0};
  std::vector<std::uint32_t> cell_start_;  // dims product + 1
  std::vector<std::uint32_t> point_cell_;  // scratch: cell of each input point (or ~0u)
  static constexpr int kMaxDropped = 12;   // kNN: beyond k + this, select with nth_element
  static constexpr std::size_t kPad = 4;   // zero points after the last (4-lane loads)
  std::vector<float> px_, py_, pz_;        // positions in cell order (SoA for 4-lane scans)
  std::vector<std::uint32_t> sorted_index_;
};

template <typename Visit>
void NeighborGrid::for_each_within(float qx, float qy, float qz, float radius_m,
                                   Visit&& visit) const {
  if (sorted_index_.empty()) return;
  const float r2 = radius_m * radius_m;
  const int x0 = cell_coord(qx - radius_m, 0), x1 = cell_coord(qx + radius_m, 0);
  const int y0 = cell_coord(qy - radius_m, 1), y1 = cell_coord(qy + radius_m, 1);
  const int z0 = cell_coord(qz - radius_m, 2), z1 = cell_coord(qz + radius_m, 2);
  for (int z = z0; z <= z1; ++z) {
    for (int y = y0; y <= y1; ++y) {
      const std::size_t row = (static_cast<std::size_t>(z) * dims_[1] + y) * dims_[0];
      const std::uint32_t b = cell_start_[row + x0], e = cell_start_[row + x1 + 1];
      for (std::uint32_t i = b; i < e; ++i) {
        const float dx = qx - px_[i], dy = qy - py_[i], dz = qz - pz_[i];
        const float d2 = dx * dx + dy * dy + dz * dz;
        if (d2 < r2) visit(sorted_index_[i], d2);
      }
    }
  }
}

}  // namespace alight::kernels
