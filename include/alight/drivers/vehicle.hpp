// Vehicle: a point-mass quadrotor with a cascaded position controller, for flying missions
// closed loop in the simulator.
//
// ==Model== (world W, z up, g = 9.81 along -z)
//   position P      v_sp = v_ref + kp_pos (p_ref - p), |v_sp| <= max_speed_mps
//   velocity P      a_sp = a_ref + kp_vel (v_sp - v) + drag_per_s v_sp - d (the drag term
//                   is drag_feedforward: cruise holds v_sp in still air);
//                   |a_sp horizontal| <= max_accel_mps2, |a_sp.z| <= max_accel_mps2 (and
//                   a_sp.z >= -0.9 g, so the thrust always points up). d is a disturbance
//                   observer's estimate of the wind's push (accelerometer minus the still-air
//                   model, low-passed over disturbance_tau_s): the integral action, without
//                   an integral's slow creep after a step; exactly 0 in still air
//   thrust          f = a_sp + g z, its tilt from z clamped to max_tilt_deg (vertical kept,
//                   horizontal shrunk); the actual direction and magnitude follow f through
//                   first-order lags attitude_tau_s and thrust_tau_s
//   dynamics        a = thrust - g z - drag_per_s (v - wind); semi-implicit Euler, step_s
//   yaw             follows yaw_ref at up to yaw_rate_max_deg_s (shortest way round)
//   wind            wind_mean_mps + Ornstein-Uhlenbeck gusts per axis (std gust_std_mps,
//                   correlation time gust_tau_s; z gusts scaled by gust_vertical_scale)
//   attitude        body z along the actual thrust (minimal tilt from W z), then yaw about it
//   The controller sees the true state; flying on the odometry's estimate is the caller's.
// ==Odometry== the simulator's model (drivers/sim/simulator.cpp), run online: per sub-step a
//   random walk of the position (drift_m_per_sqrt_s per axis, z included) and of the yaw,
//   plus fresh white noise (position_noise_m, yaw_noise_deg). The yaw error rotates the true
//   attitude about W z. Odometry draws come from their own stream, so noise settings never
//   change the flight.
// ==Determinism== a given seed gives the same bytes on every rerun: own PRNG (sim::Rng), no
//   exp/pow (lags and the OU process use rational coefficients), built with
//   -ffp-contract=off. Sub-step times are integer nanoseconds (step_s rounded, >= 1 ns).
// ==Memory== no allocation after construction (step, advance_to, the poses).
// ==Ground== contact is the caller's: it checks between sub-steps and calls set_on_ground.
// ==Thread safety== none; one Vehicle per thread.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>

#include "alight/drivers/scenario.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

// What the position controller tracks, in W.
struct VehicleReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // feed-forward
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // feed-forward
  double yaw_rad = 0.0;
};

struct VehicleConfig {
  double max_speed_mps = 3.0;    // the velocity setpoint is clamped to this
  double max_accel_mps2 = 4.0;   // commanded acceleration limit, horizontal norm and vertical
  double max_tilt_deg = 30.0;    // clamped to [0, 89]
  double attitude_tau_s = 0.08;  // first-order lag of the thrust direction (tilt)
  double thrust_tau_s = 0.04;    // first-order lag of the thrust magnitude
  double drag_per_s = 0.3;       // linear drag on airspeed
  bool drag_feedforward = true;  // the controller adds drag_per_s * v_sp (still air)
  double kp_pos_per_s = 1.8;
  double kp_vel_per_s = 4.0;
  double disturbance_tau_s = 0.5;     // the disturbance observer's low-pass; <= 0: off
  double disturbance_max_mps2 = 3.0;  // bound of its estimate, per axis
  double yaw_rate_max_deg_s = 90.0;
  Eigen::Vector3d wind_mean_mps = Eigen::Vector3d::Zero();
  double gust_std_mps = 0.0;  // stationary std of the horizontal gusts, per axis
  double gust_tau_s = 2.0;    // correlation time
  double gust_vertical_scale = 0.3;
  OdometryNoise odometry;
  std::uint64_t seed = 1;
  double step_s = 0.005;  // integration sub-step
};

struct VehicleState {
  TimeNs stamp_ns = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();        // of the last sub-step
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();  // R_W_B
  double yaw_rad = 0.0;                                          // in [-pi, pi]
  double tilt_deg = 0.0;                                         // of the actual thrust from W z
  Eigen::Vector3d thrust_mps2 = Eigen::Vector3d(0, 0, 9.81);     // actual specific thrust, in W
  Eigen::Vector3d wind_mps = Eigen::Vector3d::Zero();            // mean + gust, last sub-step
};

class Vehicle {
 public:
  // Starts hovering (thrust = g, level, at rest) at position_W with yaw_rad at t0_ns.
  Vehicle(const VehicleConfig& config, const Eigen::Vector3d& position_W, double yaw_rad,
          TimeNs t0_ns);
  Vehicle(const Vehicle& other);
  Vehicle& operator=(const Vehicle& other);
  Vehicle(Vehicle&&) noexcept;
  Vehicle& operator=(Vehicle&&) noexcept;
  ~Vehicle();

  // One integration sub-step of config.step_s tracking `ref` (the caller loops sub-steps up
  // to the next camera frame and checks collisions between them).
  void step(const VehicleReference& ref);
  // Advances to t_ns in whole sub-steps (a remainder shorter than a step carries to the next
  // call); the reference is constant over the call. Earlier times do nothing.
  void advance_to(TimeNs t_ns, const VehicleReference& ref);

  const VehicleState& state() const { return state_; }
  const VehicleConfig& config() const { return config_; }
  TimeNs step_ns() const { return step_ns_; }
  // T_W_B from the attitude and position.
  Pose true_pose() const;
  // With the odometry's drift and white noise (seeded, deterministic).
  Pose odometry_pose() const;
  // Puts the vehicle at rest on the ground at height ground_z_m: zero velocity and
  // acceleration, level, thrust = g (so a climbing reference lifts off at once), and the
  // disturbance estimate cleared (a resting accelerometer says nothing of the wind). Yaw, wind
  // and odometry error are kept.
  void set_on_ground(double ground_z_m);

 private:
  struct Noise;  // the PRNG streams and their processes (drivers/sim/vehicle.cpp)

  void update_attitude();

  VehicleConfig config_;
  VehicleState state_;
  std::unique_ptr<Noise> noise_;
  TimeNs step_ns_ = 0;
  double dt_ = 0.0;
  double attitude_alpha_ = 1.0, thrust_alpha_ = 1.0;  // per-step lag gains dt / (tau + dt)
  double disturbance_alpha_ = 0.0;
  double tan_max_tilt_ = 0.0;
  Eigen::Vector3d thrust_dir_ = Eigen::Vector3d::UnitZ();  // unit, actual
  double thrust_norm_ = 0.0;                               // actual, m/s^2
  Eigen::Vector3d disturbance_ = Eigen::Vector3d::Zero();  // the observer's estimate, m/s^2
};

}  // namespace alight::drivers
