#include "alight/drivers/vehicle.hpp"

#include <algorithm>
#include <cmath>

#include "noise.hpp"

namespace alight::drivers {
namespace {

constexpr double kGravity = 9.81;
constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kDegToRad = kPi / 180.0;
// The lowest vertical thrust the controller commands, as a fraction of g: the thrust then
// always points up, so its tilt is well defined.
constexpr double kMinThrustFraction = 0.1;

// Gain of a first-order lag over one step: backward Euler, stable for any tau >= 0, and
// rational, so no exp() in the result (tau = 0 follows at once).
double lag_alpha(double tau_s, double dt_s) {
  return dt_s / (std::max(0.0, tau_s) + dt_s);
}

// [-pi, pi]; std::remainder is exact.
double wrap_pi(double a) {
  return std::remainder(a, kTwoPi);
}

}  // namespace

// Two independent streams: the gusts move the vehicle, the odometry only reports it, so the
// odometry settings never change the flight and vice versa.
struct Vehicle::Noise {
  explicit Noise(std::uint64_t seed)
      : gust_rng(sim::mix64(seed ^ 0x6a09e667f3bcc908ULL)),
        odometry_rng(sim::mix64(seed ^ 0xbb67ae8584caa73bULL)) {}
  sim::Rng gust_rng;
  sim::Rng odometry_rng;
  // OU gusts, discretised as g' = phi g + scale n with phi = tau / (tau + dt): its stationary
  // std is exactly gust_std (scale = std sqrt(1 - phi^2)) at any step.
  double gust_phi = 0.0;
  Eigen::Vector3d gust_scale = Eigen::Vector3d::Zero();
  Eigen::Vector3d gust = Eigen::Vector3d::Zero();
  Eigen::Vector3d drift = Eigen::Vector3d::Zero();
  Eigen::Vector3d white = Eigen::Vector3d::Zero();  // already scaled, metres
  double yaw_drift = 0.0, yaw_white = 0.0;          // radians
  double drift_step = 0.0, yaw_drift_step = 0.0;    // std per sub-step

  void draw_white(const OdometryNoise& on) {
    for (int c = 0; c < 3; ++c) white[c] = on.position_noise_m * odometry_rng.normal();
    yaw_white = on.yaw_noise_deg * kDegToRad * odometry_rng.normal();
  }
};

Vehicle::Vehicle(const VehicleConfig& config, const Eigen::Vector3d& position_W, double yaw_rad,
                 TimeNs t0_ns)
    : config_(config), noise_(std::make_unique<Noise>(config.seed)) {
  config_.max_speed_mps = std::max(0.0, config_.max_speed_mps);
  config_.max_accel_mps2 = std::max(0.0, config_.max_accel_mps2);
  config_.max_tilt_deg = std::clamp(config_.max_tilt_deg, 0.0, 89.0);
  config_.disturbance_max_mps2 = std::max(0.0, config_.disturbance_max_mps2);
  config_.yaw_rate_max_deg_s = std::max(0.0, config_.yaw_rate_max_deg_s);
  step_ns_ = std::max<TimeNs>(1, std::llround(config_.step_s * 1e9));
  dt_ = static_cast<double>(step_ns_) * 1e-9;
  attitude_alpha_ = lag_alpha(config_.attitude_tau_s, dt_);
  thrust_alpha_ = lag_alpha(config_.thrust_tau_s, dt_);
  disturbance_alpha_ =
      config_.disturbance_tau_s > 0 ? lag_alpha(config_.disturbance_tau_s, dt_) : 0.0;
  tan_max_tilt_ = std::tan(config_.max_tilt_deg * kDegToRad);
  thrust_dir_ = Eigen::Vector3d::UnitZ();
  thrust_norm_ = kGravity;

  Noise& n = *noise_;
  n.gust_phi = config_.gust_tau_s > 0 ? config_.gust_tau_s / (config_.gust_tau_s + dt_) : 0.0;
  const double gust_std = std::max(0.0, config_.gust_std_mps);
  const double s = gust_std * std::sqrt(1.0 - n.gust_phi * n.gust_phi);
  n.gust_scale = Eigen::Vector3d(s, s, s * config_.gust_vertical_scale);
  // Start in the stationary distribution, so the gusts' statistics do not depend on time.
  for (int c = 0; c < 2; ++c) n.gust[c] = gust_std * n.gust_rng.normal();
  n.gust[2] = gust_std * config_.gust_vertical_scale * n.gust_rng.normal();
  const double sqrt_dt = std::sqrt(dt_);
  n.drift_step = config_.odometry.drift_m_per_sqrt_s * sqrt_dt;
  n.yaw_drift_step = config_.odometry.yaw_drift_deg_per_s * kDegToRad * sqrt_dt;
  n.draw_white(config_.odometry);

  state_.stamp_ns = t0_ns;
  state_.position = position_W;
  state_.yaw_rad = wrap_pi(yaw_rad);
  state_.wind_mps = config_.wind_mean_mps + n.gust;
  update_attitude();
}

Vehicle::Vehicle(const Vehicle& o)
    : config_(o.config_),
      state_(o.state_),
      noise_(std::make_unique<Noise>(*o.noise_)),
      step_ns_(o.step_ns_),
      dt_(o.dt_),
      attitude_alpha_(o.attitude_alpha_),
      thrust_alpha_(o.thrust_alpha_),
      disturbance_alpha_(o.disturbance_alpha_),
      tan_max_tilt_(o.tan_max_tilt_),
      thrust_dir_(o.thrust_dir_),
      thrust_norm_(o.thrust_norm_),
      disturbance_(o.disturbance_) {}

Vehicle& Vehicle::operator=(const Vehicle& o) {
  if (this != &o) *this = Vehicle(o);
  return *this;
}

Vehicle::Vehicle(Vehicle&&) noexcept = default;
Vehicle& Vehicle::operator=(Vehicle&&) noexcept = default;
Vehicle::~Vehicle() = default;

void Vehicle::step(const VehicleReference& ref) {
  Noise& n = *noise_;
  const VehicleConfig& c = config_;
  const double dt = dt_;

  // Wind: mean + OU gusts.
  for (int i = 0; i < 3; ++i)
    n.gust[i] = n.gust_phi * n.gust[i] + n.gust_scale[i] * n.gust_rng.normal();
  const Eigen::Vector3d wind = c.wind_mean_mps + n.gust;

  // Position P -> velocity setpoint, clamped in norm.
  const Eigen::Vector3d p = state_.position, v = state_.velocity;
  Eigen::Vector3d v_sp = ref.velocity + c.kp_pos_per_s * (ref.position - p);
  const double v_sp2 = v_sp.squaredNorm();
  if (v_sp2 > c.max_speed_mps * c.max_speed_mps) v_sp *= c.max_speed_mps / std::sqrt(v_sp2);

  // Velocity P, plus the nominal drag at the setpoint and minus the estimated disturbance;
  // horizontal norm and vertical clamped apart, so a full-speed traverse keeps its height
  // authority.
  Eigen::Vector3d a_sp = ref.acceleration + c.kp_vel_per_s * (v_sp - v) - disturbance_;
  if (c.drag_feedforward) a_sp += c.drag_per_s * v_sp;
  const double a_h2 = a_sp.x() * a_sp.x() + a_sp.y() * a_sp.y();
  if (a_h2 > c.max_accel_mps2 * c.max_accel_mps2) {
    const double k = c.max_accel_mps2 / std::sqrt(a_h2);
    a_sp.x() *= k;
    a_sp.y() *= k;
  }
  const double a_z_lo = std::max(-c.max_accel_mps2, (kMinThrustFraction - 1.0) * kGravity);
  a_sp.z() = std::clamp(a_sp.z(), a_z_lo, c.max_accel_mps2);

  // Desired thrust, tilt clamped by shrinking the horizontal part (the height holds).
  Eigen::Vector3d f = a_sp;
  f.z() += kGravity;  // >= kMinThrustFraction g > 0
  const double f_h = std::sqrt(f.x() * f.x() + f.y() * f.y());
  const double f_h_max = f.z() * tan_max_tilt_;
  if (f_h > f_h_max) {
    const double k = f_h_max / f_h;
    f.x() *= k;
    f.y() *= k;
  }
  const double f_norm = f.norm();

  // Actual thrust: direction and magnitude lag the desired. Both unit vectors lie in the
  // convex tilt cone, so their blend does too: the tilt never exceeds max_tilt.
  thrust_dir_ += attitude_alpha_ * (f / f_norm - thrust_dir_);
  thrust_dir_.normalize();
  thrust_norm_ += thrust_alpha_ * (f_norm - thrust_norm_);
  const Eigen::Vector3d thrust = thrust_norm_ * thrust_dir_;

  Eigen::Vector3d acc = thrust - c.drag_per_s * (v - wind);
  acc.z() -= kGravity;
  // Disturbance observer: what the accelerometer saw beyond the still-air model (thrust,
  // gravity, drag on ground speed) is the wind's push, low-passed. It acts as the integral
  // term does, without an integral's slow tail after a step, and is exactly zero in still air.
  if (disturbance_alpha_ > 0) {
    Eigen::Vector3d model = thrust - c.drag_per_s * v;
    model.z() -= kGravity;
    const double lim = c.disturbance_max_mps2;
    for (int i = 0; i < 3; ++i)
      disturbance_[i] =
          std::clamp(disturbance_[i] + disturbance_alpha_ * ((acc[i] - model[i]) - disturbance_[i]),
                     -lim, lim);
  }
  // Semi-implicit Euler: the new velocity moves the position.
  state_.velocity = v + acc * dt;
  state_.position = p + state_.velocity * dt;
  state_.acceleration = acc;
  state_.thrust_mps2 = thrust;
  state_.wind_mps = wind;

  const double max_dyaw = c.yaw_rate_max_deg_s * kDegToRad * dt;
  const double dyaw = std::clamp(wrap_pi(ref.yaw_rad - state_.yaw_rad), -max_dyaw, max_dyaw);
  state_.yaw_rad = wrap_pi(state_.yaw_rad + dyaw);
  state_.stamp_ns += step_ns_;
  update_attitude();

  // Odometry error, as the simulator's scripted flight: random walk + white noise.
  for (int i = 0; i < 3; ++i) n.drift[i] += n.drift_step * n.odometry_rng.normal();
  n.yaw_drift += n.yaw_drift_step * n.odometry_rng.normal();
  n.draw_white(c.odometry);
}

void Vehicle::advance_to(TimeNs t_ns, const VehicleReference& ref) {
  while (t_ns - state_.stamp_ns >= step_ns_) step(ref);
}

void Vehicle::update_attitude() {
  // The minimal rotation taking W z to the thrust: axis z x n, angle acos(n.z), as the
  // half-angle quaternion (1 + n.z, z x n) normalised; then the yaw about body z.
  const Eigen::Vector3d& d = thrust_dir_;
  Eigen::Quaterniond tilt(1.0 + d.z(), -d.y(), d.x(), 0.0);
  tilt.normalize();
  const double h = 0.5 * state_.yaw_rad;
  const Eigen::Quaterniond yaw(std::cos(h), 0.0, 0.0, std::sin(h));
  state_.attitude = tilt * yaw;
  state_.tilt_deg = std::atan2(std::sqrt(d.x() * d.x() + d.y() * d.y()), d.z()) * (180.0 / kPi);
}

Pose Vehicle::true_pose() const {
  Pose pose;
  pose.stamp_ns = state_.stamp_ns;
  pose.T_W_B.linear() = state_.attitude.toRotationMatrix();
  pose.T_W_B.translation() = state_.position;
  return pose;
}

Pose Vehicle::odometry_pose() const {
  const Noise& n = *noise_;
  Pose pose;
  pose.stamp_ns = state_.stamp_ns;
  const Eigen::Quaterniond yaw_error(
      Eigen::AngleAxisd(n.yaw_drift + n.yaw_white, Eigen::Vector3d::UnitZ()));
  pose.T_W_B.linear() = (yaw_error * state_.attitude).toRotationMatrix();
  pose.T_W_B.translation() = state_.position + n.drift + n.white;
  return pose;
}

void Vehicle::set_on_ground(double ground_z_m) {
  state_.position.z() = ground_z_m;
  state_.velocity.setZero();
  state_.acceleration.setZero();
  thrust_dir_ = Eigen::Vector3d::UnitZ();
  thrust_norm_ = kGravity;
  state_.thrust_mps2 = Eigen::Vector3d(0.0, 0.0, kGravity);
  disturbance_.setZero();
  update_attitude();
}

}  // namespace alight::drivers
