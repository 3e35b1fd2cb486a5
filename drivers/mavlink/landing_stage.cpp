// mavlink_landing: the mission's site and commands to the autopilot (mavlink_stages.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "alight/drivers/mavlink_frames.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/clock.hpp"
#include "stage_common.hpp"

namespace alight::drivers {

using engine::ParamTable;
namespace mav = mavlink;

namespace {
constexpr std::uint16_t kCmdNavLand = 21;
constexpr std::uint16_t kCmdDoSetMode = 176;
constexpr std::uint8_t kResultAccepted = 0, kResultInProgress = 5;
constexpr std::uint8_t kFrameLocalNed = 1, kFrameBodyFrd = 12;
constexpr std::uint8_t kLandingTargetVisionOther = 3;
// SET_POSITION_TARGET type_mask bits: ignore the acceleration (a hold), the yaw rate.
constexpr std::uint16_t kIgnoreAccel = 64 | 128 | 256, kIgnoreYawRate = 2048;
// Commands' stamps this far from the engine's clock are on another clock (the simulator's).
constexpr TimeNs kSameClockNs = 10 * kNsPerSec;

enum class Want : std::uint8_t { kNone, kOffboard, kPrecland, kHold };
const char* to_string(Want w) {
  switch (w) {
    case Want::kOffboard:
      return "offboard";
    case Want::kPrecland:
      return "precision land";
    case Want::kHold:
      return "hold";
    default:
      return "none";
  }
}
}  // namespace

// The driver half, on the link thread: streams LANDING_TARGET and setpoints from the newest
// order at rate_hz, and runs the commands (mode switches, NAV_LAND) until their acks.
class MavlinkLandingStage::Client final : public mav::LinkClient {
 public:
  Client(const Config& c, const mav::Link& link, engine::SpscQueue<Order>& q)
      : config_(c), link_(link), q_(q), offboard_(c.mode == "offboard") {}

  void on_frame(const mav::Frame& f, TimeNs, mav::LinkSender&) override {
    AutopilotPose p;
    if (decoder_.decode(f, &p) == PoseDecoder::Result::kPose) {
      vehicle_ = p;  // for a target relative to the vehicle (ArduPilot)
      have_vehicle_ = true;
    }
    if (f.msgid != mav::CommandAck::kId || !pending_.active) return;
    mav::CommandAck a;
    (void)mav::decode(f, &a);
    if (a.command != pending_.cmd.command) return;
    if (a.result == kResultInProgress) {
      pending_.tries = 0;  // still working on it: wait a whole time-out again
      return;
    }
    pending_.active = false;
    if (a.result == kResultAccepted) {
      accepted.fetch_add(1, std::memory_order_relaxed);
      done(true);
    } else {
      refused.fetch_add(1, std::memory_order_relaxed);
      std::fprintf(stderr, "alight: mavlink_landing: the autopilot refused %s (MAV_RESULT %d)\n",
                   pending_.what, a.result);
      done(false);
    }
  }

  void on_tick(TimeNs now, mav::LinkSender& out) override {
    Order o;
    while (q_.try_pop(o)) {
      order_ = o;
      have_order_ = true;
      orders.fetch_add(1, std::memory_order_relaxed);
    }
    if (!have_order_) return;
    const VehicleCommand& c = order_.cmd;
    if (!engaged_ && c.has_site) engaged_ = true;
    if (!engaged_ || finished_) return;
    if (!link_.up()) {
      // Nothing reaches the vehicle: command nothing, and set the mode again once it is back.
      paused_ticks.fetch_add(1, std::memory_order_relaxed);
      mode_ = failed_ = asked_ = Want::kNone;
      pending_.active = false;
      if (land_ == Land::kAsked) land_ = Land::kNone;
      streamed_ = 0;
      return;
    }
    if (c.mode == VehicleCommand::Mode::kMotorsOff) {
      finished_ = true;  // landed: the autopilot disarms on its own
      return;
    }
    if (c.has_site) send_target(c.site_W, now, out);
    if (offboard_) {
      const bool touchdown_leg =
          c.has_site && c.mode == VehicleCommand::Mode::kTrajectory && c.hold_W.z() < c.site_W.z();
      if (touchdown_leg && land_ == Land::kNone) {
        land_ = Land::kAsked;
        mav::CommandLong cmd;
        cmd.command = kCmdNavLand;
        cmd.param[3] = NAN;  // yaw: unchanged
        cmd.param[4] = NAN;  // latitude, longitude: where it is (over the site)
        cmd.param[5] = NAN;
        cmd.param[6] = NAN;
        request(cmd, "MAV_CMD_NAV_LAND");
      }
      if (land_ != Land::kLanding) {
        send_setpoint(c, frame_now(now), out);
        ++streamed_;
        // PX4 takes OFFBOARD only once setpoints flow: half a second of them first.
        if (streamed_ >= config_.rate_hz / 2) want(Want::kOffboard);
      }
    } else {
      want(c.has_site ? Want::kPrecland : Want::kHold);
    }
    run_command(now, out);
  }
  double tick_hz() const override { return config_.rate_hz; }

  std::atomic<std::uint64_t> targets{0}, setpoints{0}, commands{0}, accepted{0}, refused{0},
      timed_out{0}, paused_ticks{0}, orders{0};

 private:
  enum class Land : std::uint8_t { kNone, kAsked, kLanding, kRefused };

  // The frames' clock now: the engine's, or mapped through the newest order.
  TimeNs frame_now(TimeNs now) const {
    const TimeNs off = order_.mono_ns - order_.stamp_ns;
    return std::llabs(off) < kSameClockNs ? now : now - off;
  }

  // PX4 takes the site in the local frame (MAV_FRAME_LOCAL_NED only); ArduPilot the line of
  // sight to it in the body frame (MAV_FRAME_BODY_FRD or LOCAL_FRD, with its distance).
  void send_target(const Eigen::Vector3d& site_W, TimeNs now, mav::LinkSender& out) {
    mav::LandingTarget t;
    t.time_usec = static_cast<std::uint64_t>(now / 1000);
    Eigen::Vector3d p;
    if (config_.autopilot == "px4") {
      t.frame = kFrameLocalNed;
      p = mav::w_to_ned(site_W);
    } else {
      if (!have_vehicle_) return;  // no odometry yet: no line of sight
      t.frame = kFrameBodyFrd;
      p = mav::frd_to_b(vehicle_.q_W_B.conjugate() * (site_W - vehicle_.p_W));  // FLU -> FRD
      t.distance = static_cast<float>(p.norm());
      if (!(p.z() > 0) || !(t.distance > 0)) return;  // the site is not below the vehicle
      t.angle_x = static_cast<float>(std::atan2(p.y(), p.z()));
      t.angle_y = static_cast<float>(std::atan2(-p.x(), p.z()));
    }
    t.x = static_cast<float>(p.x());
    t.y = static_cast<float>(p.y());
    t.z = static_cast<float>(p.z());
    t.q = {1, 0, 0, 0};
    t.type = kLandingTargetVisionOther;
    t.position_valid = 1;
    if (out.send(t)) targets.fetch_add(1, std::memory_order_relaxed);
  }

  void send_setpoint(const VehicleCommand& c, TimeNs t_ns, mav::LinkSender& out) {
    Eigen::Vector3d p = c.hold_W, v = Eigen::Vector3d::Zero(), a = Eigen::Vector3d::Zero();
    std::uint16_t mask = kIgnoreAccel | kIgnoreYawRate;
    if (c.mode == VehicleCommand::Mode::kTrajectory) {
      const kernels::TrajectoryState s = c.segment.sample((t_ns - c.t0_ns) / 1e9);
      p = s.position;
      if (t_ns >= c.t0_ns) {
        v = s.velocity;
        a = s.acceleration;
      }
      mask = kIgnoreYawRate;
    } else if (c.mode != VehicleCommand::Mode::kHold) {
      return;  // a survey is the autopilot's own
    }
    mav::SetPositionTargetLocalNed m;
    m.time_boot_ms = static_cast<std::uint32_t>(t_ns / kNsPerMs);
    m.coordinate_frame = kFrameLocalNed;
    m.type_mask = mask;
    const Eigen::Vector3d pn = mav::w_to_ned(p), vn = mav::w_to_ned(v), an = mav::w_to_ned(a);
    m.x = static_cast<float>(pn.x());
    m.y = static_cast<float>(pn.y());
    m.z = static_cast<float>(pn.z());
    m.vx = static_cast<float>(vn.x());
    m.vy = static_cast<float>(vn.y());
    m.vz = static_cast<float>(vn.z());
    m.afx = static_cast<float>(an.x());
    m.afy = static_cast<float>(an.y());
    m.afz = static_cast<float>(an.z());
    m.yaw = static_cast<float>(mav::yaw_w_to_ned(c.yaw_rad));
    m.target_system = link_.peer_sysid();
    m.target_component = link_.peer_compid();
    if (out.send(m)) setpoints.fetch_add(1, std::memory_order_relaxed);
  }

  // Asks for a mode once; a refused or unanswered mode is not asked again until another is
  // wanted (or the link comes back).
  void want(Want w) {
    if (!config_.set_mode || w == mode_ || w == failed_ || w == asked_) return;
    const bool px4 = config_.autopilot == "px4";
    mav::CommandLong cmd;
    cmd.command = kCmdDoSetMode;
    cmd.param[0] = 1;  // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    switch (w) {
      case Want::kOffboard:  // PX4 OFFBOARD; ArduPilot GUIDED
        cmd.param[1] = px4 ? 6 : 4;
        break;
      case Want::kPrecland:  // PX4 AUTO.PRECLAND; ArduPilot LAND (PLND_ENABLED lands on it)
        cmd.param[1] = px4 ? 4 : 9;
        cmd.param[2] = px4 ? 9 : 0;
        break;
      case Want::kHold:  // PX4 AUTO.LOITER; ArduPilot BRAKE
        cmd.param[1] = px4 ? 4 : 17;
        cmd.param[2] = px4 ? 3 : 0;
        break;
      default:
        return;
    }
    asked_ = w;
    request(cmd, to_string(w));
  }

  void request(const mav::CommandLong& cmd, const char* what) {
    pending_.active = true;
    pending_.cmd = cmd;
    pending_.what = what;
    pending_.tries = 0;
    pending_.sent_ns = 0;
  }

  void run_command(TimeNs now, mav::LinkSender& out) {
    if (!pending_.active) return;
    const TimeNs timeout = static_cast<TimeNs>(config_.command_timeout_s * 1e9);
    if (pending_.tries > 0 && now - pending_.sent_ns < timeout) return;
    if (pending_.tries > config_.command_retries) {
      pending_.active = false;
      timed_out.fetch_add(1, std::memory_order_relaxed);
      std::fprintf(stderr, "alight: mavlink_landing: no COMMAND_ACK for %s after %d tries\n",
                   pending_.what, pending_.tries);
      done(false);
      return;
    }
    pending_.cmd.target_system = link_.peer_sysid();
    pending_.cmd.target_component = link_.peer_compid();
    pending_.cmd.confirmation = static_cast<std::uint8_t>(pending_.tries);
    if (out.send(pending_.cmd)) commands.fetch_add(1, std::memory_order_relaxed);
    ++pending_.tries;
    pending_.sent_ns = now;
  }

  // The pending command was answered (or given up on).
  void done(bool ok) {
    if (pending_.cmd.command == kCmdNavLand) {
      land_ = ok ? Land::kLanding : Land::kRefused;  // refused: fly the touchdown leg instead
      return;
    }
    if (ok)
      mode_ = asked_;
    else
      failed_ = asked_;
    asked_ = Want::kNone;
  }

  const Config& config_;
  const mav::Link& link_;
  engine::SpscQueue<Order>& q_;
  const bool offboard_;
  const std::string source_ = "auto";
  PoseDecoder decoder_{source_};
  AutopilotPose vehicle_;
  bool have_vehicle_ = false;
  Order order_;
  bool have_order_ = false, engaged_ = false, finished_ = false;
  double streamed_ = 0;
  Want mode_ = Want::kNone, asked_ = Want::kNone, failed_ = Want::kNone;
  Land land_ = Land::kNone;
  struct Pending {
    bool active = false;
    mav::CommandLong cmd;
    const char* what = "";
    int tries = 0;
    TimeNs sent_ns = 0;
  } pending_;
};

MavlinkLandingStage::MavlinkLandingStage() = default;
MavlinkLandingStage::~MavlinkLandingStage() {
  stop();
}

void MavlinkLandingStage::declare(ParamTable<Config>& t) {
  declare_link_params(t);
  t.add("mode", &Config::mode,
        "precland: LANDING_TARGET, the autopilot lands; offboard: setpoints along the plan, "
        "then MAV_CMD_NAV_LAND",
        {"precland", "offboard"});
  t.add("autopilot", &Config::autopilot, "the custom modes to ask for", {"px4", "ardupilot"});
  t.add("set_mode", &Config::set_mode,
        "switch the autopilot's mode (precision land / hold, or offboard) with "
        "MAV_CMD_DO_SET_MODE");
  t.add("rate_hz", &Config::rate_hz, "Hz", "LANDING_TARGET and setpoint rate", 10, 50);
  t.add("command_timeout_s", &Config::command_timeout_s, "s",
        "a COMMAND_LONG is sent again after this long without its COMMAND_ACK", 0.05, 30);
  t.add("command_retries", &Config::command_retries, "", "resends before giving up", 0, 20);
}

Status MavlinkLandingStage::configure(const Config& c) {
  config_ = c;
  return check_link_params(c);
}

Status MavlinkLandingStage::start(engine::StartContext&) {
  orders_ = std::make_unique<engine::SpscQueue<Order>>(16);
  dropped_ = 0;
  ALIGHT_RETURN_IF_ERROR(mav::Link::open(link_config(config_), &link_));
  client_ = std::make_unique<Client>(config_, *link_, *orders_);
  link_->attach(client_.get());
  return Status::ok();
}

void MavlinkLandingStage::stop() {
  if (!link_) return;
  link_->detach(client_.get());
  link_counters_ = link_->counters();
  link_.reset();
}

Status MavlinkLandingStage::process(engine::Context& ctx) {
  Order o;
  o.cmd = command.get();
  o.stamp_ns = ctx.header().stamp_ns;
  o.mono_ns = engine::monotonic_now_ns();
  if (!orders_->try_push(o)) ++dropped_;  // the link thread takes the newest every tick
  return Status::ok();
}

MavlinkLandingStage::Counts MavlinkLandingStage::counts() const {
  Counts c;
  if (client_) {
    c.targets = client_->targets.load();
    c.setpoints = client_->setpoints.load();
    c.commands = client_->commands.load();
    c.accepted = client_->accepted.load();
    c.refused = client_->refused.load();
    c.timed_out = client_->timed_out.load();
    c.paused_ticks = client_->paused_ticks.load();
    c.orders = client_->orders.load();
  }
  c.orders_dropped = dropped_;
  return c;
}

std::string MavlinkLandingStage::report_text() const {
  const Counts c = counts();
  const mav::Link::Counters& l = link_ ? link_->counters() : link_counters_;
  char buf[600];
  std::snprintf(
      buf, sizeof buf,
      "mavlink_landing (%s): %llu LANDING_TARGET, %llu setpoints, %llu commands "
      "(%llu accepted, %llu refused, %llu unanswered); link losses %llu, %.1f s "
      "not commanding\n",
      config_.mode.c_str(), static_cast<unsigned long long>(c.targets),
      static_cast<unsigned long long>(c.setpoints), static_cast<unsigned long long>(c.commands),
      static_cast<unsigned long long>(c.accepted), static_cast<unsigned long long>(c.refused),
      static_cast<unsigned long long>(c.timed_out), static_cast<unsigned long long>(l.losses),
      c.paused_ticks / config_.rate_hz);
  return buf;
}

std::string MavlinkLandingStage::report_json() const {
  const Counts c = counts();
  const mav::Link::Counters& l = link_ ? link_->counters() : link_counters_;
  std::ostringstream os;
  os << "{\"mode\": \"" << config_.mode << "\", \"landing_targets\": " << c.targets
     << ", \"setpoints\": " << c.setpoints << ", \"commands\": " << c.commands
     << ", \"accepted\": " << c.accepted << ", \"refused\": " << c.refused
     << ", \"timed_out\": " << c.timed_out << ", \"paused_ticks\": " << c.paused_ticks
     << ", \"orders\": " << c.orders << ", \"orders_dropped\": " << c.orders_dropped
     << ", \"link\": " << link_json(l) << "}";
  return os.str();
}

}  // namespace alight::drivers
