// RansacPlanes: repeated RANSAC plane extraction with PCA refinement (PCL 1.13
// pcl::SACSegmentation with SACMODEL_PLANE / SACMODEL_PERPENDICULAR_PLANE and SAC_RANSAC).
//
// Datasheet
//   Input    PointCloud; NaN/inf points never vote and are never inliers.
//   Output   up to max_planes Plane records (unit normal n, offset d with n·p + d = 0 in the
//            cloud's stored frame, i.e. relative to origin_m), the plane index of every input
//            point (-1: none) and per-plane inlier counts, slope and RMS roughness.
//   Method   per plane: draw 3 distinct remaining points (seedable xoshiro-style RNG: identical
//            seeds reproduce identical results on every platform); reject collinear samples (and,
//            with an axis, normals more than axis_eps_deg from ±axis); count inliers
//            |n·p + d| < distance_threshold_m (strict, as PCL) over ALL remaining points; keep the
//            best; adaptive stop k = log(1−p)/log(1−wⁿ) with n = 3, at most max_iterations
//            (PCL's loop may run one more). Then PCA of the best model's inliers (double,
//            centred), and inliers reselected with the refined plane, as SACSegmentation does
//            with optimize_coefficients. Extraction stops when a plane has fewer than
//            min_inliers inliers or no model is found.
//   Deviation from PCL: the random sequence differs (PCL uses boost's mt19937 and
//            uniform_int), so individual models differ while the accepted planes agree to the
//            tolerance of RANSAC. Point coordinates are centred on the cloud's bounding-box
//            centre before any float arithmetic, so clouds far from the origin stay precise.
//   Memory   configure(max_points) reserves the index lists; run() allocates nothing within that.
//   Threads  one object per thread; use_parallel (oneTBB) parallelises inlier counting only;
//            integer counts make the result identical to the serial path.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

struct RansacPlaneConfig {
  double distance_threshold_m = 0.05;   // inlier if point-to-plane distance < this
  int max_iterations = 1000;            // RANSAC hypotheses per plane
  double probability = 0.99;            // adaptive stop: chance of one outlier-free sample
  int max_planes = 1;                   // planes extracted one after the other
  int min_inliers = 3;                  // a plane with fewer inliers ends the extraction
  std::uint64_t seed = 12345;           // RNG seed; equal seeds give equal results
  bool use_axis = false;                // accept only planes whose normal is near ±axis
  Eigen::Vector3d axis{0.0, 0.0, 1.0};  // e.g. world z (gravity) for landing surfaces
  double axis_eps_deg = 15.0;           // max angle between normal and ±axis (paper: 15°)
  bool use_parallel = false;            // oneTBB inlier counting for large clouds
};

struct Plane {
  Eigen::Vector3d normal{0, 0, 1};     // unit
  double d = 0;                        // n·p + d = 0, p in the cloud's stored frame
  std::size_t inlier_count = 0;        // after refinement
  std::size_t model_inlier_count = 0;  // of the best 3-point hypothesis, before refinement
  int iterations = 0;                  // hypotheses drawn for this plane
  double rms_distance_m = 0;           // roughness: RMS point-to-plane distance of the inliers
  double slope_rad = 0;                // angle between the normal and the config axis (or z)
};

class RansacPlanes {
 public:
  Status configure(const RansacPlaneConfig& config, std::size_t max_points);
  // Extracts planes from `in`. An input with fewer than 3 finite points, or without any
  // non-collinear triple, returns ok with no planes.
  Status run(const PointCloud& in);

  const std::vector<Plane>& planes() const { return planes_; }
  // Plane index per input point of the last run, -1 for none.
  const std::vector<std::int32_t>& assignment() const { return assignment_; }
  // Copies the inliers of plane `p` from `in` (which must be the last run's input) into `out`.
  void extract_inliers(const PointCloud& in, int p, PointCloud& out) const;

 private:
  std::size_t count_within(const Eigen::Vector4f& plane) const;
  Status fit_one(Plane& plane);

  RansacPlaneConfig config_;
  bool configured_ = false;
  std::vector<float> cx_, cy_, cz_;       // remaining points, centred
  std::vector<std::uint32_t> remaining_;  // their input indices
  std::vector<std::uint32_t> inliers_;    // scratch
  std::vector<Plane> planes_;
  std::vector<std::int32_t> assignment_;
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();
  std::uint64_t rng_state_ = 0;
};

// Angle between a plane normal and an axis (both any length), in [0, π/2]: the slope of the
// plane against the horizontal when axis is world z.
double plane_slope_rad(const Eigen::Vector3d& normal, const Eigen::Vector3d& axis = {0, 0, 1});

struct PlaneRoughness {
  double rms_m = 0, max_m = 0, mean_abs_m = 0;
  std::size_t count = 0;
};
// Point-to-plane distances of the finite points of `cloud` (all of them, or those listed).
PlaneRoughness plane_roughness(const PointCloud& cloud, const Plane& plane,
                               const std::vector<std::uint32_t>* indices = nullptr);

}  // namespace alight::kernels
