#include "alight/kernels/min_snap.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace alight::kernels {
namespace {

constexpr int kN = PolyTrajectory::kCoeffs;

// i! / (i − d)!, the factor of τ^(i−d) in the d-th derivative of τ^i.
double falling(int i, int d) {
  double f = 1.0;
  for (int k = 0; k < d; ++k) f *= (i - k);
  return f;
}

// Row of d-th time derivative weights at τ for a segment of duration T.
Eigen::Matrix<double, 1, kN> basis_row(double tau, int d, double T) {
  Eigen::Matrix<double, 1, kN> r = Eigen::Matrix<double, 1, kN>::Zero();
  const double scale = std::pow(T, -d);
  for (int i = d; i < kN; ++i) r(i) = falling(i, d) * std::pow(tau, i - d) * scale;
  return r;
}

Eigen::Matrix<double, kN, kN> snap_hessian_unit() {
  Eigen::Matrix<double, kN, kN> q = Eigen::Matrix<double, kN, kN>::Zero();
  for (int i = 4; i < kN; ++i)
    for (int j = 4; j < kN; ++j) q(i, j) = falling(i, 4) * falling(j, 4) / (i + j - 7);
  return q;
}

const Eigen::Vector3d& state_derivative(const TrajectoryState& s, int d) {
  switch (d) {
    case 1:
      return s.velocity;
    case 2:
      return s.acceleration;
    default:
      return s.jerk;
  }
}

}  // namespace

void PolyTrajectory::set_segments(std::vector<Segment> segments) {
  segments_ = std::move(segments);
  duration_s_ = 0.0;
  for (const auto& s : segments_) duration_s_ += s.duration_s;
}

Eigen::Vector3d PolyTrajectory::segment_derivative(int segment, double tau, int d) const {
  const Segment& s = segments_[segment];
  return s.coeffs * basis_row(tau, d, s.duration_s).transpose();
}

Eigen::Vector3d PolyTrajectory::derivative(double t_s, int d) const {
  if (segments_.empty()) return Eigen::Vector3d::Zero();
  t_s = std::clamp(t_s, 0.0, duration_s_);
  int i = 0;
  for (; i + 1 < num_segments() && t_s > segments_[i].duration_s; ++i)
    t_s -= segments_[i].duration_s;
  const Segment& s = segments_[i];
  // Horner on the d-th derivative, in τ, then rescaled to time.
  const double tau = std::clamp(t_s / s.duration_s, 0.0, 1.0);
  Eigen::Vector3d acc = Eigen::Vector3d::Zero();
  for (int k = kN - 1; k >= d; --k) acc = acc * tau + s.coeffs.col(k) * falling(k, d);
  return acc * std::pow(s.duration_s, -d);
}

TrajectoryState PolyTrajectory::sample(double t_s) const {
  TrajectoryState st;
  st.position = derivative(t_s, 0);
  st.velocity = derivative(t_s, 1);
  st.acceleration = derivative(t_s, 2);
  st.jerk = derivative(t_s, 3);
  return st;
}

double PolyTrajectory::snap_cost() const {
  const Eigen::Matrix<double, kN, kN> q = snap_hessian_unit();
  double cost = 0.0;
  for (const auto& s : segments_)
    for (int a = 0; a < 3; ++a) {
      const Eigen::Matrix<double, kN, 1> c = s.coeffs.row(a).transpose();
      cost += c.dot(q * c) / std::pow(s.duration_s, 7);
    }
  return cost;
}

Status solve_min_snap(const MinSnapProblem& p, PolyTrajectory* out) {
  const int m = static_cast<int>(p.waypoints.size()) - 1;
  if (m < 1) return Status(StatusCode::kInvalidArgument, "min_snap: waypoints: need at least two");
  if (m > PolyTrajectory::kMaxSegments)
    return Status::make(StatusCode::kOutOfRange, "min_snap: waypoints: at most %d segments",
                        PolyTrajectory::kMaxSegments);
  if (static_cast<int>(p.durations_s.size()) != m)
    return Status::make(StatusCode::kInvalidArgument,
                        "min_snap: durations_s: need %d entries, got %zu", m, p.durations_s.size());
  for (int i = 0; i < m; ++i)
    if (!(p.durations_s[i] > 1e-6) || !std::isfinite(p.durations_s[i]))
      return Status::make(StatusCode::kInvalidArgument,
                          "min_snap: durations_s[%d]: must be positive and finite, got %g", i,
                          p.durations_s[i]);
  for (const auto& w : p.waypoints)
    if (!w.allFinite())
      return Status(StatusCode::kInvalidArgument, "min_snap: waypoints: non-finite value");

  const int n = kN * m;
  const int rows = 8 + 5 * (m - 1);
  double t_ref = 0.0;
  for (double t : p.durations_s) t_ref += t;
  t_ref /= m;

  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(n + rows, n + rows);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + rows, 3);
  const Eigen::Matrix<double, kN, kN> q_unit = snap_hessian_unit();
  for (int s = 0; s < m; ++s) {
    // A common factor t_ref^7 keeps the Hessian near unit scale; it does not move the optimum.
    const double w = std::pow(t_ref / p.durations_s[s], 7);
    kkt.block(kN * s, kN * s, kN, kN) = 2.0 * w * q_unit;
  }
  int r = 0;
  auto add_row = [&](int seg, double tau, int d, double sign, int row) {
    kkt.block(n + row, kN * seg, 1, kN) += sign * basis_row(tau, d, p.durations_s[seg]);
  };
  for (int d = 0; d < 4; ++d, ++r) {  // start
    add_row(0, 0.0, d, 1.0, r);
    rhs.row(n + r) = (d == 0 ? p.waypoints[0] : state_derivative(p.start, d)).transpose();
  }
  for (int d = 0; d < 4; ++d, ++r) {  // end
    add_row(m - 1, 1.0, d, 1.0, r);
    rhs.row(n + r) = (d == 0 ? p.waypoints[m] : state_derivative(p.end, d)).transpose();
  }
  for (int j = 1; j < m; ++j) {  // interior waypoint j joins segments j−1 and j
    add_row(j - 1, 1.0, 0, 1.0, r);
    rhs.row(n + r++) = p.waypoints[j].transpose();
    add_row(j, 0.0, 0, 1.0, r);
    rhs.row(n + r++) = p.waypoints[j].transpose();
    for (int d = 1; d < 4; ++d, ++r) {
      add_row(j - 1, 1.0, d, 1.0, r);
      add_row(j, 0.0, d, -1.0, r);
    }
  }
  // Symmetric KKT: [2Q Aᵀ; A 0].
  kkt.topRightCorner(n, rows) = kkt.bottomLeftCorner(rows, n).transpose();

  const Eigen::FullPivLU<Eigen::MatrixXd> lu(kkt);
  if (!lu.isInvertible())
    return Status(StatusCode::kFailedPrecondition, "min_snap: degenerate KKT system");
  const Eigen::MatrixXd sol = lu.solve(rhs);
  const double residual = (kkt * sol - rhs).norm();
  if (!std::isfinite(residual) || residual > 1e-6 * (1.0 + rhs.norm()))
    return Status::make(StatusCode::kFailedPrecondition,
                        "min_snap: KKT solve inaccurate (residual %g)", residual);

  std::vector<PolyTrajectory::Segment> segs(m);
  for (int s = 0; s < m; ++s) {
    segs[s].duration_s = p.durations_s[s];
    segs[s].coeffs = sol.block(kN * s, 0, kN, 3).transpose();
  }
  out->set_segments(std::move(segs));
  return Status::ok();
}

std::vector<double> allocate_segment_times(const std::vector<Eigen::Vector3d>& waypoints,
                                           const TimeAllocation& lim) {
  std::vector<double> t;
  for (std::size_t i = 1; i < waypoints.size(); ++i) {
    const double d = (waypoints[i] - waypoints[i - 1]).norm();
    const double v = lim.max_speed_mps, a = lim.max_accel_mps2;
    // Trapezoidal (or triangular, when v is never reached) rest-to-rest time.
    const double ti = d >= v * v / a ? d / v + v / a : 2.0 * std::sqrt(d / a);
    t.push_back(std::max(ti, lim.min_segment_s));
  }
  return t;
}

void trajectory_peaks(const PolyTrajectory& traj, int samples_per_segment, double* max_speed,
                      double* max_accel) {
  double vmax = 0.0, amax = 0.0;
  for (int s = 0; s < traj.num_segments(); ++s)
    for (int k = 0; k <= samples_per_segment; ++k) {
      const double tau = static_cast<double>(k) / samples_per_segment;
      vmax = std::max(vmax, traj.segment_derivative(s, tau, 1).norm());
      amax = std::max(amax, traj.segment_derivative(s, tau, 2).norm());
    }
  *max_speed = vmax;
  *max_accel = amax;
}

Status solve_min_snap_with_limits(MinSnapProblem problem, const TimeAllocation& lim, int iterations,
                                  PolyTrajectory* out, bool* limits_met) {
  if (!(lim.max_speed_mps > 0.0) || !(lim.max_accel_mps2 > 0.0) || !(lim.min_segment_s > 0.0))
    return Status(StatusCode::kInvalidArgument,
                  "min_snap: max_speed_mps, max_accel_mps2, min_segment_s: must be > 0");
  problem.durations_s = allocate_segment_times(problem.waypoints, lim);
  *limits_met = false;
  for (int it = 0;; ++it) {
    ALIGHT_RETURN_IF_ERROR(solve_min_snap(problem, out));
    double v, a;
    trajectory_peaks(*out, 64, &v, &a);
    const double stretch =
        std::max({v / lim.max_speed_mps, std::sqrt(a / lim.max_accel_mps2), 1.0});
    if (stretch <= 1.0 + 1e-3) {
      *limits_met = true;
      return Status::ok();
    }
    if (it >= iterations) return Status::ok();
    // Exact for rest-to-rest problems (speed ∝ 1/s, acceleration ∝ 1/s²); a small margin
    // makes up for non-zero boundary derivatives, which do not scale.
    for (double& t : problem.durations_s) t *= stretch * 1.02;
  }
}

TrajectoryState LandingPlan::sample(double t_s) const {
  if (t_s <= approach.duration_s()) return approach.sample(t_s);
  return descent.sample(t_s - approach.duration_s());
}

Status plan_landing(const LandingPlanner::Config& c, const TrajectoryState& start,
                    const Eigen::Vector3d& site_W, LandingPlan* out) {
  if (!(c.cruise_height_m > 0.0))
    return Status(StatusCode::kInvalidArgument, "landing: cruise_height_m: must be > 0");
  if (!(c.descent_speed_mps > 0.0))
    return Status(StatusCode::kInvalidArgument, "landing: descent_speed_mps: must be > 0");
  if (!site_W.allFinite() || !start.position.allFinite())
    return Status(StatusCode::kInvalidArgument, "landing: non-finite site or start");
  out->site_W = site_W;
  out->hover_W = site_W + Eigen::Vector3d(0.0, 0.0, c.cruise_height_m);

  MinSnapProblem approach;
  approach.waypoints = {start.position, out->hover_W};
  approach.start = start;
  bool approach_ok = false;
  ALIGHT_RETURN_IF_ERROR(
      solve_min_snap_with_limits(approach, {c.max_speed_mps, c.max_accel_mps2, 0.5},
                                 c.limit_iterations, &out->approach, &approach_ok));

  MinSnapProblem descent;
  descent.waypoints = {out->hover_W, site_W};
  bool descent_ok = false;
  ALIGHT_RETURN_IF_ERROR(
      solve_min_snap_with_limits(descent, {c.descent_speed_mps, c.max_accel_mps2, 0.5},
                                 c.limit_iterations, &out->descent, &descent_ok));
  out->limits_met = approach_ok && descent_ok;
  return Status::ok();
}

TrajectoryState SnapSegment::sample(double t_s) const {
  TrajectoryState st;
  if (empty()) return st;
  const double tau = std::clamp(t_s / duration_s, 0.0, 1.0);
  Eigen::Vector3d* out[4] = {&st.position, &st.velocity, &st.acceleration, &st.jerk};
  double scale = 1.0;
  for (int d = 0; d < 4; ++d) {
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    for (int k = kN - 1; k >= d; --k) acc = acc * tau + coeffs.col(k) * falling(k, d);
    *out[d] = acc * scale;
    scale /= duration_s;
  }
  return st;
}

SnapSegment solve_snap_segment(const TrajectoryState& start, const TrajectoryState& end,
                               double duration_s) {
  // In τ the d-th derivative scales by T^d: the constraints are on T^d · x^(d).
  Eigen::Matrix<double, kN, kN> a = Eigen::Matrix<double, kN, kN>::Zero();
  Eigen::Matrix<double, kN, 3> b;
  double scale = 1.0;
  for (int d = 0; d < 4; ++d) {
    for (int i = d; i < kN; ++i) {
      a(d, i) = i == d ? falling(i, d) : 0.0;  // τ = 0
      a(4 + d, i) = falling(i, d);             // τ = 1
    }
    const Eigen::Vector3d& s0 = d == 0 ? start.position : state_derivative(start, d);
    const Eigen::Vector3d& s1 = d == 0 ? end.position : state_derivative(end, d);
    b.row(d) = (s0 * scale).transpose();
    b.row(4 + d) = (s1 * scale).transpose();
    scale *= duration_s;
  }
  SnapSegment seg;
  seg.duration_s = duration_s;
  seg.coeffs = a.fullPivLu().solve(b).transpose();
  return seg;
}

Status plan_snap_segment(const TrajectoryState& start, const TrajectoryState& end,
                         const TimeAllocation& limits, SnapSegment* out, bool* limits_met) {
  if (!start.position.allFinite() || !start.velocity.allFinite() ||
      !start.acceleration.allFinite() || !end.position.allFinite())
    return Status(StatusCode::kInvalidArgument, "snap segment: non-finite state");
  if (!(limits.max_speed_mps > 0.0) || !(limits.max_accel_mps2 > 0.0))
    return Status(StatusCode::kInvalidArgument, "snap segment: limits must be positive");
  const double dist = (end.position - start.position).norm();
  const double v = limits.max_speed_mps, a = limits.max_accel_mps2;
  // Trapezoid (or triangle) time for the distance, rest to rest.
  const double t_ramp = v / a;
  double t = dist < v * t_ramp ? 2.0 * std::sqrt(dist / a) : dist / v + t_ramp;
  t = std::max(t, limits.min_segment_s);
  *limits_met = false;
  for (int it = 0; it <= 12; ++it) {
    *out = solve_snap_segment(start, end, t);
    double peak_v = 0.0, peak_a = 0.0;
    constexpr int kSamples = 48;
    for (int k = 0; k <= kSamples; ++k) {
      const TrajectoryState s = out->sample(t * k / kSamples);
      peak_v = std::max(peak_v, s.velocity.norm());
      peak_a = std::max(peak_a, s.acceleration.norm());
    }
    if (peak_v <= v * 1.001 && peak_a <= a * 1.001) {
      *limits_met = true;
      break;
    }
    t *= 1.25;
  }
  return Status::ok();
}

}  // namespace alight::kernels
