#include "alight/kernels/min_snap.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace alight::kernels {
namespace {

using Eigen::Vector3d;

void expect_vec_near(const Vector3d& a, const Vector3d& b, double tol, const char* what) {
  EXPECT_NEAR((a - b).norm(), 0.0, tol) << what << ": " << a.transpose() << " vs " << b.transpose();
}

TEST(MinSnap, RestToRestSegmentIsTheClosedFormSmoothstep) {
  // The 1D rest-to-rest minimum-snap polynomial is 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷.
  MinSnapProblem p;
  p.waypoints = {Vector3d(0, 0, 0), Vector3d(2, -1, 3)};
  p.durations_s = {4.0};
  PolyTrajectory traj;
  ASSERT_TRUE(solve_min_snap(p, &traj));
  const double expect[8] = {0, 0, 0, 0, 35, -84, 70, -20};
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(traj.segment(0).coeffs(0, i), 2.0 * expect[i], 1e-7) << i;
    EXPECT_NEAR(traj.segment(0).coeffs(2, i), 3.0 * expect[i], 1e-7) << i;
  }
  EXPECT_NEAR(traj.duration_s(), 4.0, 1e-12);
  expect_vec_near(traj.sample(2.0).position, Vector3d(1, -0.5, 1.5), 1e-9, "midpoint");
  // Peak speed of the smoothstep: 35/16 · distance / T.
  double vmax, amax;
  trajectory_peaks(traj, 256, &vmax, &amax);
  EXPECT_NEAR(vmax, 35.0 / 16.0 * std::sqrt(14.0) / 4.0, 1e-6);
}

TEST(MinSnap, BoundaryConditionsAreHitExactly) {
  MinSnapProblem p;
  p.waypoints = {Vector3d(1, 2, 3), Vector3d(4, 0, 2), Vector3d(6, 3, 1)};
  p.durations_s = {2.0, 3.0};
  p.start.velocity = Vector3d(0.5, -0.2, 0.1);
  p.start.acceleration = Vector3d(0.1, 0.3, -0.2);
  p.start.jerk = Vector3d(-0.05, 0.02, 0.0);
  p.end.velocity = Vector3d(0.2, 0, -0.1);
  PolyTrajectory traj;
  ASSERT_TRUE(solve_min_snap(p, &traj));
  const TrajectoryState s0 = traj.sample(0.0), s1 = traj.sample(traj.duration_s());
  expect_vec_near(s0.position, p.waypoints[0], 1e-9, "start position");
  expect_vec_near(s0.velocity, p.start.velocity, 1e-9, "start velocity");
  expect_vec_near(s0.acceleration, p.start.acceleration, 1e-9, "start acceleration");
  expect_vec_near(s0.jerk, p.start.jerk, 1e-9, "start jerk");
  expect_vec_near(s1.position, p.waypoints[2], 1e-9, "end position");
  expect_vec_near(s1.velocity, p.end.velocity, 1e-9, "end velocity");
  expect_vec_near(s1.acceleration, Vector3d::Zero(), 1e-9, "end acceleration");
  expect_vec_near(s1.jerk, Vector3d::Zero(), 1e-9, "end jerk");
  expect_vec_near(traj.sample(2.0).position, p.waypoints[1], 1e-9, "interior waypoint");
}

TEST(MinSnap, ContinuousAtKnotsAndSnapContinuityEmergesFromOptimality) {
  MinSnapProblem p;
  p.waypoints = {Vector3d(0, 0, 1), Vector3d(3, 1, 2), Vector3d(5, -2, 2), Vector3d(8, 0, 0.5)};
  p.durations_s = {2.5, 1.5, 3.0};
  PolyTrajectory traj;
  ASSERT_TRUE(solve_min_snap(p, &traj));
  for (int j = 1; j < traj.num_segments(); ++j) {
    for (int d = 0; d <= 3; ++d)  // constrained
      expect_vec_near(traj.segment_derivative(j - 1, 1.0, d), traj.segment_derivative(j, 0.0, d),
                      1e-8, "constrained derivative");
    for (int d = 4; d <= 6; ++d) {  // optimality conditions of the free knot derivatives
      const Vector3d a = traj.segment_derivative(j - 1, 1.0, d);
      const Vector3d b = traj.segment_derivative(j, 0.0, d);
      EXPECT_NEAR((a - b).norm(), 0.0, 1e-6 * (1.0 + a.norm())) << "knot " << j << " d " << d;
    }
  }
}

TEST(MinSnap, MovingAKnotDerivativeRaisesTheCost) {
  MinSnapProblem p;
  p.waypoints = {Vector3d(0, 0, 0), Vector3d(2, 2, 0), Vector3d(4, 0, 0)};
  p.durations_s = {2.0, 2.0};
  PolyTrajectory best;
  ASSERT_TRUE(solve_min_snap(p, &best));
  // Split into two independent problems with the knot velocity forced off its optimum.
  const TrajectoryState knot = best.sample(2.0);
  for (double dv : {-0.3, 0.3}) {
    MinSnapProblem a, b;
    a.waypoints = {p.waypoints[0], p.waypoints[1]};
    b.waypoints = {p.waypoints[1], p.waypoints[2]};
    a.durations_s = b.durations_s = {2.0};
    a.end = knot;
    a.end.velocity.x() += dv;
    b.start = a.end;
    PolyTrajectory ta, tb;
    ASSERT_TRUE(solve_min_snap(a, &ta));
    ASSERT_TRUE(solve_min_snap(b, &tb));
    EXPECT_GT(ta.snap_cost() + tb.snap_cost(), best.snap_cost() * (1.0 + 1e-6));
  }
}

TEST(MinSnap, LimitsAreRespectedAfterStretching) {
  MinSnapProblem p;
  p.waypoints = {Vector3d(0, 0, 2), Vector3d(10, 0, 2), Vector3d(10, 8, 3)};
  const TimeAllocation lim{1.2, 0.8, 0.5};
  PolyTrajectory traj;
  bool ok = false;
  ASSERT_TRUE(solve_min_snap_with_limits(p, lim, 10, &traj, &ok));
  EXPECT_TRUE(ok);
  double v, a;
  trajectory_peaks(traj, 512, &v, &a);
  EXPECT_LE(v, 1.2 * 1.01);
  EXPECT_LE(a, 0.8 * 1.02);
  EXPECT_GT(v, 0.5);  // and not absurdly slow
}

TEST(MinSnap, RejectsBadProblemsNamingTheField) {
  PolyTrajectory traj;
  MinSnapProblem p;
  p.waypoints = {Vector3d::Zero()};
  EXPECT_EQ(solve_min_snap(p, &traj).code(), StatusCode::kInvalidArgument);
  p.waypoints.push_back(Vector3d::Ones());
  p.durations_s = {0.0};
  const Status s = solve_min_snap(p, &traj);
  EXPECT_FALSE(s);
  EXPECT_NE(std::string(s.message()).find("durations_s[0]"), std::string::npos);
}

TEST(LandingPlan, FliesAboveTheSiteThenDescendsVertically) {
  LandingPlanner::Config c;
  TrajectoryState start;
  start.position = Vector3d(-3.0, 4.0, 2.5);
  start.velocity = Vector3d(0.4, 0.0, 0.0);
  const Vector3d site(5.0, -1.0, 0.3);
  LandingPlan plan;
  ASSERT_TRUE(plan_landing(c, start, site, &plan));
  EXPECT_TRUE(plan.limits_met);
  const Vector3d hover = site + Vector3d(0, 0, c.cruise_height_m);
  expect_vec_near(plan.hover_W, hover, 1e-12, "hover point");
  expect_vec_near(plan.sample(0.0).position, start.position, 1e-9, "start");
  expect_vec_near(plan.sample(0.0).velocity, start.velocity, 1e-9, "start velocity");
  const TrajectoryState above = plan.sample(plan.approach.duration_s());
  expect_vec_near(above.position, hover, 1e-9, "reaches the hover point");
  expect_vec_near(above.velocity, Vector3d::Zero(), 1e-9, "stops above the site");
  const TrajectoryState end = plan.sample(plan.duration_s());
  expect_vec_near(end.position, site, 1e-9, "lands on the site");
  expect_vec_near(end.velocity, Vector3d::Zero(), 1e-9, "touches down at rest");
  // Descent: x, y fixed, z never rises, speed within the descent limit.
  double prev_z = hover.z() + 1e-9;
  for (int k = 0; k <= 400; ++k) {
    const double t = plan.approach.duration_s() + plan.descent.duration_s() * k / 400.0;
    const TrajectoryState s = plan.sample(t);
    EXPECT_NEAR(s.position.x(), site.x(), 1e-9);
    EXPECT_NEAR(s.position.y(), site.y(), 1e-9);
    EXPECT_LE(s.position.z(), prev_z + 1e-9);
    EXPECT_LE(s.velocity.norm(), c.descent_speed_mps * 1.01);
    prev_z = s.position.z();
  }
  double v, a;
  trajectory_peaks(plan.approach, 256, &v, &a);
  EXPECT_LE(v, c.max_speed_mps * 1.01);
}

TEST(SnapSegment, EqualsTheMinSnapSolverOnOneSegment) {
  // Same boundary states, same time: the fixed-size closed form and the KKT solver agree.
  TrajectoryState start, end;
  start.position = Vector3d(1, 2, 3);
  start.velocity = Vector3d(0.5, -0.2, 0.1);
  start.acceleration = Vector3d(0.1, 0.3, -0.2);
  start.jerk = Vector3d(-0.05, 0.02, 0.0);
  end.position = Vector3d(4, 0, 2);
  end.velocity = Vector3d(0.2, 0, -0.1);
  MinSnapProblem p;
  p.waypoints = {start.position, end.position};
  p.durations_s = {2.5};
  p.start = start;
  p.end = end;
  PolyTrajectory traj;
  ASSERT_TRUE(solve_min_snap(p, &traj));
  const SnapSegment seg = solve_snap_segment(start, end, 2.5);
  for (double t : {0.0, 0.3, 1.1, 2.0, 2.5}) {
    const TrajectoryState a = traj.sample(t), b = seg.sample(t);
    expect_vec_near(b.position, a.position, 1e-8, "position");
    expect_vec_near(b.velocity, a.velocity, 1e-8, "velocity");
    expect_vec_near(b.acceleration, a.acceleration, 1e-8, "acceleration");
    expect_vec_near(b.jerk, a.jerk, 1e-7, "jerk");
  }
  expect_vec_near(seg.sample(99.0).position, end.position, 1e-9, "clamped past the end");
}

TEST(SnapSegment, PlannedTimeRespectsTheLimits) {
  TrajectoryState start, end;
  end.position = Vector3d(6, -3, 1);
  SnapSegment seg;
  bool met = false;
  ASSERT_TRUE(plan_snap_segment(start, end, {1.5, 1.0, 0.5}, &seg, &met));
  EXPECT_TRUE(met);
  double vmax = 0, amax = 0;
  for (int k = 0; k <= 400; ++k) {
    const TrajectoryState s = seg.sample(seg.duration_s * k / 400);
    vmax = std::max(vmax, s.velocity.norm());
    amax = std::max(amax, s.acceleration.norm());
  }
  EXPECT_LE(vmax, 1.5 * 1.01);
  EXPECT_LE(amax, 1.0 * 1.01);
  EXPECT_GT(vmax, 0.8);  // not absurdly slow
  // Zero distance still gives a valid (minimum-time) segment; non-finite input is refused.
  ASSERT_TRUE(plan_snap_segment(start, start, {1.5, 1.0, 0.5}, &seg, &met));
  EXPECT_NEAR(seg.duration_s, 0.5, 1e-12);
  end.position.x() = std::nan("");
  EXPECT_FALSE(plan_snap_segment(start, end, {1.5, 1.0, 0.5}, &seg, &met).is_ok());
}

}  // namespace
}  // namespace alight::kernels
