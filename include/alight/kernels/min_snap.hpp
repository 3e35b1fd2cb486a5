// Minimum-snap trajectories and the two-phase landing plan (paper §Autonomous Landing).
//
// Datasheet
//   Trajectory  piecewise 7th-order polynomials per axis (x, y, z in W), one segment per pair
//               of waypoints. Coefficients are stored in normalised time τ = t / T ∈ [0, 1].
//   Solver      minimises Σ ∫ ‖d⁴p/dt⁴‖² dt subject to: start position, velocity, acceleration
//               and jerk; end position, velocity, acceleration and jerk; every interior
//               waypoint hit exactly; velocity, acceleration and jerk continuous at interior
//               waypoints. It is the closed-form equality-constrained QP, solved through its
//               KKT system with Eigen (full-pivot LU). Snap, crackle and pop come out
//               continuous at the knots as the optimality conditions, not as constraints.
//   Times       allocate_segment_times(): per segment the trapezoidal-profile time for
//               max_speed / max_accel (at least min_segment_s); the planner then stretches all
//               times together until the sampled speed and acceleration respect the limits.
//   Landing     plan_landing(): phase 1 flies from the current state to the hover point
//               (site + cruise_height_m · ẑ) and stops there; phase 2 descends vertically from
//               the hover point to the site, rest to rest, with peak speed ≤ descent_speed_mps.
//   Memory      solving allocates O((8M)²) doubles (M segments ≤ kMaxSegments); it runs once
//               per (re)plan, not per frame. sample() does not allocate.
//   Threads     PolyTrajectory is immutable after solving: sample() is safe from any thread.
//   Abort       re-plan when the site stops being safe: see site_still_safe() in assess.hpp.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "alight/status.hpp"

namespace alight::kernels {

struct TrajectoryState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  Eigen::Vector3d jerk = Eigen::Vector3d::Zero();
};

class PolyTrajectory {
 public:
  static constexpr int kCoeffs = 8;  // 7th order
  static constexpr int kMaxSegments = 32;
  struct Segment {
    double duration_s = 1.0;
    Eigen::Matrix<double, 3, kCoeffs> coeffs = Eigen::Matrix<double, 3, kCoeffs>::Zero();
  };

  double duration_s() const { return duration_s_; }
  int num_segments() const { return static_cast<int>(segments_.size()); }
  const Segment& segment(int i) const { return segments_[i]; }
  bool empty() const { return segments_.empty(); }

  // The d-th time derivative (0 = position … 6) at t, clamped to [0, duration_s()].
  Eigen::Vector3d derivative(double t_s, int d) const;
  // One-sided derivative at the start (τ = 0) or end (τ = 1) of a segment: for knot checks.
  Eigen::Vector3d segment_derivative(int segment, double tau, int d) const;
  TrajectoryState sample(double t_s) const;
  // Σ ∫ ‖snap‖² dt, exactly.
  double snap_cost() const;

  void set_segments(std::vector<Segment> segments);

 private:
  std::vector<Segment> segments_;
  double duration_s_ = 0.0;
};

struct MinSnapProblem {
  std::vector<Eigen::Vector3d> waypoints;  // at least two
  std::vector<double> durations_s;         // waypoints.size() − 1 positive segment times
  TrajectoryState start;                   // start.position is ignored: waypoints[0] is used
  TrajectoryState end;                     // end.position is ignored: waypoints.back() is used
};

Status solve_min_snap(const MinSnapProblem& problem, PolyTrajectory* out);

struct TimeAllocation {
  double max_speed_mps = 1.0;
  double max_accel_mps2 = 1.0;
  double min_segment_s = 0.5;
};
std::vector<double> allocate_segment_times(const std::vector<Eigen::Vector3d>& waypoints,
                                           const TimeAllocation& limits);

// Largest sampled speed and acceleration norm (samples per segment).
void trajectory_peaks(const PolyTrajectory& traj, int samples_per_segment, double* max_speed,
                      double* max_accel);

// Solves with allocated times, then stretches every duration by one common factor until the
// sampled peaks respect the limits (at most `iterations` times). *limits_met tells whether
// they did (an initial velocity beyond the limit cannot be fixed by slowing down).
Status solve_min_snap_with_limits(MinSnapProblem problem, const TimeAllocation& limits,
                                  int iterations, PolyTrajectory* out, bool* limits_met);

// One segment of fixed size, for planning inside a real-time process(): the unique
// 7th-order polynomial that meets position, velocity, acceleration and jerk at both ends,
// which is what minimum snap gives for a single segment. Nothing here allocates.
struct SnapSegment {
  double duration_s = 0.0;
  Eigen::Matrix<double, 3, PolyTrajectory::kCoeffs> coeffs =
      Eigen::Matrix<double, 3, PolyTrajectory::kCoeffs>::Zero();  // in τ = t / duration
  bool empty() const { return !(duration_s > 0.0); }
  // Clamped to [0, duration_s].
  TrajectoryState sample(double t_s) const;
};

// The segment from `start` to `end` in duration_s (> 0).
SnapSegment solve_snap_segment(const TrajectoryState& start, const TrajectoryState& end,
                               double duration_s);

// The segment with its time chosen from the limits: the trapezoidal-profile time for the
// distance (at least limits.min_segment_s), stretched until the sampled speed and
// acceleration respect them (at most 12 times by 1.25). *limits_met as in
// solve_min_snap_with_limits. kInvalidArgument for non-finite states.
Status plan_snap_segment(const TrajectoryState& start, const TrajectoryState& end,
                         const TimeAllocation& limits, SnapSegment* out, bool* limits_met);

struct LandingPlanner {
  struct Config {
    double cruise_height_m = 2.0;    // hover point height above the site
    double max_speed_mps = 1.5;      // approach
    double max_accel_mps2 = 1.0;     // approach and descent
    double descent_speed_mps = 0.3;  // peak vertical speed while descending
    int limit_iterations = 8;
  };
};

struct LandingPlan {
  Eigen::Vector3d site_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d hover_W = Eigen::Vector3d::Zero();
  PolyTrajectory approach;  // current state → hover point, ends at rest
  PolyTrajectory descent;   // hover point → site, vertical, rest to rest
  bool limits_met = false;

  double duration_s() const { return approach.duration_s() + descent.duration_s(); }
  // The whole plan: approach then descent.
  TrajectoryState sample(double t_s) const;
};

Status plan_landing(const LandingPlanner::Config& config, const TrajectoryState& start,
                    const Eigen::Vector3d& site_W, LandingPlan* out);

}  // namespace alight::kernels
