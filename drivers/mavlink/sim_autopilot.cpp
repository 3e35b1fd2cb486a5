// sim_autopilot: a small simulated autopilot behind a MAVLink link (mavlink_stages.hpp).
#include <algorithm>
#include <cmath>

#include "alight/drivers/mavlink_frames.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/clock.hpp"
#include "stage_common.hpp"

namespace alight::drivers {

using engine::ParamTable;
namespace mav = mavlink;

namespace {
constexpr std::uint16_t kCmdNavLand = 21, kCmdDoSetMode = 176, kCmdSetMessageInterval = 511;
constexpr std::uint8_t kAccepted = 0, kDenied = 2, kUnsupported = 3;
constexpr std::uint8_t kFrameLocalNed = 1, kFrameBodyFrd = 12;
constexpr std::uint16_t kIgnoreVelocity = 8 | 16 | 32, kIgnoreYaw = 1024;

// A straight line from p at t0 on, at v, for a second (then held).
kernels::SnapSegment line(const Eigen::Vector3d& p, const Eigen::Vector3d& v) {
  kernels::SnapSegment s;
  s.duration_s = 1.0;
  s.coeffs.col(0) = p;
  s.coeffs.col(1) = v * s.duration_s;  // coefficients are in tau = t / duration
  return s;
}

double yaw_of(const Transform& T) {
  return std::atan2(T.linear()(1, 0), T.linear()(0, 0));
}

// DO_SET_MODE's custom mode (param2 main, param3 sub) in PX4's or ArduPilot's numbering.
bool mode_of(float main, float sub, SimAutopilotStage::Mode* out) {
  using M = SimAutopilotStage::Mode;
  const int m = static_cast<int>(main), s = static_cast<int>(sub);
  if (m == 6 || (m == 4 && s == 0))
    *out = M::kOffboard;  // PX4 OFFBOARD, ArduPilot GUIDED
  else if (m == 4 && s == 9)
    *out = M::kPrecland;  // PX4 AUTO.PRECLAND
  else if ((m == 4 && s == 6) || m == 9)
    *out = M::kLand;  // PX4 AUTO.LAND, ArduPilot LAND
  else if ((m == 4 && s == 3) || m == 17 || m == 5)
    *out = M::kLoiter;  // LOITER, BRAKE
  else
    return false;
  return true;
}
}  // namespace

// The driver half: the autopilot's end of the link.
class SimAutopilotStage::Client final : public mav::LinkClient {
 public:
  Client(engine::SpscQueue<Telemetry>& tel, engine::SpscQueue<Input>& in) : tel_(tel), in_(in) {}

  void on_frame(const mav::Frame& f, TimeNs rx, mav::LinkSender& out) override {
    switch (f.msgid) {
      case mav::Heartbeat::kId: {
        mav::Heartbeat hb;
        (void)mav::decode(f, &hb);
        if (hb.type == mav::kMavTypeOnboardController)
          companion_ns.store(rx, std::memory_order_relaxed);
        return;
      }
      case mav::SetPositionTargetLocalNed::kId: {
        mav::SetPositionTargetLocalNed m;
        (void)mav::decode(f, &m);
        if (m.coordinate_frame != kFrameLocalNed) return;
        Input i;
        i.kind = Input::Kind::kSetpoint;
        i.rx_ns = rx;
        i.p_W = mav::ned_to_w(Eigen::Vector3d(m.x, m.y, m.z));
        i.has_velocity = (m.type_mask & kIgnoreVelocity) == 0;
        if (i.has_velocity) i.v_W = mav::ned_to_w(Eigen::Vector3d(m.vx, m.vy, m.vz));
        i.has_yaw = (m.type_mask & kIgnoreYaw) == 0;
        i.yaw_W = mav::yaw_ned_to_w(m.yaw);
        i.t_ns = static_cast<TimeNs>(m.time_boot_ms) * kNsPerMs;
        (void)in_.try_push(i);
        return;
      }
      case mav::LandingTarget::kId: {
        mav::LandingTarget m;
        (void)mav::decode(f, &m);
        if (m.frame != kFrameLocalNed || m.position_valid != 1) return;
        Input i;
        i.kind = Input::Kind::kTarget;
        i.rx_ns = rx;
        i.p_W = mav::ned_to_w(Eigen::Vector3d(m.x, m.y, m.z));
        (void)in_.try_push(i);
        return;
      }
      case mav::CommandLong::kId: {
        mav::CommandLong c;
        (void)mav::decode(f, &c);
        mav::CommandAck ack;
        ack.command = c.command;
        ack.target_system = f.header.sysid;
        ack.target_component = f.header.compid;
        Input i;
        i.rx_ns = rx;
        if (c.command == kCmdDoSetMode) {
          ack.result = mode_of(c.param[1], c.param[2], &i.mode) ? kAccepted : kDenied;
          i.kind = Input::Kind::kMode;
        } else if (c.command == kCmdNavLand) {
          ack.result = kAccepted;
          i.kind = Input::Kind::kLand;
        } else {
          ack.result = c.command == kCmdSetMessageInterval ? kAccepted : kUnsupported;
        }
        if (ack.result == kAccepted && c.command != kCmdSetMessageInterval) (void)in_.try_push(i);
        (void)out.send(ack);
        return;
      }
      default:
        return;
    }
  }

  // Sends each frame's telemetry as soon as the stage hands it over.
  void on_tick(TimeNs, mav::LinkSender& out) override {
    Telemetry t;
    while (tel_.try_pop(t)) {
      mav::Odometry o;
      o.time_usec = static_cast<std::uint64_t>(std::max<TimeNs>(0, t.stamp_ns) / 1000);
      o.frame_id = kFrameLocalNed;
      o.child_frame_id = kFrameBodyFrd;
      const Eigen::Vector3d p = mav::w_to_ned(t.T_W_B.translation());
      const Eigen::Quaterniond q = mav::w_b_to_ned_frd(Eigen::Quaterniond(t.T_W_B.linear()));
      // ODOMETRY's velocity is in the child (body FRD) frame.
      const Eigen::Vector3d v = q.conjugate() * mav::w_to_ned(t.v_W);
      o.x = static_cast<float>(p.x());
      o.y = static_cast<float>(p.y());
      o.z = static_cast<float>(p.z());
      o.q = {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
             static_cast<float>(q.z())};
      o.vx = static_cast<float>(v.x());
      o.vy = static_cast<float>(v.y());
      o.vz = static_cast<float>(v.z());
      o.pose_covariance[0] = NAN;  // unknown, as the spec says to mark it
      o.velocity_covariance[0] = NAN;
      (void)out.send(o);
      mav::ExtendedSysState e;
      e.landed_state = t.landed_state;
      (void)out.send(e);
      mav::MissionCurrent mc;
      mc.seq = t.mission_state == 5 ? 1 : 0;
      mc.total = 1;
      mc.mission_state = t.mission_state;
      (void)out.send(mc);
    }
  }
  double tick_hz() const override { return 200.0; }

  std::atomic<TimeNs> companion_ns{0};

 private:
  engine::SpscQueue<Telemetry>& tel_;
  engine::SpscQueue<Input>& in_;
};

SimAutopilotStage::SimAutopilotStage() = default;
SimAutopilotStage::~SimAutopilotStage() {
  stop();
}

void SimAutopilotStage::declare(ParamTable<Config>& t) {
  declare_link_params(t);
  t.add("land_speed_mps", &Config::land_speed_mps, "m/s", "descent speed of a landing", 0.1, 3);
  t.add("precland_acceptance_m", &Config::precland_acceptance_m, "m",
        "precision land descends once this close to the target horizontally", 0.01, 5);
  t.add("offboard_loss_s", &Config::offboard_loss_s, "s",
        "offboard without a setpoint this long: hold", 0.1, 30);
}

Status SimAutopilotStage::configure(const Config& c) {
  config_ = c;
  return check_link_params(c);
}

Status SimAutopilotStage::start(engine::StartContext&) {
  telemetry_ = std::make_unique<engine::SpscQueue<Telemetry>>(64);
  inputs_ = std::make_unique<engine::SpscQueue<Input>>(1024);
  mav::Link::Config lc = link_config(config_);
  lc.mav_type = mav::kMavTypeQuadrotor;
  lc.autopilot = mav::kMavAutopilotPx4;
  lc.timesync_hz = 0;  // an autopilot answers TIMESYNC; it need not ask
  ALIGHT_RETURN_IF_ERROR(mav::Link::open(lc, &link_));
  client_ = std::make_unique<Client>(*telemetry_, *inputs_);
  link_->attach(client_.get());
  mode_ = Mode::kWaiting;
  return Status::ok();
}

void SimAutopilotStage::stop() {
  if (!link_) return;
  link_->detach(client_.get());
  link_.reset();
}

void SimAutopilotStage::new_plan(VehicleCommand::Mode m, const Eigen::Vector3d& hold, TimeNs t) {
  cmd_.mode = m;
  cmd_.hold_W = hold;
  cmd_.t0_ns = t;
  ++cmd_.plan_id;
}

void SimAutopilotStage::descend(const Eigen::Vector2d& xy, double z, TimeNs t) {
  const Eigen::Vector3d from(xy.x(), xy.y(), z), v(0, 0, -config_.land_speed_mps);
  new_plan(VehicleCommand::Mode::kTrajectory, from + v, t);  // the line's end, a second on
  cmd_.segment = line(from, v);
}

void SimAutopilotStage::fly(const VehicleStatus& s, TimeNs t) {
  const Eigen::Vector3d p = s.odometry.T_W_B.translation();
  const TimeNs mono = engine::monotonic_now_ns();
  const auto enter = [&](Mode m) {
    mode_ = m;
    new_plan(VehicleCommand::Mode::kHold, p, t);  // each mode starts from a hold here
    cmd_.yaw_rad = yaw_of(s.odometry.T_W_B);
  };
  if (!s.on_ground) airborne_ = true;
  if (airborne_ && s.on_ground && mode_ != Mode::kLanded) {
    enter(Mode::kLanded);
    cmd_.mode = VehicleCommand::Mode::kMotorsOff;
    return;
  }
  switch (mode_) {
    case Mode::kWaiting:  // on the ground until the companion is there
      if (client_->companion_ns.load(std::memory_order_relaxed) > 0) {
        enter(Mode::kTakeoff);
        new_plan(VehicleCommand::Mode::kHold, s.survey_start_W, t);
      }
      break;
    case Mode::kTakeoff:
      if ((p - s.survey_start_W).norm() < 0.3) {
        enter(Mode::kSurvey);
        cmd_.mode = VehicleCommand::Mode::kSurvey;
        cmd_.survey_t0_ns = t;
      }
      break;
    case Mode::kSurvey:
      if (s.survey_done) {
        survey_done_ = true;
        enter(Mode::kLoiter);
      }
      break;
    case Mode::kOffboard: {
      if (setpoint_mono_ns_ == 0 || mono - setpoint_mono_ns_ > config_.offboard_loss_s * 1e9) {
        enter(Mode::kLoiter);  // PX4's offboard-loss failsafe: hold
        break;
      }
      // The setpoint from its time on (a late one is carried forward along its velocity).
      const TimeNs t0 = std::llabs(setpoint_.t_ns - t) < 2 * kNsPerSec ? setpoint_.t_ns : t;
      const Eigen::Vector3d v = setpoint_.has_velocity ? setpoint_.v_W : Eigen::Vector3d::Zero();
      new_plan(VehicleCommand::Mode::kTrajectory, setpoint_.p_W + v, t0);
      cmd_.segment = line(setpoint_.p_W, v);
      if (setpoint_.has_yaw) cmd_.yaw_rad = setpoint_.yaw_W;
      break;
    }
    case Mode::kPrecland: {
      if (!have_target_ || mono - target_mono_ns_ > kNsPerSec) {
        // No target: hold where it is and wait for one.
        if (cmd_.mode != VehicleCommand::Mode::kHold) new_plan(VehicleCommand::Mode::kHold, p, t);
        break;
      }
      const double off = (p - target_.p_W).head<2>().norm();
      if (off > config_.precland_acceptance_m && cmd_.mode != VehicleCommand::Mode::kTrajectory) {
        // The horizontal approach, at the height it had.
        new_plan(VehicleCommand::Mode::kHold,
                 Eigen::Vector3d(target_.p_W.x(), target_.p_W.y(), cmd_.hold_W.z()), t);
        break;
      }
      descend(target_.p_W.head<2>(), p.z(), t);  // onto the target
      break;
    }
    case Mode::kLand:
      descend(land_xy_, p.z(), t);
      break;
    case Mode::kLoiter:
    case Mode::kLanded:
      break;
  }
}

Status SimAutopilotStage::process(engine::Context&) {
  const VehicleStatus& s = status.get();
  const TimeNs t = s.odometry.stamp_ns;
  Input in;
  while (inputs_->try_pop(in)) {
    const bool flying = airborne_ && mode_ != Mode::kLanded;
    switch (in.kind) {
      case Input::Kind::kSetpoint:
        setpoint_ = in;
        setpoint_mono_ns_ = in.rx_ns;
        break;
      case Input::Kind::kTarget:
        target_ = in;
        target_mono_ns_ = in.rx_ns;
        have_target_ = true;
        break;
      case Input::Kind::kMode:
      case Input::Kind::kLand:
        if (!flying) break;
        mode_ = in.kind == Input::Kind::kLand ? Mode::kLand : in.mode;
        land_xy_ = s.odometry.T_W_B.translation().head<2>();
        new_plan(VehicleCommand::Mode::kHold, s.odometry.T_W_B.translation(), t);
        break;
    }
  }
  fly(s, t);
  Telemetry tel;
  tel.stamp_ns = t;
  tel.T_W_B = s.odometry.T_W_B;
  tel.v_W = s.velocity_W;
  tel.landed_state = s.on_ground ? 1 : 2;  // MAV_LANDED_STATE_ON_GROUND, _IN_AIR
  tel.mission_state = survey_done_ ? 5 : mode_ == Mode::kWaiting ? 2 : 3;
  (void)telemetry_->try_push(tel);
  auto m = command.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "sim_autopilot: pool exhausted");
  *m = cmd_;
  command.publish(std::move(m));
  return Status::ok();
}

void register_mavlink_stages(engine::StageRegistry& r) {
  r.add<MavlinkOdometryStage>("mavlink_odometry",
                              "the autopilot's pose on each frame, and the vehicle's status "
                              "(MAVLink)");
  r.add<MavlinkLandingStage>("mavlink_landing",
                             "the mission's landing site and commands to the autopilot "
                             "(MAVLink: LANDING_TARGET, or offboard setpoints)");
  r.add<SimAutopilotStage>("sim_autopilot",
                           "a simulated autopilot behind a MAVLink link, flying sim_flight");
}

}  // namespace alight::drivers
