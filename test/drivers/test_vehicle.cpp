// Vehicle: the closed-loop quadrotor model's step response, limits, gusts, odometry and
// determinism.
#include "alight/drivers/vehicle.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <numbers>

#include "alight/engine/alloc_counter.hpp"

namespace alight::drivers {
namespace {

constexpr TimeNs kT0 = 5 * kNsPerSec;

VehicleReference hover_at(const Eigen::Vector3d& p, double yaw = 0.0) {
  VehicleReference r;
  r.position = p;
  r.yaw_rad = yaw;
  return r;
}

// Flies `seconds` of sub-steps with the reference ref_at(t since start), calling each(v) after
// every sub-step.
void fly(Vehicle& v, double seconds, const std::function<VehicleReference(double)>& ref_at,
         const std::function<void(const Vehicle&)>& each = nullptr) {
  const TimeNs start = v.state().stamp_ns;
  const TimeNs end = start + static_cast<TimeNs>(std::llround(seconds * 1e9));
  while (v.state().stamp_ns + v.step_ns() <= end) {
    v.step(ref_at(static_cast<double>(v.state().stamp_ns - start) * 1e-9));
    if (each) each(v);
  }
}

struct StepResponse {
  double settle_s = 1e9;   // after this the error stays under the band for good
  double overshoot = 0.0;  // past the target, as a fraction of the step
  double max_speed = 0.0;  // sampled every sub-step
  double max_tilt_deg = 0.0;
};

// A step of `step` from rest at `start`; settling band 2 cm.
StepResponse step_response(const VehicleConfig& cfg, const Eigen::Vector3d& start,
                           const Eigen::Vector3d& step, double seconds) {
  Vehicle v(cfg, start, 0.0, kT0);
  const Eigen::Vector3d target = start + step;
  const Eigen::Vector3d axis = step.normalized();
  StepResponse r;
  fly(
      v, seconds, [&](double) { return hover_at(target); },
      [&](const Vehicle& veh) {
        const VehicleState& s = veh.state();
        const double t = static_cast<double>(s.stamp_ns - kT0) * 1e-9;
        r.overshoot = std::max(r.overshoot, (s.position - target).dot(axis) / step.norm());
        r.max_speed = std::max(r.max_speed, s.velocity.norm());
        r.max_tilt_deg = std::max(r.max_tilt_deg, s.tilt_deg);
        if ((s.position - target).norm() > 0.02)
          r.settle_s = 1e9;
        else if (r.settle_s == 1e9)
          r.settle_s = t;
      });
  return r;
}

TEST(Vehicle, HoverHoldsPositionWithoutWind) {
  const Eigen::Vector3d p(1.0, -2.0, 2.5);
  Vehicle v(VehicleConfig{}, p, 0.3, kT0);
  double max_err = 0.0;
  fly(
      v, 5.0, [&](double) { return hover_at(p, 0.3); },
      [&](const Vehicle& veh) { max_err = std::max(max_err, (veh.state().position - p).norm()); });
  EXPECT_LT(max_err, 0.02);
  EXPECT_EQ(v.state().stamp_ns, kT0 + 5 * kNsPerSec);
  EXPECT_NEAR(v.state().tilt_deg, 0.0, 1e-9);
  EXPECT_NEAR(v.state().yaw_rad, 0.3, 1e-12);
}

TEST(Vehicle, HorizontalStepSettlesWithoutOvershoot) {
  VehicleConfig cfg;
  const StepResponse r =
      step_response(cfg, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(2.0, 0, 0), 8.0);
  std::printf(
      "[ vehicle  ] 2 m horizontal step: settles (2 cm) %.2f s, overshoot %.1f %%, "
      "max speed %.3f m/s, max tilt %.1f deg\n",
      r.settle_s, 100 * r.overshoot, r.max_speed, r.max_tilt_deg);
  EXPECT_LT(r.settle_s, 3.5);
  EXPECT_LT(r.overshoot, 0.20);
  EXPECT_LE(r.max_speed, cfg.max_speed_mps);
  EXPECT_LE(r.max_tilt_deg, cfg.max_tilt_deg);
}

TEST(Vehicle, LongStepCruisesAtMaxSpeed) {
  // max_speed clamps the setpoint; the tilt lag lets the speed itself pass it by a hair as the
  // acceleration ends (0.2 % here), hence the 1 % margin.
  VehicleConfig cfg;
  const StepResponse r =
      step_response(cfg, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(6.0, -6.0, 1.0), 10.0);
  std::printf(
      "[ vehicle  ] 8.5 m step: settles (2 cm) %.2f s, overshoot %.1f %%, "
      "max speed %.4f m/s\n",
      r.settle_s, 100 * r.overshoot, r.max_speed);
  EXPECT_LE(r.max_speed, 1.01 * cfg.max_speed_mps);
  EXPECT_GE(r.max_speed, 0.99 * cfg.max_speed_mps);  // drag is compensated at cruise
  EXPECT_LT(r.settle_s, 6.0);
  EXPECT_LT(r.overshoot, 0.05);
}

TEST(Vehicle, VerticalStepSettles) {
  VehicleConfig cfg;
  for (const double dz : {2.0, -2.0}) {
    const StepResponse r =
        step_response(cfg, Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(0, 0, dz), 8.0);
    std::printf(
        "[ vehicle  ] %+.0f m vertical step: settles (2 cm) %.2f s, overshoot %.1f %%, "
        "max speed %.3f m/s\n",
        dz, r.settle_s, 100 * r.overshoot, r.max_speed);
    EXPECT_LT(r.settle_s, 3.5) << dz;
    EXPECT_LT(r.overshoot, 0.20) << dz;
    EXPECT_LE(r.max_speed, cfg.max_speed_mps) << dz;
  }
}

TEST(Vehicle, TiltNeverExceedsLimitUnderLargeStep) {
  // Acceleration and speed limits raised so the tilt clamp is what binds.
  VehicleConfig cfg;
  cfg.max_accel_mps2 = 30.0;
  cfg.max_speed_mps = 15.0;
  cfg.max_tilt_deg = 25.0;
  const StepResponse r =
      step_response(cfg, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(-20.0, 15.0, 0), 10.0);
  std::printf("[ vehicle  ] 25 m step, tilt limit 25 deg: max tilt %.4f deg\n", r.max_tilt_deg);
  EXPECT_LE(r.max_tilt_deg, cfg.max_tilt_deg + 1e-9);
  EXPECT_GT(r.max_tilt_deg, cfg.max_tilt_deg - 0.5);  // the clamp was reached
}

TEST(Vehicle, TracksMovingReferenceWithFeedForward) {
  // A 1 m/s line along a diagonal, climbing slowly, with yaw along the path.
  const Eigen::Vector3d p0(0, 0, 2), dir = Eigen::Vector3d(1, 1, 0.2).normalized();
  const double yaw = std::atan2(dir.y(), dir.x());
  Vehicle v(VehicleConfig{}, p0, yaw, kT0);
  auto ref_at = [&](double t) {
    VehicleReference r = hover_at(p0 + t * dir, yaw);
    r.velocity = dir;
    return r;
  };
  double max_err = 0.0;
  fly(v, 12.0, ref_at, [&](const Vehicle& veh) {
    const double t = static_cast<double>(veh.state().stamp_ns - kT0) * 1e-9;
    if (t > 4.0) max_err = std::max(max_err, (veh.state().position - ref_at(t).position).norm());
  });
  std::printf("[ vehicle  ] 1 m/s line: error after 4 s %.4f m\n", max_err);
  EXPECT_LT(max_err, 0.05);
}

TEST(Vehicle, MeanWindIsRejected) {
  VehicleConfig cfg;
  cfg.wind_mean_mps = Eigen::Vector3d(4.0, -2.0, 0.0);
  const Eigen::Vector3d p(0, 0, 2);
  Vehicle v(cfg, p, 0.0, kT0);
  fly(v, 10.0, [&](double) { return hover_at(p); });
  EXPECT_LT((v.state().position - p).norm(), 0.01);
  EXPECT_GT(v.state().tilt_deg, 1.0);  // leaning into the wind
  // And a step in that wind settles as in still air.
  const StepResponse r =
      step_response(cfg, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(0, 2.0, 0), 8.0);
  EXPECT_LT(r.overshoot, 0.20);
  EXPECT_LT(r.settle_s, 4.0);
  // Without the disturbance observer the wind pushes it off by drag w / (kp_pos (kp_vel + drag))
  // (the drag feed-forward acts on the setpoint, so it stiffens the loop by drag).
  cfg.disturbance_tau_s = 0.0;
  Vehicle w(cfg, p, 0.0, kT0);
  fly(w, 10.0, [&](double) { return hover_at(p); });
  const double offset = 0.3 * std::sqrt(20.0) / (1.8 * (4.0 + 0.3));
  EXPECT_NEAR((w.state().position - p).norm(), offset, 0.002);
}

TEST(Vehicle, GustsKeepHoverNearPoint) {
  VehicleConfig cfg;
  cfg.gust_std_mps = 1.0;
  const Eigen::Vector3d p(3, 4, 2);
  double worst = 0.0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    cfg.seed = seed;
    Vehicle v(cfg, p, 0.0, kT0);
    double max_err = 0.0, sum_g2 = 0.0;
    int n = 0;
    fly(
        v, 60.0, [&](double) { return hover_at(p); },
        [&](const Vehicle& veh) {
          max_err = std::max(max_err, (veh.state().position - p).norm());
          sum_g2 += veh.state().wind_mps.head<2>().squaredNorm();
          ++n;
        });
    const double gust_rms = std::sqrt(sum_g2 / (2 * n));
    std::printf("[ vehicle  ] gusts 1 m/s seed %d: max excursion %.3f m, gust rms %.2f m/s\n",
                static_cast<int>(seed), max_err, gust_rms);
    EXPECT_GT(gust_rms, 0.5);  // the gusts blow
    EXPECT_LT(gust_rms, 1.5);
    worst = std::max(worst, max_err);
  }
  EXPECT_LT(worst, 0.5);
  EXPECT_GT(worst, 0.005);  // and they move it
}

std::vector<double> state_bytes(const Vehicle& v) {
  const VehicleState& s = v.state();
  const Pose o = v.odometry_pose();
  std::vector<double> out;
  for (int i = 0; i < 3; ++i)
    out.insert(out.end(), {s.position[i], s.velocity[i], s.acceleration[i], s.wind_mps[i],
                           o.T_W_B.translation()[i]});
  out.insert(out.end(), {s.attitude.w(), s.attitude.x(), s.attitude.y(), s.attitude.z()});
  return out;
}

TEST(Vehicle, SameSeedSameStatesDifferentSeedDiffers) {
  VehicleConfig cfg;
  cfg.gust_std_mps = 1.0;
  cfg.odometry = {0.01, 0.5, 0.05, 0.2};
  cfg.seed = 42;
  VehicleConfig other = cfg;
  other.seed = 43;
  const Eigen::Vector3d p(0, 0, 2);
  Vehicle a(cfg, p, 0.0, kT0), b(cfg, p, 0.0, kT0), c(other, p, 0.0, kT0);
  auto ref_at = [&](double t) { return hover_at(p + Eigen::Vector3d(std::sin(t), 0, 0), t); };
  bool differs = false;
  fly(a, 10.0, ref_at);
  fly(b, 10.0, ref_at);
  fly(c, 10.0, ref_at);
  const auto sa = state_bytes(a), sb = state_bytes(b), sc = state_bytes(c);
  ASSERT_EQ(sa.size(), sb.size());
  EXPECT_EQ(0, std::memcmp(sa.data(), sb.data(), sa.size() * sizeof(double)));
  for (std::size_t i = 0; i < sa.size(); ++i) differs |= sa[i] != sc[i];
  EXPECT_TRUE(differs);
  // Both streams follow the seed: the gusts (the flight) and the odometry's error.
  EXPECT_NE(a.state().wind_mps, c.state().wind_mps);
  EXPECT_NE(a.state().position, c.state().position);
  const Eigen::Vector3d odo_err_a = a.odometry_pose().T_W_B.translation() - a.state().position;
  const Eigen::Vector3d odo_err_c = c.odometry_pose().T_W_B.translation() - c.state().position;
  EXPECT_GT((odo_err_a - odo_err_c).norm(), 1e-4);
  // A copy continues identically.
  Vehicle d = a;
  fly(a, 1.0, ref_at);
  fly(d, 1.0, ref_at);
  const auto sa2 = state_bytes(a), sd = state_bytes(d);
  EXPECT_EQ(0, std::memcmp(sa2.data(), sd.data(), sa2.size() * sizeof(double)));
}

TEST(Vehicle, OdometryNoiseDoesNotChangeTheFlight) {
  VehicleConfig cfg;
  cfg.gust_std_mps = 0.5;
  VehicleConfig noisy = cfg;
  noisy.odometry = {0.02, 1.0, 0.1, 0.5};
  const Eigen::Vector3d p(0, 0, 2);
  Vehicle a(cfg, p, 0.0, kT0), b(noisy, p, 0.0, kT0);
  fly(a, 5.0, [&](double) { return hover_at(p); });
  fly(b, 5.0, [&](double) { return hover_at(p); });
  EXPECT_EQ(a.state().position, b.state().position);
  EXPECT_NE(a.odometry_pose().T_W_B.translation(), b.odometry_pose().T_W_B.translation());
}

TEST(Vehicle, OdometryDriftGrowsLikeSqrtTime) {
  VehicleConfig cfg;
  cfg.odometry.drift_m_per_sqrt_s = 0.05;
  cfg.odometry.yaw_drift_deg_per_s = 0.5;
  const Eigen::Vector3d p(0, 0, 2);
  constexpr int kSeeds = 24;
  // Mean squared error per axis at 4 s and 16 s over seeds: expected drift^2 * t.
  double sq4 = 0, sq16 = 0, yaw_sq16 = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    cfg.seed = static_cast<std::uint64_t>(seed);
    Vehicle v(cfg, p, 0.0, kT0);
    auto err = [&]() -> Eigen::Vector3d {
      return v.odometry_pose().T_W_B.translation() - v.true_pose().T_W_B.translation();
    };
    fly(v, 4.0, [&](double) { return hover_at(p); });
    sq4 += err().squaredNorm() / 3;
    fly(v, 12.0, [&](double) { return hover_at(p); });
    sq16 += err().squaredNorm() / 3;
    const Eigen::Matrix3d dR =
        v.odometry_pose().T_W_B.linear() * v.true_pose().T_W_B.linear().transpose();
    const double dyaw = std::atan2(dR(1, 0), dR(0, 0));
    yaw_sq16 += dyaw * dyaw;
  }
  const double rms4 = std::sqrt(sq4 / kSeeds), rms16 = std::sqrt(sq16 / kSeeds);
  const double yaw_rms16 = std::sqrt(yaw_sq16 / kSeeds) * 180.0 / std::numbers::pi;
  std::printf(
      "[ vehicle  ] drift 0.05 m/sqrt(s): rms per axis %.3f m at 4 s (expect 0.100), "
      "%.3f m at 16 s (expect 0.200); yaw %.2f deg at 16 s (expect 2.00)\n",
      rms4, rms16, yaw_rms16);
  EXPECT_GT(rms4, 0.5 * 0.1);
  EXPECT_LT(rms4, 1.5 * 0.1);
  EXPECT_GT(rms16, 0.5 * 0.2);
  EXPECT_LT(rms16, 1.5 * 0.2);
  EXPECT_GT(yaw_rms16, 0.5 * 2.0);
  EXPECT_LT(yaw_rms16, 1.5 * 2.0);
}

TEST(Vehicle, OdometryWhiteNoiseHasConfiguredSpread) {
  VehicleConfig cfg;
  cfg.odometry.position_noise_m = 0.03;
  const Eigen::Vector3d p(0, 0, 2);
  Vehicle v(cfg, p, 0.0, kT0);
  double sq = 0;
  int n = 0;
  fly(
      v, 10.0, [&](double) { return hover_at(p); },
      [&](const Vehicle& veh) {
        sq += (veh.odometry_pose().T_W_B.translation() - veh.state().position).squaredNorm() / 3;
        ++n;
      });
  EXPECT_NEAR(std::sqrt(sq / n), 0.03, 0.003);
}

TEST(Vehicle, OdometryIsExactWithoutNoise) {
  VehicleConfig cfg;
  cfg.gust_std_mps = 1.0;
  const Eigen::Vector3d p(1, 2, 3);
  Vehicle v(cfg, p, 0.5, kT0);
  fly(
      v, 3.0, [&](double t) { return hover_at(p + Eigen::Vector3d(t, 0, 0), 1.0); },
      [&](const Vehicle& veh) {
        const Pose o = veh.odometry_pose(), t = veh.true_pose();
        ASSERT_EQ(o.stamp_ns, t.stamp_ns);
        ASSERT_EQ(o.T_W_B.matrix(), t.T_W_B.matrix());
      });
}

TEST(Vehicle, TruePoseIsAttitudeAndPosition) {
  VehicleConfig cfg;
  Vehicle v(cfg, Eigen::Vector3d(0, 0, 2), 0.7, kT0);
  fly(v, 0.5, [&](double) { return hover_at(Eigen::Vector3d(5, 0, 2), 0.7); });
  const Pose t = v.true_pose();
  const Eigen::Vector3d body_z = t.T_W_B.linear().col(2);
  EXPECT_NEAR(body_z.dot(v.state().thrust_mps2.normalized()), 1.0, 1e-12);
  EXPECT_NEAR(std::acos(body_z.z()) * 180.0 / std::numbers::pi, v.state().tilt_deg, 1e-6);
  EXPECT_GT(body_z.x(), 0.1);  // leaning towards +x to accelerate there
  EXPECT_EQ(t.T_W_B.translation(), v.state().position);
  EXPECT_EQ(t.stamp_ns, v.state().stamp_ns);
}

TEST(Vehicle, YawIsRateLimitedTheShortWayRound) {
  VehicleConfig cfg;
  cfg.yaw_rate_max_deg_s = 90.0;
  const Eigen::Vector3d p(0, 0, 2);
  Vehicle v(cfg, p, 3.0, kT0);
  // From 3.0 rad to -3.0 rad: 0.283 rad through +-pi, not 6 rad the long way.
  const double target = -3.0;
  const double way = 2 * std::numbers::pi - 6.0;
  fly(v, 0.1, [&](double) { return hover_at(p, target); });
  EXPECT_NEAR(std::remainder(v.state().yaw_rad - 3.0, 2 * std::numbers::pi),
              0.1 * std::numbers::pi / 2, 1e-9);
  fly(v, way / (std::numbers::pi / 2), [&](double) { return hover_at(p, target); });
  EXPECT_NEAR(v.state().yaw_rad, target, 1e-9);
}

TEST(Vehicle, AdvanceToStepsWholeSubStepsAndCarriesTheRemainder) {
  VehicleConfig cfg;
  cfg.step_s = 0.005;
  const Eigen::Vector3d p(0, 0, 2);
  const VehicleReference ref = hover_at(Eigen::Vector3d(1, 0, 2));
  Vehicle a(cfg, p, 0.0, kT0), b(cfg, p, 0.0, kT0);
  ASSERT_EQ(a.step_ns(), 5 * kNsPerMs);
  a.advance_to(kT0 + 12 * kNsPerMs, ref);  // two steps, 2 ms carried
  EXPECT_EQ(a.state().stamp_ns, kT0 + 10 * kNsPerMs);
  a.advance_to(kT0 + 15 * kNsPerMs, ref);  // the carried 2 ms + 3 ms make one more
  EXPECT_EQ(a.state().stamp_ns, kT0 + 15 * kNsPerMs);
  a.advance_to(kT0, ref);  // the past: nothing
  EXPECT_EQ(a.state().stamp_ns, kT0 + 15 * kNsPerMs);
  for (int i = 0; i < 3; ++i) b.step(ref);
  EXPECT_EQ(a.state().position, b.state().position);
  EXPECT_EQ(a.state().velocity, b.state().velocity);
}

TEST(Vehicle, SetOnGroundRestsLevelAndLiftsOff) {
  VehicleConfig cfg;
  Vehicle v(cfg, Eigen::Vector3d(0, 0, 1), 0.4, kT0);
  // Descend into the ground at z = 0.2 with a sideways reference, handling contact as a caller.
  int contacts = 0;
  const VehicleReference below = hover_at(Eigen::Vector3d(1, 0, -1), 0.4);
  for (int i = 0; i < 600; ++i) {
    v.step(below);
    if (v.state().position.z() < 0.2) {
      v.set_on_ground(0.2);
      ++contacts;
    }
  }
  ASSERT_GT(contacts, 0);
  v.set_on_ground(0.2);
  const VehicleState& s = v.state();
  EXPECT_EQ(s.position.z(), 0.2);
  EXPECT_EQ(s.velocity, Eigen::Vector3d::Zero());
  EXPECT_EQ(s.acceleration, Eigen::Vector3d::Zero());
  EXPECT_EQ(s.tilt_deg, 0.0);
  EXPECT_NEAR(s.yaw_rad, 0.4, 1e-12);
  const Eigen::Matrix3d R = v.true_pose().T_W_B.linear();
  EXPECT_NEAR((R.col(2) - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
  // Take-off: a reference above climbs at once.
  const Eigen::Vector3d above = s.position + Eigen::Vector3d(0, 0, 1);
  v.step(hover_at(above, 0.4));
  EXPECT_GT(v.state().velocity.z(), 0.0);
  fly(v, 4.0, [&](double) { return hover_at(above, 0.4); });
  EXPECT_LT((v.state().position - above).norm(), 0.02);
}

TEST(Vehicle, StepDoesNotAllocate) {
  if (!engine::alloc_counter_available()) GTEST_SKIP() << "alloc counter not linked";
  VehicleConfig cfg;
  cfg.gust_std_mps = 1.0;
  cfg.odometry = {0.01, 0.5, 0.05, 0.2};
  Vehicle v(cfg, Eigen::Vector3d(0, 0, 2), 0.0, kT0);
  const VehicleReference ref = hover_at(Eigen::Vector3d(2, 1, 3), 1.0);
  const std::uint64_t before = engine::alloc_total();
  for (int i = 0; i < 200; ++i) v.step(ref);
  v.advance_to(v.state().stamp_ns + kNsPerSec, ref);
  const Pose a = v.true_pose(), b = v.odometry_pose();
  EXPECT_EQ(engine::alloc_total(), before);
  EXPECT_NE(a.T_W_B.matrix(), b.T_W_B.matrix());
}

}  // namespace
}  // namespace alight::drivers
