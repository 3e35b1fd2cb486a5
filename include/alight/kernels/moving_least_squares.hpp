// MovingLeastSquares: smooths a cloud by projecting each point onto a local polynomial surface
// (PCL 1.13 pcl::MovingLeastSquares, upsampling NONE, projection SIMPLE).
//
// Datasheet
//   Input    PointCloud; NaN/inf points are skipped (PCL's KdTree finds no neighbours for them).
//   Output   one point per finite input point having ≥ 3 neighbours within search_radius_m
//            (itself included), in input order, attributes copied; optionally normal_x/y/z and
//            curvature (has_normals). Unorganised.
//   Method   per point q with neighbours N (d² < r², float as FLANN): n = eigenvector of the
//            smallest eigenvalue of N's covariance; m = q projected on the plane (n, centroid);
//            curvature = |λ_min / trace|. For polynomial_order ≥ 2 and |N| ≥ (order+1)(order+2)/2:
//            weighted least squares of the heights f = (p−m)·n over the Darboux frame
//            (u, v) = (n × n.unitOrthogonal(), n.unitOrthogonal()) with weights exp(−|p−m|²/r²)
//            (PCL uses search_radius², not sqr_gauss_param, here); the output is m + c₀·n,
//            normal n − c_u·u − c_v·v normalised. Otherwise the output is m with normal n.
//   Arithmetic  fast path: neighbour offsets p − q in float (SoA, four lanes: simd4.hpp),
//            centroid and centred covariance in float lanes summed in double, smallest
//            eigenpair by Newton on the characteristic cubic (double), weights by a float exp
//            polynomial (rel. error ~1e-7), the 15 + 6 distinct moments of the normal equations
//            in float lanes with u, v, f in units of r (O(1) values), 6×6 Cholesky in double.
//            Exact path (PCL's arithmetic: double offsets, centroid, covariance, Eigen's
//            closed-form eigen-solver and LLT) for the points where float rounding could
//            matter: the two smallest eigenvalues closer than 1e-2·trace, or a Cholesky pivot
//            ratio below 1e-2 (3e-5 and 5e-3 of the points of the two PCL reference clouds).
//            Measured against the exact path on both reference clouds: ≤ 2.4e-7 m.
//   Params   MovingLeastSquaresConfig below. Order 0 and 1 both mean "plane only": PCL fits a
//            polynomial only for order > 1, and order 1 would only tilt the plane PCA already fit.
//   Precision positions are computed relative to the query point (differences of nearby floats,
//            exact or within an ulp), so clouds far from the origin keep their precision (PCL
//            sums absolute coordinates).
//   Memory   configure(max_points) reserves the grid and a neighbour buffer; run() allocates
//            nothing within that (a neighbourhood above max_neighbors is truncated and counted in
//            truncated_neighborhoods()).
//   Threads  one object per thread; use_parallel (oneTBB) gives results identical to serial.
#pragma once

#include <cstdint>
#include <vector>

#include "alight/kernels/neighbor_grid.hpp"
#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

struct MovingLeastSquaresConfig {
  double search_radius_m = 0.03;  // neighbourhood radius and Gaussian width, metres, > 0
  int polynomial_order = 2;       // 0..2
  bool compute_normals = false;   // also output normal_* and curvature
  int max_neighbors = 4096;       // neighbourhood buffer per point (closest are not preferred)
  bool use_parallel = false;      // oneTBB path for large clouds
};

class MovingLeastSquares {
 public:
  Status configure(const MovingLeastSquaresConfig& config, std::size_t max_points);
  Status run(const PointCloud& in, PointCloud& out);

  std::size_t truncated_neighborhoods() const { return truncated_; }

  struct Result {
    bool valid = false;  // false: too few neighbours, point dropped
    bool exact = false;  // computed by the double-precision path
    float x = 0, y = 0, z = 0, nx = 0, ny = 0, nz = 0, curvature = 0;
  };
  // Points of the last run() that took the double-precision path (ill-conditioned).
  std::size_t exact_fallbacks() const { return exact_fallbacks_; }

  // Projects input point i (exposed for tests); `scratch` holds scratch_floats() floats,
  // `exact_scratch` 3·max_neighbors doubles.
  Result project(const PointCloud& in, std::size_t i, float* scratch, double* exact_scratch,
                 bool& truncated) const;
  // The double-precision path alone (PCL's arithmetic); `scratch` 3·max_neighbors doubles.
  Result project_exact(const PointCloud& in, std::size_t i, double* scratch, bool& truncated) const;
  std::size_t scratch_floats() const {
    return 3 * (static_cast<std::size_t>(config_.max_neighbors) + 4);
  }

 private:
  MovingLeastSquaresConfig config_;
  bool configured_ = false;
  NeighborGrid grid_;
  Result exact(const PointCloud& in, std::size_t i, double* scratch, bool& truncated) const;

  std::vector<float> scratch_;
  std::vector<double> exact_scratch_;
  std::size_t exact_fallbacks_ = 0;
  std::vector<Result> results_;
  std::size_t truncated_ = 0;
};

}  // namespace alight::kernels
