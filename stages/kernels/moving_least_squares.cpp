#include "alight/kernels/moving_least_squares.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {

Status MovingLeastSquares::configure(const MovingLeastSquaresConfig& config,
                                     std::size_t max_points) {
  if (!(config.search_radius_m > 0) || !std::isfinite(config.search_radius_m))
    return Status::make(StatusCode::kInvalidArgument,
                        "mls: search_radius_m = %g must be a positive finite number",
                        config.search_radius_m);
  if (config.polynomial_order < 0 || config.polynomial_order > 2)
    return Status::make(StatusCode::kOutOfRange, "mls: polynomial_order = %d must be 0..2",
                        config.polynomial_order);
  if (config.max_neighbors < 3)
    return Status::make(StatusCode::kInvalidArgument, "mls: max_neighbors = %d must be >= 3",
                        config.max_neighbors);
  config_ = config;
  grid_.reserve(max_points);
  scratch_.resize(static_cast<std::size_t>(config.max_neighbors) * 3);
  results_.reserve(max_points);
  configured_ = true;
  return Status::ok();
}

MovingLeastSquares::Result MovingLeastSquares::project(const PointCloud& in, std::size_t i,
                                                       double* rel, bool& truncated) const {
  Result res;
  truncated = false;
  const float qx = in.x[i], qy = in.y[i], qz = in.z[i];
  const float radius = static_cast<float>(config_.search_radius_m);
  const int cap = config_.max_neighbors;
  // Gather neighbours relative to q, in double (exact: float differences fit in double).
  int count = grid_.gather_offsets_within(qx, qy, qz, radius, cap, rel);
  if (count > cap) {
    truncated = true;
    count = cap;
  }
  if (count < 3) return res;

  Eigen::Vector3d s1 = Eigen::Vector3d::Zero();
  for (int t = 0; t < count; ++t) s1 += Eigen::Map<const Eigen::Vector3d>(rel + 3 * t);
  const Eigen::Vector3d centroid = s1 / count;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int t = 0; t < count; ++t) {
    const Eigen::Vector3d d = Eigen::Map<const Eigen::Vector3d>(rel + 3 * t) - centroid;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(cov);
  const Eigen::Vector3d normal = eig.eigenvectors().col(0);
  const Eigen::Vector3d q = Eigen::Vector3d(qx, qy, qz);
  if (!normal.allFinite()) {  // PCL keeps the input point unchanged
    res.valid = true;
    res.x = qx, res.y = qy, res.z = qz;
    res.nx = res.ny = res.nz = res.curvature = NAN;
    return res;
  }
  // Plane through the centroid; m = q projected on it (relative coordinates: q = 0).
  const double distance = -normal.dot(centroid);
  const Eigen::Vector3d mean_rel = -distance * normal;
  const double trace = cov.trace();
  double curvature = trace;
  if (curvature != 0) curvature = std::abs(eig.eigenvalues()(0) / curvature);

  Eigen::Vector3d point_rel = mean_rel;
  Eigen::Vector3d out_normal = normal;
  const int order = config_.polynomial_order;
  if (order > 1) {
    const int nr_coeff = (order + 1) * (order + 2) / 2;  // 6 for order 2
    if (count >= nr_coeff) {
      const Eigen::Vector3d v_axis = normal.unitOrthogonal();
      const Eigen::Vector3d u_axis = normal.cross(v_axis);
      const double inv_sq_radius = 1.0 / (config_.search_radius_m * config_.search_radius_m);
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
      for (int t = 0; t < count; ++t) {
        const Eigen::Vector3d d = Eigen::Map<const Eigen::Vector3d>(rel + 3 * t) - mean_rel;
        const double w = std::exp(-d.squaredNorm() * inv_sq_radius);
        const double u = d.dot(u_axis), v = d.dot(v_axis), f = d.dot(normal);
        // PCL's term order: j over (ui, vi) with vi fastest: 1, v, v², u, uv, u².
        const double p[6] = {1.0, v, v * v, u, u * v, u * u};
        // Lower triangle of A += w·p·pᵀ, unrolled (Eigen's rankUpdate is an out-of-line call).
        for (int r = 0; r < 6; ++r) {
          const double wp = w * p[r];
          for (int c = 0; c <= r; ++c) A(r, c) += wp * p[c];
          b[r] += wp * f;
        }
      }
      Eigen::LLT<Eigen::Matrix<double, 6, 6>, Eigen::Lower> llt(A);
      const Eigen::Matrix<double, 6, 1> c = llt.solve(b);
      if (std::isfinite(c[0])) {
        point_rel = mean_rel + c[0] * normal;
        out_normal = (normal - c[3] * u_axis - c[1] * v_axis).normalized();
      }
    }
  }
  const Eigen::Vector3d p = q + point_rel;
  res.valid = true;
  res.x = static_cast<float>(p.x());
  res.y = static_cast<float>(p.y());
  res.z = static_cast<float>(p.z());
  res.nx = static_cast<float>(out_normal.x());
  res.ny = static_cast<float>(out_normal.y());
  res.nz = static_cast<float>(out_normal.z());
  res.curvature = static_cast<float>(curvature);
  return res;
}

Status MovingLeastSquares::run(const PointCloud& in, PointCloud& out) {
  if (!configured_) return Status(StatusCode::kFailedPrecondition, "mls: run before configure");
  out.copy_layout_from(in);
  out.has_normals = config_.compute_normals;
  out.clear();
  truncated_ = 0;
  ALIGHT_RETURN_IF_ERROR(grid_.build(in, static_cast<float>(config_.search_radius_m)));
  const std::size_t n = in.size();
  if (grid_.size() == 0) return Status::ok();
  // Non-finite points stay invalid; the others are visited in cell order (cache locality).
  results_.assign(n, Result{});
  const std::vector<std::uint32_t>& order = grid_.cell_order();

  bool done = false;
#ifdef ALIGHT_HAVE_TBB
  if (config_.use_parallel && n >= 5000) {
    tbb::enumerable_thread_specific<std::vector<double>> scratch(
        [&] { return std::vector<double>(static_cast<std::size_t>(config_.max_neighbors) * 3); });
    tbb::enumerable_thread_specific<std::size_t> truncated(0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, order.size(), 512),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        double* s = scratch.local().data();
                        std::size_t& tr = truncated.local();
                        for (std::size_t j = r.begin(); j < r.end(); ++j) {
                          const std::uint32_t i = order[j];
                          bool t = false;
                          results_[i] = project(in, i, s, t);
                          tr += t ? 1 : 0;
                        }
                      });
    for (std::size_t t : truncated) truncated_ += t;
    done = true;
  }
#endif
  if (!done) {
    for (std::uint32_t i : order) {
      bool t = false;
      results_[i] = project(in, i, scratch_.data(), t);
      truncated_ += t ? 1 : 0;
    }
  }
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) kept += results_[i].valid ? 1 : 0;
  out.resize(kept);
  std::size_t o = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Result& r = results_[i];
    if (!r.valid) continue;
    out.x[o] = r.x;
    out.y[o] = r.y;
    out.z[o] = r.z;
    out.copy_attributes(in, i, o);
    if (out.has_normals) {
      out.normal_x[o] = r.nx;
      out.normal_y[o] = r.ny;
      out.normal_z[o] = r.nz;
      out.curvature[o] = r.curvature;
    }
    ++o;
  }
  return Status::ok();
}

}  // namespace alight::kernels
