// sim_flight: the simulator flown closed loop (see sim_flight.hpp).
#include "alight/drivers/sim_flight.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "alight/messages.hpp"
#include "driver_internal.hpp"

namespace alight::drivers {

using engine::ParamTable;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr int kRimSamples = 8;
double yaw_of(const Transform& T) {
  const Eigen::Matrix3d R = T.linear();
  return std::atan2(R(1, 0), R(0, 0));
}
}  // namespace

void SimFlightStage::declare(ParamTable<Config>& t) {
  t.add("scenario", &Config::scenario,
        "scenario YAML (graphs/scenarios/), or random:SEED or hazard:SEED");
  t.add("camera_rate_hz", &Config::camera_rate_hz, "Hz", "camera rate; 0 = the scenario's", 0,
        1000);
  t.add("max_time_s", &Config::max_time_s, "s", "the flight ends (timed out) after this long", 1,
        7200);
  t.add("settle_s", &Config::settle_s, "s",
        "frames go on this long after a touchdown or the mission's end", 0, 60);
  t.add("drone_diameter_m", &Config::drone_diameter_m, "m", "footprint disc for contact", 0.05, 5);
  t.add("touchdown_speed_mps", &Config::touchdown_speed_mps, "m/s",
        "fastest vertical contact that is a touchdown, not a crash", 0.05, 10);
  t.add("touchdown_drift_mps", &Config::touchdown_drift_mps, "m/s",
        "fastest horizontal speed at a touchdown", 0.01, 10);
  t.add("step_m", &Config::step_m, "m",
        "largest height spread under the footprint that the gear takes as ground", 0.0, 1.0);
  t.add("max_speed_mps", &Config::max_speed_mps, "m/s", "vehicle speed limit", 0.1, 30);
  t.add("max_tilt_deg", &Config::max_tilt_deg, "deg", "vehicle tilt limit", 1, 60);
  t.add("gust_std_mps", &Config::gust_std_mps, "m/s", "wind gusts, std per horizontal axis", 0, 10);
  t.add("wind_mps", &Config::wind_mps, "m/s", "mean wind (direction from the seed)", 0, 20);
  t.add("seed", &Config::seed, "", "vehicle noise and wind", 0, 1e15);
  t.add("truth_plane_radius_cells", &Config::truth_plane_radius_cells, "cells",
        "the ground truth's plane scale (as sim_source)", 0, 10);
}

Status SimFlightStage::configure(const Config& c) {
  config_ = c;
  Scenario scenario;
  ALIGHT_RETURN_IF_ERROR(scenario_from_argument(c.scenario, &scenario));
  if (c.camera_rate_hz > 0) scenario.path.camera_rate_hz = c.camera_rate_hz;
  period_ns_ = static_cast<TimeNs>(std::llround(1e9 / scenario.path.camera_rate_hz));
  ALIGHT_RETURN_IF_ERROR(Simulator::create(scenario, &sim_));
  if (sim_->true_poses().size() < 2)
    return Status(StatusCode::kInvalidArgument, "scenario: the survey path has no length");
  const Pose& first = sim_->true_poses().front();
  start_yaw_ = yaw_of(first.T_W_B);
  const Eigen::Vector3d p = first.T_W_B.translation();
  double hi = 0, lo = 0;
  footprint_heights(p.x(), p.y(), &hi, &lo);
  start_W_ = Eigen::Vector3d(p.x(), p.y(), hi);
  t0_ns_ = first.stamp_ns;

  VehicleConfig vc;
  vc.max_speed_mps = c.max_speed_mps;
  vc.max_tilt_deg = c.max_tilt_deg;
  vc.gust_std_mps = c.gust_std_mps;
  vc.odometry = scenario.odometry;
  vc.seed = static_cast<std::uint64_t>(c.seed) * 0x9e3779b97f4a7c15ull + 1;
  // The wind's direction: a fixed function of the seed.
  const double dir = 2.0 * kPi * static_cast<double>((c.seed * 2654435761ull) % 3600) / 3600.0;
  vc.wind_mean_mps = Eigen::Vector3d(std::cos(dir), std::sin(dir), 0.0) * c.wind_mps;
  vehicle_ = std::make_unique<Vehicle>(vc, start_W_, start_yaw_, t0_ns_);
  vehicle_->set_on_ground(start_W_.z());
  return Status::ok();
}

Status SimFlightStage::start(engine::StartContext& sc) {
  start_simulator_source(sc, *sim_, static_cast<int>(config_.truth_plane_radius_cells), frame);
  return Status::ok();
}

void SimFlightStage::footprint_heights(double x, double y, double* hi, double* lo) const {
  const double r = 0.5 * config_.drone_diameter_m;
  double h = sim_->height_at(x, y);
  *hi = h;
  *lo = h;
  for (int k = 0; k < kRimSamples; ++k) {
    const double a = 2.0 * kPi * k / kRimSamples;
    h = sim_->height_at(x + r * std::cos(a), y + r * std::sin(a));
    *hi = std::max(*hi, h);
    *lo = std::min(*lo, h);
  }
}

VehicleReference SimFlightStage::reference(TimeNs t) const {
  VehicleReference ref;
  const VehicleState& s = vehicle_->state();
  ref.position = s.position;
  ref.yaw_rad = s.yaw_rad;
  // Nothing asked yet, or landed with the motors off: stay where it is.
  if (!have_command_ || (on_ground_ && latest_.mode == VehicleCommand::Mode::kMotorsOff))
    return ref;
  const VehicleCommand& c = latest_;
  switch (c.mode) {
    case VehicleCommand::Mode::kHold:
    case VehicleCommand::Mode::kMotorsOff:
      ref.position = c.hold_W;
      ref.yaw_rad = c.yaw_rad;
      break;
    case VehicleCommand::Mode::kTrajectory: {
      const kernels::TrajectoryState st = c.segment.sample((t - c.t0_ns) / 1e9);
      ref.position = st.position;
      ref.velocity = t < c.t0_ns ? Eigen::Vector3d::Zero() : st.velocity;
      ref.acceleration = t < c.t0_ns ? Eigen::Vector3d::Zero() : st.acceleration;
      ref.yaw_rad = c.yaw_rad;
      break;
    }
    case VehicleCommand::Mode::kSurvey: {
      // The scripted path's poses, sampled at pose_rate_hz; linear between them.
      const auto& poses = sim_->true_poses();
      const double rate = sim_->scenario().path.pose_rate_hz;
      const double u = std::max(0.0, (t - c.survey_t0_ns) / 1e9 * rate);
      const std::size_t i = std::min(static_cast<std::size_t>(u), poses.size() - 2);
      const double f = std::min(1.0, u - static_cast<double>(i));
      const Eigen::Vector3d a = poses[i].T_W_B.translation(), b = poses[i + 1].T_W_B.translation();
      ref.position = a + f * (b - a);
      ref.velocity = Eigen::Vector3d::Zero();
      if (u < static_cast<double>(poses.size() - 1)) ref.velocity = (b - a) * rate;
      ref.yaw_rad = yaw_of(poses[f < 0.5 ? i : i + 1].T_W_B);
      break;
    }
  }
  // Commands are in the vehicle's own estimate of W (the odometry's, where the map is): the
  // autopilot flies them with the error its estimate has.
  ref.position += odometry_error_;
  return ref;
}

void SimFlightStage::check_contact(TimeNs t) {
  const VehicleState& s = vehicle_->state();
  double hi = 0, lo = 0;
  footprint_heights(s.position.x(), s.position.y(), &hi, &lo);
  if (on_ground_) {
    // Resting: lift off once the reference climbs away, else stay put.
    if (!have_command_ || latest_.mode == VehicleCommand::Mode::kMotorsOff ||
        reference(t).position.z() < hi + 0.05)
      vehicle_->set_on_ground(hi);
    else
      on_ground_ = false;
    return;
  }
  if (!airborne_) {
    // Lifting off: the ground just left is no touchdown.
    if (s.position.z() > hi + 0.3) airborne_ = true;
    if (s.position.z() <= hi) vehicle_->set_on_ground(hi);
    return;
  }
  if (s.position.z() > hi) return;
  const double vz = -s.velocity.z(), vxy = s.velocity.head<2>().norm();
  const bool gentle = vz <= config_.touchdown_speed_mps && vxy <= config_.touchdown_drift_mps;
  const bool level = hi - lo <= config_.step_m;
  const double t_s = (t - t0_ns_) / 1e9;
  if (gentle && level) {
    on_ground_ = true;
    if (!outcome_.touched_down) {
      outcome_.touched_down = true;
      outcome_.touchdown_W = Eigen::Vector3d(s.position.x(), s.position.y(), hi);
      outcome_.touchdown_speed_mps = s.velocity.norm();
      outcome_.time_s = t_s;
      const double r = 0.5 * config_.drone_diameter_m;
      outcome_.touchdown_verdict = sim_->judge_patch(s.position.x() - r, s.position.y() - r,
                                                     s.position.x() + r, s.position.y() + r);
      outcome_.person_m = sim_->nearest_person_m(s.position.x(), s.position.y());
      outcome_.touchdown_safe =
          outcome_.touchdown_verdict.safe && !(outcome_.person_m < Simulator::kPersonClearanceM);
      end_at_ns_ = t + static_cast<TimeNs>(config_.settle_s * 1e9);
    }
    vehicle_->set_on_ground(hi);
    return;
  }
  outcome_.crashed = true;
  outcome_.crash_W = s.position;
  outcome_.crash_speed_mps = s.velocity.norm();
  outcome_.time_s = t_s;
  end_at_ns_ = t;
}

void SimFlightStage::maybe_send_intruder(TimeNs t) {
  const auto k = sim_->intruder_walker();
  if (!k || outcome_.intruder_sent || !have_command_ ||
      latest_.mode != VehicleCommand::Mode::kTrajectory)
    return;
  // A descent over a site: the leg ends below the vehicle, straight under it.
  const Eigen::Vector3d p = vehicle_->state().position;
  const Eigen::Vector3d end = latest_.hold_W + odometry_error_;  // the leg's end, in W
  double hi = 0, lo = 0;
  footprint_heights(end.x(), end.y(), &hi, &lo);
  if (end.z() >= p.z() - 0.2 || (end - p).head<2>().norm() > 0.5 ||
      p.z() - hi > sim_->scenario().intruder->trigger_height_m)
    return;
  sim_->send_walker(*k, end.x(), end.y(), t);
  outcome_.intruder_sent = true;
  outcome_.intruder_sent_s = (t - t0_ns_) / 1e9;
  outcome_.intruder_site_W = end;
}

Status SimFlightStage::process(engine::Context& ctx) {
  const TimeNs t = t0_ns_ + next_ * period_ns_;
  if (end_at_ns_ >= 0 && t > end_at_ns_) return Status(StatusCode::kEndOfStream, "");
  if (t - t0_ns_ > static_cast<TimeNs>(config_.max_time_s * 1e9)) {
    outcome_.timed_out = !outcome_.touched_down && !outcome_.crashed && !outcome_.finished;
    if (outcome_.timed_out) outcome_.time_s = config_.max_time_s;
    return Status(StatusCode::kEndOfStream, "");
  }
  if (command.has()) {
    latest_ = command.get();
    have_command_ = true;
    if (latest_.finished && !outcome_.finished) {
      outcome_.finished = true;
      if (end_at_ns_ < 0) end_at_ns_ = t + static_cast<TimeNs>(config_.settle_s * 1e9);
    }
  }
  odometry_error_ = vehicle_->state().position - vehicle_->odometry_pose().T_W_B.translation();
  maybe_send_intruder(t);
  sim_->set_time(t);  // the walkers, for the contact checks, the render and the truth
  // Fly up to this frame's time, checking contact at every sub-step.
  const TimeNs step = vehicle_->step_ns();
  while (!outcome_.crashed && vehicle_->state().stamp_ns + step <= t) {
    const Eigen::Vector3d before = vehicle_->state().position;
    const TimeNs ts = vehicle_->state().stamp_ns + step;
    vehicle_->step(reference(ts));
    check_contact(ts);
    outcome_.distance_m += (vehicle_->state().position - before).norm();
    outcome_.peak_tilt_deg = std::max(outcome_.peak_tilt_deg, vehicle_->state().tilt_deg);
  }
  if (!outcome_.touched_down && !outcome_.crashed) outcome_.time_s = (t - t0_ns_) / 1e9;

  auto f = frame.acquire();
  auto st = status.acquire();
  if (!f || !st) return Status(StatusCode::kResourceExhausted, "sim_flight: pool exhausted");
  const Pose odo = vehicle_->odometry_pose();
  sim_->render_at(vehicle_->true_pose().T_W_B, static_cast<std::uint64_t>(next_), t, *f);
  f->pose = odo;
  f->pose.stamp_ns = t;
  ctx.set_stamp_ns(t);
  st->odometry = f->pose;
  st->velocity_W = vehicle_->state().velocity;
  const double path_s = (sim_->true_poses().back().stamp_ns - t0_ns_) / 1e9;
  st->survey_done = have_command_ && latest_.mode == VehicleCommand::Mode::kSurvey &&
                    (t - latest_.survey_t0_ns) / 1e9 >= path_s;
  st->on_ground = on_ground_;
  st->crashed = outcome_.crashed;
  st->survey_start_W = sim_->true_poses().front().T_W_B.translation();
  st->survey_duration_s = path_s;
  ++next_;
  outcome_.frames = next_;
  frame.publish(std::move(f));
  status.publish(std::move(st));
  return Status::ok();
}

std::string SimFlightStage::report_text() const {
  const Outcome& o = outcome_;
  char buf[600];
  if (o.crashed)
    std::snprintf(buf, sizeof(buf),
                  "flight: CRASHED at (%.2f, %.2f, %.2f) m, %.2f m/s, after %.1f s and %.1f m\n",
                  o.crash_W.x(), o.crash_W.y(), o.crash_W.z(), o.crash_speed_mps, o.time_s,
                  o.distance_m);
  else if (o.touched_down)
    std::snprintf(buf, sizeof(buf),
                  "flight: touchdown at (%.2f, %.2f, %.2f) m after %.1f s and %.1f m, %.2f m/s; "
                  "on the true surface %s (slope %.1f deg, roughness %.3f m, classes %s); "
                  "nearest person %.2f m; peak tilt %.1f deg\n",
                  o.touchdown_W.x(), o.touchdown_W.y(), o.touchdown_W.z(), o.time_s, o.distance_m,
                  o.touchdown_speed_mps, o.touchdown_safe ? "SAFE" : "UNSAFE",
                  o.touchdown_verdict.slope_deg, o.touchdown_verdict.roughness_m,
                  o.touchdown_verdict.classes_ok ? "ok" : "NOT ok", o.person_m, o.peak_tilt_deg);
  else
    std::snprintf(buf, sizeof(buf), "flight: in the air after %.1f s and %.1f m%s\n", o.time_s,
                  o.distance_m, o.timed_out ? " (timed out)" : "");
  return buf;
}

std::string SimFlightStage::report_json() const {
  const Outcome& o = outcome_;
  std::ostringstream os;
  os.precision(6);
  os << "{\"touched_down\": " << (o.touched_down ? "true" : "false")
     << ", \"crashed\": " << (o.crashed ? "true" : "false")
     << ", \"timed_out\": " << (o.timed_out ? "true" : "false")
     << ", \"mission_finished\": " << (o.finished ? "true" : "false");
  if (o.touched_down)
    os << ", \"touchdown\": [" << o.touchdown_W.x() << ", " << o.touchdown_W.y() << ", "
       << o.touchdown_W.z() << "], \"touchdown_safe\": " << (o.touchdown_safe ? "true" : "false")
       << ", \"touchdown_surface_safe\": " << (o.touchdown_verdict.safe ? "true" : "false")
       << ", \"touchdown_person_m\": "
       << (std::isfinite(o.person_m) ? std::to_string(o.person_m) : std::string("null"))
       << ", \"touchdown_slope_deg\": " << o.touchdown_verdict.slope_deg
       << ", \"touchdown_roughness_m\": " << o.touchdown_verdict.roughness_m
       << ", \"touchdown_classes_ok\": " << (o.touchdown_verdict.classes_ok ? "true" : "false")
       << ", \"touchdown_speed_mps\": " << o.touchdown_speed_mps;
  if (o.crashed)
    os << ", \"crash\": [" << o.crash_W.x() << ", " << o.crash_W.y() << ", " << o.crash_W.z()
       << "], \"crash_speed_mps\": " << o.crash_speed_mps;
  os << ", \"intruder_sent\": " << (o.intruder_sent ? "true" : "false");
  if (o.intruder_sent)
    os << ", \"intruder_sent_s\": " << o.intruder_sent_s << ", \"intruder_site\": ["
       << o.intruder_site_W.x() << ", " << o.intruder_site_W.y() << "]";
  os << ", \"time_s\": " << o.time_s << ", \"distance_m\": " << o.distance_m
     << ", \"peak_tilt_deg\": " << o.peak_tilt_deg << ", \"frames\": " << o.frames << "}";
  return os.str();
}

}  // namespace alight::drivers
