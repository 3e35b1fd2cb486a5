#include "alight/kernels/ransac_plane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#endif

namespace alight::kernels {
namespace {

constexpr double kPi = 3.14159265358979323846;

// splitmix64: tiny, seedable, identical on every platform.
std::uint64_t next_random(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Uniform in [0, n) by multiply-shift (bias below 2^-32 for n < 2^32).
std::uint32_t random_below(std::uint64_t& state, std::uint32_t n) {
  return static_cast<std::uint32_t>(((next_random(state) >> 32) * n) >> 32);
}

}  // namespace

double plane_slope_rad(const Eigen::Vector3d& normal, const Eigen::Vector3d& axis) {
  const double nn = normal.norm() * axis.norm();
  if (!(nn > 0)) return std::numeric_limits<double>::quiet_NaN();
  const double c = std::min(1.0, std::abs(normal.dot(axis)) / nn);
  return std::acos(c);
}

PlaneRoughness plane_roughness(const PointCloud& cloud, const Plane& plane,
                               const std::vector<std::uint32_t>* indices) {
  PlaneRoughness r;
  double sum_sq = 0, sum_abs = 0;
  auto add = [&](std::size_t i) {
    if (!cloud.is_finite(i)) return;
    const double dist = std::abs(plane.normal.x() * cloud.x[i] + plane.normal.y() * cloud.y[i] +
                                 plane.normal.z() * cloud.z[i] + plane.d);
    sum_sq += dist * dist;
    sum_abs += dist;
    r.max_m = std::max(r.max_m, dist);
    ++r.count;
  };
  if (indices) {
    for (std::uint32_t i : *indices) add(i);
  } else {
    for (std::size_t i = 0; i < cloud.size(); ++i) add(i);
  }
  if (r.count) {
    r.rms_m = std::sqrt(sum_sq / static_cast<double>(r.count));
    r.mean_abs_m = sum_abs / static_cast<double>(r.count);
  }
  return r;
}

Status RansacPlanes::configure(const RansacPlaneConfig& config, std::size_t max_points) {
  if (!(config.distance_threshold_m > 0) || !std::isfinite(config.distance_threshold_m))
    return Status::make(StatusCode::kInvalidArgument,
                        "planes: distance_threshold_m = %g must be positive",
                        config.distance_threshold_m);
  if (config.max_iterations < 1)
    return Status::make(StatusCode::kInvalidArgument, "planes: max_iterations = %d must be >= 1",
                        config.max_iterations);
  if (!(config.probability > 0 && config.probability < 1))
    return Status::make(StatusCode::kOutOfRange, "planes: probability = %g must be in (0, 1)",
                        config.probability);
  if (config.max_planes < 1)
    return Status::make(StatusCode::kInvalidArgument, "planes: max_planes = %d must be >= 1",
                        config.max_planes);
  if (config.use_axis && !(config.axis.norm() > 0))
    return Status(StatusCode::kInvalidArgument, "planes: axis must be non-zero");
  if (config.use_axis && !(config.axis_eps_deg >= 0 && config.axis_eps_deg <= 90))
    return Status::make(StatusCode::kOutOfRange, "planes: axis_eps_deg = %g must be in [0, 90]",
                        config.axis_eps_deg);
  config_ = config;
  config_.min_inliers = std::max(3, config.min_inliers);
  cx_.reserve(max_points);
  cy_.reserve(max_points);
  cz_.reserve(max_points);
  remaining_.reserve(max_points);
  inliers_.reserve(max_points);
  assignment_.reserve(max_points);
  planes_.reserve(static_cast<std::size_t>(config.max_planes));
  configured_ = true;
  return Status::ok();
}

std::size_t RansacPlanes::count_within(const Eigen::Vector4f& m) const {
  const float a = m[0], b = m[1], c = m[2], d = m[3];
  const float t = static_cast<float>(config_.distance_threshold_m);
  auto count = [&](std::size_t lo, std::size_t hi) {
    std::size_t n = 0;
    const float* x = cx_.data();
    const float* y = cy_.data();
    const float* z = cz_.data();
    for (std::size_t i = lo; i < hi; ++i) n += std::abs(a * x[i] + b * y[i] + c * z[i] + d) < t;
    return n;
  };
#ifdef ALIGHT_HAVE_TBB
  if (config_.use_parallel && cx_.size() >= 100000) {
    return tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, cx_.size(), 32768), std::size_t{0},
        [&](const tbb::blocked_range<std::size_t>& r, std::size_t acc) {
          return acc + count(r.begin(), r.end());
        },
        [](std::size_t l, std::size_t r) { return l + r; });
  }
#endif
  return count(0, cx_.size());
}

Status RansacPlanes::fit_one(Plane& plane) {
  const std::size_t n = cx_.size();
  const std::uint32_t n32 = static_cast<std::uint32_t>(n);
  const double cos_eps = std::cos(config_.axis_eps_deg * kPi / 180.0);
  const Eigen::Vector3f axis = config_.axis.normalized().cast<float>();
  const double log_probability = std::log(1.0 - config_.probability);
  double k = std::numeric_limits<double>::max();
  std::size_t best_count = 0;
  Eigen::Vector4f best = Eigen::Vector4f::Zero();
  int iterations = 0, skipped = 0;
  const int max_skip = config_.max_iterations * 10;
  while (iterations < k && iterations < config_.max_iterations && skipped < max_skip) {
    const std::uint32_t i0 = random_below(rng_state_, n32);
    std::uint32_t i1 = random_below(rng_state_, n32 - 1);
    i1 += i1 >= i0;
    std::uint32_t i2 = random_below(rng_state_, n32 - 2);
    const std::uint32_t lo = std::min(i0, i1), hi = std::max(i0, i1);
    i2 += i2 >= lo;
    i2 += i2 >= hi;
    const Eigen::Vector3f p0(cx_[i0], cy_[i0], cz_[i0]);
    const Eigen::Vector3f e1 = Eigen::Vector3f(cx_[i1], cy_[i1], cz_[i1]) - p0;
    const Eigen::Vector3f e2 = Eigen::Vector3f(cx_[i2], cy_[i2], cz_[i2]) - p0;
    Eigen::Vector3f normal = e1.cross(e2);
    const float len = normal.norm();
    // sin(angle between the edges) below 1e-6: collinear or coincident within float rounding.
    if (!(len > 1e-6f * e1.norm() * e2.norm()) || !std::isfinite(len)) {
      ++skipped;  // collinear or coincident sample
      continue;
    }
    normal /= len;
    if (config_.use_axis && std::abs(normal.dot(axis)) < cos_eps) {
      ++skipped;  // PCL's perpendicular-plane model rejects it the same way
      continue;
    }
    const Eigen::Vector4f model(normal.x(), normal.y(), normal.z(), -normal.dot(p0));
    const std::size_t count = count_within(model);
    if (count > best_count) {
      best_count = count;
      best = model;
      const double w = static_cast<double>(count) / static_cast<double>(n);
      double p_outliers = 1.0 - w * w * w;
      p_outliers = std::max(std::numeric_limits<double>::epsilon(), p_outliers);
      p_outliers = std::min(1.0 - std::numeric_limits<double>::epsilon(), p_outliers);
      k = log_probability / std::log(p_outliers);
    }
    ++iterations;
  }
  plane.iterations = iterations;
  plane.model_inlier_count = best_count;
  if (best_count < 3) return Status(StatusCode::kNotFound, "planes: no model found");

  // Refinement: PCA over the inliers of the best model, in double.
  const float t = static_cast<float>(config_.distance_threshold_m);
  auto inlier = [&](const Eigen::Vector4f& m, std::size_t i) {
    return std::abs(m[0] * cx_[i] + m[1] * cy_[i] + m[2] * cz_[i] + m[3]) < t;
  };
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!inlier(best, i)) continue;
    sum += Eigen::Vector3d(cx_[i], cy_[i], cz_[i]);
    ++m;
  }
  const Eigen::Vector3d centroid = sum / static_cast<double>(m);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!inlier(best, i)) continue;
    const Eigen::Vector3d d = Eigen::Vector3d(cx_[i], cy_[i], cz_[i]) - centroid;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  // Inliers on a line (or one point) lie in infinitely many planes: no plane to report.
  if (!(eig.eigenvalues()(1) > 1e-12 * eig.eigenvalues()(2)))
    return Status(StatusCode::kFailedPrecondition, "planes: inliers are collinear");
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  Eigen::Vector4f refined = best;
  if (normal.allFinite() && normal.norm() > 0.5) {
    if (normal.dot(best.head<3>().cast<double>()) < 0) normal = -normal;  // keep the sign
    refined =
        Eigen::Vector4f(static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                        static_cast<float>(normal.z()), static_cast<float>(-normal.dot(centroid)));
  }
  inliers_.clear();
  for (std::size_t i = 0; i < n; ++i)
    if (inlier(refined, i)) inliers_.push_back(static_cast<std::uint32_t>(i));
  plane.normal = refined.head<3>().cast<double>();
  plane.d = static_cast<double>(refined[3]);  // centred frame for now
  plane.inlier_count = inliers_.size();
  double sum_sq = 0;
  for (std::uint32_t i : inliers_) {
    const double dist = refined[0] * double(cx_[i]) + refined[1] * double(cy_[i]) +
                        refined[2] * double(cz_[i]) + refined[3];
    sum_sq += dist * dist;
  }
  plane.rms_distance_m = inliers_.empty() ? 0 : std::sqrt(sum_sq / double(inliers_.size()));
  return Status::ok();
}

Status RansacPlanes::run(const PointCloud& in) {
  if (!configured_) return Status(StatusCode::kFailedPrecondition, "planes: run before configure");
  planes_.clear();
  const std::size_t n_in = in.size();
  assignment_.assign(n_in, -1);
  // Centre on the bounding box of the finite points.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  std::size_t n = 0;
  for (std::size_t i = 0; i < n_in; ++i) {
    if (!in.is_finite(i)) continue;
    const Eigen::Vector3d p(in.x[i], in.y[i], in.z[i]);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    ++n;
  }
  if (n < 3) return Status::ok();
  centre_ = 0.5 * (lo + hi);
  cx_.clear();
  cy_.clear();
  cz_.clear();
  remaining_.clear();
  for (std::size_t i = 0; i < n_in; ++i) {
    if (!in.is_finite(i)) continue;
    cx_.push_back(static_cast<float>(in.x[i] - centre_.x()));
    cy_.push_back(static_cast<float>(in.y[i] - centre_.y()));
    cz_.push_back(static_cast<float>(in.z[i] - centre_.z()));
    remaining_.push_back(static_cast<std::uint32_t>(i));
  }
  rng_state_ = config_.seed;
  const Eigen::Vector3d axis = config_.use_axis ? config_.axis : Eigen::Vector3d::UnitZ();
  for (int p = 0; p < config_.max_planes; ++p) {
    if (cx_.size() < static_cast<std::size_t>(config_.min_inliers)) break;
    Plane plane;
    if (!fit_one(plane).is_ok()) break;
    if (plane.inlier_count < static_cast<std::size_t>(config_.min_inliers)) break;
    // Back to the cloud's stored frame: n·(p − c) + d = n·p + (d − n·c).
    plane.d -= plane.normal.dot(centre_);
    plane.slope_rad = plane_slope_rad(plane.normal, axis);
    planes_.push_back(plane);
    // Mark and remove the inliers (inliers_ is sorted).
    std::size_t w = 0, next = 0;
    for (std::size_t i = 0; i < cx_.size(); ++i) {
      if (next < inliers_.size() && inliers_[next] == i) {
        assignment_[remaining_[i]] = p;
        ++next;
        continue;
      }
      cx_[w] = cx_[i];
      cy_[w] = cy_[i];
      cz_[w] = cz_[i];
      remaining_[w] = remaining_[i];
      ++w;
    }
    cx_.resize(w);
    cy_.resize(w);
    cz_.resize(w);
    remaining_.resize(w);
  }
  return Status::ok();
}

void RansacPlanes::extract_inliers(const PointCloud& in, int p, PointCloud& out) const {
  out.copy_layout_from(in);
  out.has_normals = in.has_normals;
  std::size_t count = 0;
  for (std::size_t i = 0; i < assignment_.size() && i < in.size(); ++i)
    count += assignment_[i] == p;
  out.resize(count);
  std::size_t o = 0;
  for (std::size_t i = 0; i < assignment_.size() && i < in.size(); ++i) {
    if (assignment_[i] != p) continue;
    out.x[o] = in.x[i];
    out.y[o] = in.y[i];
    out.z[o] = in.z[i];
    out.copy_attributes(in, i, o);
    if (out.has_normals) {
      out.normal_x[o] = in.normal_x[i];
      out.normal_y[o] = in.normal_y[i];
      out.normal_z[o] = in.normal_z[i];
      out.curvature[o] = in.curvature[i];
    }
    ++o;
  }
}

}  // namespace alight::kernels
