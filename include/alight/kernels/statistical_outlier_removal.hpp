// StatisticalOutlierRemoval: drops points whose mean distance to their k nearest neighbours is
// unusually large (PCL 1.13 pcl::StatisticalOutlierRemoval semantics).
//
// Datasheet
//   Input    PointCloud; NaN/inf points are neither searched nor kept (see deviation below).
//   Output   the kept points in input order, with their attributes; unorganised.
//   Method   for every finite point p: the k+1 nearest finite points including p itself (exact,
//            NeighborGrid), d̄(p) = mean of the square roots of the k squared distances after the
//            first (PCL's "k = 0 is the query point"; with duplicates the first is any point at
//            distance 0), summed in double in the search's order (PCL sums in ascending order;
//            the sums differ by ~1e-16 relative, far below the float d̄ is stored as, so the kept
//            set is PCL's) and stored as float. μ = Σd̄/n, σ² sample variance
//            (n−1) from Σd̄ and Σd̄² with PCL's float squares; a point is removed iff d̄ > μ + mul·σ
//            (strict), so ties at the threshold are kept.
//   Params   StatisticalOutlierRemovalConfig below.
//   Deviations from PCL: PCL gives NaN points a mean distance of 0 and copies them to the output;
//            here they are dropped (the chain wants finite points only). PCL reads past its
//            neighbour array when the cloud holds ≤ k points; here that is a kFailedPrecondition
//            status with an empty output.
//   Memory   configure(max_points) reserves the grid and a float per point; run() allocates
//            nothing within that.
//   Threads  one object per thread; use_parallel (oneTBB) computes d̄ in parallel with results
//            bit-identical to the serial path (each d̄ is computed independently, sums serially).
#pragma once

#include <cstdint>
#include <vector>

#include "alight/kernels/neighbor_grid.hpp"
#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

struct StatisticalOutlierRemovalConfig {
  int mean_k = 50;            // neighbours averaged per point (PCL's MeanK), >= 1
  double stddev_mul = 1.0;    // threshold = mean + stddev_mul · stddev
  bool use_parallel = false;  // oneTBB path for large clouds
};

class StatisticalOutlierRemoval {
 public:
  Status configure(const StatisticalOutlierRemovalConfig& config, std::size_t max_points);
  Status run(const PointCloud& in, PointCloud& out);

  // Figures of the last run.
  double mean_distance_m() const { return mean_; }
  double stddev_distance_m() const { return stddev_; }
  double threshold_m() const { return threshold_; }
  // Per input point mean neighbour distance of the last run (0 for non-finite points).
  const std::vector<float>& mean_distances() const { return distances_; }

 private:
  StatisticalOutlierRemovalConfig config_;
  bool configured_ = false;
  NeighborGrid grid_;
  std::vector<float> distances_;
  std::vector<float> scratch_;  // kNN candidates, one float per indexed point
  std::vector<float> knn_sq_dist_;
  double mean_ = 0, stddev_ = 0, threshold_ = 0;
};

}  // namespace alight::kernels
