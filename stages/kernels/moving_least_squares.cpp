#include "alight/kernels/moving_least_squares.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {
namespace {

// Conditioning limits of the float path (see project()); 2e-3 of the points of the
// reference clouds fall back.
constexpr double kMinEigenGap = 1e-2;
constexpr double kMinPivotRatioSq = 1e-4;

// The output of one projected point, in the cloud's stored precision.
MovingLeastSquares::Result projected(const Eigen::Vector3d& p, const Eigen::Vector3d& normal,
                                     double curvature) {
  MovingLeastSquares::Result res;
  res.valid = true;
  res.x = static_cast<float>(p.x());
  res.y = static_cast<float>(p.y());
  res.z = static_cast<float>(p.z());
  res.nx = static_cast<float>(normal.x());
  res.ny = static_cast<float>(normal.y());
  res.nz = static_cast<float>(normal.z());
  res.curvature = static_cast<float>(curvature);
  return res;
}

}  // namespace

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
  scratch_.resize(scratch_floats());
  exact_scratch_.resize(static_cast<std::size_t>(config.max_neighbors) * 3);
  results_.reserve(max_points);
  configured_ = true;
  return Status::ok();
}

namespace {

// Four floats in one SIMD register (GCC/Clang vector extension: SSE on x86-64, NEON on
// AArch64, plain scalar code elsewhere).
using Float4 = float __attribute__((vector_size(16)));
using Int4 = std::int32_t __attribute__((vector_size(16)));

inline Float4 splat(float v) {
  return Float4{v, v, v, v};
}
inline Float4 load4(const float* p) {
  Float4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline double sum4(Float4 v) {
  return (double(v[0]) + double(v[1])) + (double(v[2]) + double(v[3]));
}

// exp(x) for x <= 0 (Cephes' expf polynomial after reducing by ln 2; relative error ~1e-7,
// i.e. float precision; arguments below -87 give ~0).
inline Float4 exp_nonpositive(Float4 x) {
  x = x < splat(-87.0f) ? splat(-87.0f) : x;
  const Int4 k = __builtin_convertvector(x * splat(1.44269504088896341f) - splat(0.5f), Int4);
  const Float4 kf = __builtin_convertvector(k, Float4);
  Float4 r = x - kf * splat(0.693359375f);
  r = r - kf * splat(-2.12194440e-4f);
  Float4 p = splat(1.9875691500e-4f);
  p = p * r + splat(1.3981999507e-3f);
  p = p * r + splat(8.3334519073e-3f);
  p = p * r + splat(4.1665795894e-2f);
  p = p * r + splat(1.6666665459e-1f);
  p = p * r + splat(5.0000001201e-1f);
  p = p * r * r + r + splat(1.0f);
  const Int4 scale = (k + Int4{127, 127, 127, 127}) << 23;  // 2^k
  Float4 two_k;
  std::memcpy(&two_k, &scale, sizeof two_k);
  return p * two_k;
}

// The smallest eigenvalue of the symmetric 3×3 `c` and its unit eigenvector, with the middle
// eigenvalue (for the caller's conditioning test). Newton on the characteristic cubic from 0:
// below its smallest root the cubic is increasing and concave (C is positive semidefinite),
// so the iterates rise monotonically to λ₀; the eigenvector is the largest cross product of
// two rows of C − λ₀I. No trigonometry (Eigen's closed form spends most of its time in
// atan2/sincos). Returns false where it cannot be trusted (the caller takes the exact path).
bool smallest_eigenpair(const Eigen::Matrix3d& c, double& lambda0, double& lambda1,
                        Eigen::Vector3d& vector) {
  const double a = c(0, 0), b = c(0, 1), d = c(0, 2), e = c(1, 1), f = c(1, 2), g = c(2, 2);
  const double c2 = a + e + g;
  const double c1 = (a * e - b * b) + (a * g - d * d) + (e * g - f * f);
  const double c0 = a * (e * g - f * f) - b * (b * g - f * d) + d * (b * f - e * d);
  if (!(c2 > 0.0)) return false;
  double x = 0.0;
  for (int iter = 0;; ++iter) {
    const double value = ((x - c2) * x + c1) * x - c0;
    const double slope = (3.0 * x - 2.0 * c2) * x + c1;
    if (!(slope > 0.0) || iter == 60) return false;
    const double step = value / slope;  // <= 0 left of the root, up to rounding
    x -= step;
    if (!(std::abs(step) > 1e-15 * c2)) break;
  }
  lambda0 = std::max(0.0, x);
  const double sum = c2 - lambda0, product = c1 - lambda0 * sum;  // λ₁ + λ₂, λ₁·λ₂
  lambda1 = 0.5 * (sum - std::sqrt(std::max(0.0, sum * sum - 4.0 * product)));
  const Eigen::Vector3d r0(a - lambda0, b, d), r1(b, e - lambda0, f), r2(d, f, g - lambda0);
  const Eigen::Vector3d x01 = r0.cross(r1), x02 = r0.cross(r2), x12 = r1.cross(r2);
  const double n01 = x01.squaredNorm(), n02 = x02.squaredNorm(), n12 = x12.squaredNorm();
  const Eigen::Vector3d& best = n01 >= n02 ? (n01 >= n12 ? x01 : x12) : (n02 >= n12 ? x02 : x12);
  const double norm = std::sqrt(std::max({n01, n02, n12}));
  if (!(norm > 0.0)) return false;
  vector = best / norm;
  return vector.allFinite();
}

// Cholesky solve of the 6×6 normal equations, unrolled for the fixed size; false when A is not
// numerically positive definite or the factor's pivots spread more than `min_pivot_ratio_sq`.
bool solve_spd6(const double (&a)[6][6], const double (&b)[6], double min_pivot_ratio_sq,
                double (&x)[6]) {
  double l[6][6] = {};
  double pivot_min = 0, pivot_max = 0;
  for (int j = 0; j < 6; ++j) {
    double diag = a[j][j];
    for (int k = 0; k < j; ++k) diag -= l[j][k] * l[j][k];
    if (!(diag > 0.0)) return false;
    const double pivot = std::sqrt(diag);
    pivot_min = j == 0 ? pivot : std::min(pivot_min, pivot);
    pivot_max = std::max(pivot_max, pivot);
    l[j][j] = pivot;
    const double inv = 1.0 / pivot;
    for (int i = j + 1; i < 6; ++i) {
      double v = a[i][j];
      for (int k = 0; k < j; ++k) v -= l[i][k] * l[j][k];
      l[i][j] = v * inv;
    }
  }
  const double ratio = pivot_min / pivot_max;
  if (!(ratio * ratio > min_pivot_ratio_sq)) return false;
  double y[6];
  for (int i = 0; i < 6; ++i) {
    double v = b[i];
    for (int k = 0; k < i; ++k) v -= l[i][k] * y[k];
    y[i] = v / l[i][i];
  }
  for (int i = 5; i >= 0; --i) {
    double v = y[i];
    for (int k = i + 1; k < 6; ++k) v -= l[k][i] * x[k];
    x[i] = v / l[i][i];
  }
  return true;
}
}  // namespace

// The double-precision reference: PCL's arithmetic, used where the float path is
// ill-conditioned.
MovingLeastSquares::Result MovingLeastSquares::project_exact(const PointCloud& in, std::size_t i,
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
  return projected(q + point_rel, out_normal, curvature);
}

MovingLeastSquares::Result MovingLeastSquares::exact(const PointCloud& in, std::size_t i,
                                                     double* scratch, bool& truncated) const {
  Result r = project_exact(in, i, scratch, truncated);
  r.exact = true;
  return r;
}

MovingLeastSquares::Result MovingLeastSquares::project(const PointCloud& in, std::size_t i,
                                                       float* scratch, double* exact_scratch,
                                                       bool& truncated) const {
  Result res;
  truncated = false;
  const float qx = in.x[i], qy = in.y[i], qz = in.z[i];
  const float radius = static_cast<float>(config_.search_radius_m);
  const int cap = config_.max_neighbors;
  // Neighbours p - q as three float arrays, each padded to a multiple of 4 with zeros.
  const std::size_t stride = static_cast<std::size_t>(cap) + 4;
  float* ox = scratch;
  float* oy = scratch + stride;
  float* oz = scratch + 2 * stride;
  int count = grid_.gather_offsets_within(qx, qy, qz, radius, cap, ox, oy, oz);
  if (count > cap) {
    truncated = true;
    count = cap;
  }
  if (count < 3) return res;
  const int padded = (count + 3) & ~3;
  for (int t = count; t < padded; ++t) ox[t] = oy[t] = oz[t] = 0.0f;
  // Lane masks for the last group (padding lanes contribute nothing).
  const Int4 lane = Int4{0, 1, 2, 3};

  // Centroid, then the centred covariance (two passes: offsets are small but the normal
  // direction's variance can be ~1e-3 of the others').
  Float4 sx = splat(0), sy = splat(0), sz = splat(0);
  for (int t = 0; t < padded; t += 4) {
    sx += load4(ox + t);
    sy += load4(oy + t);
    sz += load4(oz + t);
  }
  const double inv_count = 1.0 / count;
  const Eigen::Vector3d centroid(sum4(sx) * inv_count, sum4(sy) * inv_count, sum4(sz) * inv_count);
  const Float4 cx = splat(float(centroid.x())), cy = splat(float(centroid.y())),
               cz = splat(float(centroid.z()));
  Float4 cxx = splat(0), cxy = splat(0), cxz = splat(0), cyy = splat(0), cyz = splat(0),
         czz = splat(0);
  for (int t = 0; t < padded; t += 4) {
    const Float4 valid =
        (Int4{t, t, t, t} + lane) < Int4{count, count, count, count} ? splat(1.0f) : splat(0.0f);
    const Float4 dx = (load4(ox + t) - cx) * valid, dy = (load4(oy + t) - cy) * valid,
                 dz = (load4(oz + t) - cz) * valid;
    cxx += dx * dx;
    cxy += dx * dy;
    cxz += dx * dz;
    cyy += dy * dy;
    cyz += dy * dz;
    czz += dz * dz;
  }
  Eigen::Matrix3d cov;
  cov << sum4(cxx), sum4(cxy), sum4(cxz), 0, sum4(cyy), sum4(cyz), 0, 0, sum4(czz);
  cov(1, 0) = cov(0, 1);
  cov(2, 0) = cov(0, 2);
  cov(2, 1) = cov(1, 2);
  double lambda0 = 0, lambda1 = 0;
  Eigen::Vector3d normal;
  const double trace = cov.trace();
  // Float sums perturb the covariance by ~1e-6 of its trace; where the two smallest
  // eigenvalues nearly tie, that turns the normal, so such points take the double path.
  if (!smallest_eigenpair(cov, lambda0, lambda1, normal) ||
      lambda1 - lambda0 < kMinEigenGap * trace)
    return exact(in, i, exact_scratch, truncated);
  const Eigen::Vector3d q = Eigen::Vector3d(qx, qy, qz);
  // Plane through the centroid; m = q projected on it (relative coordinates: q = 0).
  const double distance = -normal.dot(centroid);
  const Eigen::Vector3d mean_rel = -distance * normal;
  double curvature = trace;
  if (curvature != 0) curvature = std::abs(lambda0 / curvature);

  Eigen::Vector3d point_rel = mean_rel;
  Eigen::Vector3d out_normal = normal;
  const int order = config_.polynomial_order;
  if (order > 1) {
    const int nr_coeff = (order + 1) * (order + 2) / 2;  // 6 for order 2
    if (count >= nr_coeff) {
      const Eigen::Vector3d v_axis = normal.unitOrthogonal();
      const Eigen::Vector3d u_axis = normal.cross(v_axis);
      const double r = config_.search_radius_m;
      // Local frame in units of the radius (u, v, f = d·axis / r): the moments below stay
      // O(1), which keeps float sums accurate; c is scaled back after the solve.
      const double inv_r = 1.0 / r;
      const Float4 mx = splat(float(mean_rel.x())), my = splat(float(mean_rel.y())),
                   mz = splat(float(mean_rel.z()));
      const Float4 ux = splat(float(u_axis.x() * inv_r)), uy = splat(float(u_axis.y() * inv_r)),
                   uz = splat(float(u_axis.z() * inv_r));
      const Float4 vx = splat(float(v_axis.x() * inv_r)), vy = splat(float(v_axis.y() * inv_r)),
                   vz = splat(float(v_axis.z() * inv_r));
      const Float4 nx = splat(float(normal.x() * inv_r)), ny = splat(float(normal.y() * inv_r)),
                   nz = splat(float(normal.z() * inv_r));
      // Moments Σ w·u^a·v^b (a + b ≤ 4) and Σ w·f·u^a·v^b (a + b ≤ 2): the 6×6 normal
      // equations of PCL's basis (1, v, v², u, uv, u²) have only 15 distinct entries.
      Float4 m00 = splat(0), m01 = splat(0), m02 = splat(0), m03 = splat(0), m04 = splat(0);
      Float4 m10 = splat(0), m11 = splat(0), m12 = splat(0), m13 = splat(0);
      Float4 m20 = splat(0), m21 = splat(0), m22 = splat(0);
      Float4 m30 = splat(0), m31 = splat(0), m40 = splat(0);
      Float4 f00 = splat(0), f01 = splat(0), f02 = splat(0), f10 = splat(0), f11 = splat(0),
             f20 = splat(0);
      for (int t = 0; t < padded; t += 4) {
        const Float4 dx = load4(ox + t) - mx, dy = load4(oy + t) - my, dz = load4(oz + t) - mz;
        const Float4 u = dx * ux + dy * uy + dz * uz;
        const Float4 v = dx * vx + dy * vy + dz * vz;
        const Float4 f = dx * nx + dy * ny + dz * nz;
        // PCL: w = exp(-|p - m|² / r²) = exp(-(u² + v² + f²)) in these units.
        Float4 w = exp_nonpositive(-(u * u + v * v + f * f));
        w = (Int4{t, t, t, t} + lane) < Int4{count, count, count, count} ? w : splat(0.0f);
        const Float4 wv = w * v, wu = w * u;
        const Float4 wvv = wv * v, wuv = wu * v, wuu = wu * u;
        m00 += w;
        m01 += wv;
        m02 += wvv;
        m03 += wvv * v;
        m04 += wvv * v * v;
        m10 += wu;
        m11 += wuv;
        m12 += wuv * v;
        m13 += wuv * v * v;
        m20 += wuu;
        m21 += wuu * v;
        m22 += wuu * v * v;
        m30 += wuu * u;
        m31 += wuu * u * v;
        m40 += wuu * u * u;
        f00 += w * f;
        f01 += wv * f;
        f02 += wvv * f;
        f10 += wu * f;
        f11 += wuv * f;
        f20 += wuu * f;
      }
      // Moment (a, b) = Σ w u^a v^b; basis j ↦ (a_j, b_j): 1, v, v², u, uv, u².
      const double mom[5][5] = {{sum4(m00), sum4(m01), sum4(m02), sum4(m03), sum4(m04)},
                                {sum4(m10), sum4(m11), sum4(m12), sum4(m13), 0},
                                {sum4(m20), sum4(m21), sum4(m22), 0, 0},
                                {sum4(m30), sum4(m31), 0, 0, 0},
                                {sum4(m40), 0, 0, 0, 0}};
      const int pa[6] = {0, 0, 0, 1, 1, 2}, pb[6] = {0, 1, 2, 0, 1, 0};
      double A[6][6], rhs[6] = {sum4(f00), sum4(f01), sum4(f02), sum4(f10), sum4(f11), sum4(f20)};
      for (int row = 0; row < 6; ++row)
        for (int col = 0; col < 6; ++col) A[row][col] = mom[pa[row] + pa[col]][pb[row] + pb[col]];
      // Moments carry float rounding (~1e-6 relative); an ill-conditioned system (estimated
      // from the Cholesky factor's diagonal) would amplify it, so it is solved in double.
      double c[6];
      if (!solve_spd6(A, rhs, kMinPivotRatioSq, c)) return exact(in, i, exact_scratch, truncated);
      if (std::isfinite(c[0])) {
        // f/r = Σ c_j (u/r)^a (v/r)^b: height c₀·r, slopes c_v = c₁, c_u = c₃ (dimensionless).
        point_rel = mean_rel + (c[0] * r) * normal;
        out_normal = (normal - c[3] * u_axis - c[1] * v_axis).normalized();
      }
    }
  }
  return projected(q + point_rel, out_normal, curvature);
}

Status MovingLeastSquares::run(const PointCloud& in, PointCloud& out) {
  if (!configured_) return Status(StatusCode::kFailedPrecondition, "mls: run before configure");
  out.copy_layout_from(in);
  out.has_normals = config_.compute_normals;
  out.clear();
  truncated_ = 0;
  exact_fallbacks_ = 0;
  ALIGHT_RETURN_IF_ERROR(grid_.build(in, static_cast<float>(config_.search_radius_m)));
  const std::size_t n = in.size();
  if (grid_.size() == 0) return Status::ok();
  // Non-finite points stay invalid; the others are visited in cell order (cache locality).
  results_.assign(n, Result{});
  const std::vector<std::uint32_t>& order = grid_.cell_order();

  bool done = false;
#ifdef ALIGHT_HAVE_TBB
  if (config_.use_parallel && n >= 5000) {
    struct Scratch {
      std::vector<float> fast;
      std::vector<double> exact;
    };
    tbb::enumerable_thread_specific<Scratch> scratch([&] {
      return Scratch{std::vector<float>(scratch_floats()),
                     std::vector<double>(static_cast<std::size_t>(config_.max_neighbors) * 3)};
    });
    tbb::enumerable_thread_specific<std::size_t> truncated(0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, order.size(), 512),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        Scratch& s = scratch.local();
                        std::size_t& tr = truncated.local();
                        for (std::size_t j = r.begin(); j < r.end(); ++j) {
                          const std::uint32_t i = order[j];
                          bool t = false;
                          results_[i] = project(in, i, s.fast.data(), s.exact.data(), t);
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
      results_[i] = project(in, i, scratch_.data(), exact_scratch_.data(), t);
      truncated_ += t ? 1 : 0;
    }
  }
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    kept += results_[i].valid ? 1 : 0;
    exact_fallbacks_ += results_[i].exact ? 1 : 0;
  }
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
