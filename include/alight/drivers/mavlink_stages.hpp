// The autopilot link's stages: the vehicle's pose and state from the autopilot, the mission's
// landing site and setpoints to it, and a simulated autopilot to fly the simulator behind a
// MAVLink link (graphs/px4_landing.yaml). How to fly them: docs/autopilot.md.
//
// Each stage has a driver half (a LinkClient) on the link's thread (mavlink_link.hpp), which
// does all the I/O, encoding and decoding; process() only moves fixed-size records through
// lock-free SPSC queues and reads atomics. process() allocates nothing (after each output
// slot's first use), locks nothing and throws nothing.
//
// Shared parameters (the stages naming the same url share one link and must agree on them):
//   url (default udpin://0.0.0.0:14540, PX4's onboard port; see mavlink_link.hpp), baud
//   (921600, serial urls without one), sysid (1) and compid (191, MAV_COMP_ID_ONBOARD_COMPUTER)
//   we send as, link_timeout_s (1.5 s without a HEARTBEAT from the autopilot: the link is
//   lost; said once on stderr, counted in the stage's report)
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "alight/drivers/mavlink_link.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/spsc_queue.hpp"
#include "alight/engine/stage.hpp"
#include "alight/flight.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

// The link parameters every MAVLink stage has (see above).
struct MavlinkLinkParams {
  std::string url = "udpin://0.0.0.0:14540";
  std::int64_t baud = 921600;
  std::int64_t sysid = 1, compid = mavlink::kMavCompIdOnboardComputer;
  double link_timeout_s = 1.5;
};

// One pose of the vehicle from the autopilot, already in W/B and on the frames' clock.
struct AutopilotPose {
  TimeNs stamp_ns = 0;
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_W_B = Eigen::Quaterniond::Identity();
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d w_B = Eigen::Vector3d::Zero();  // body rates (FLU), rad/s
};

// mavlink_odometry — the vehicle's pose and state from the autopilot.
//   inputs   frame (Frame: a camera's, stamped on the engine's clock)
//   outputs  frame (the same Frame, its pose the autopilot's interpolated at the frame's
//            stamp: linear in position, slerp in attitude, as the replay source), status
//            (VehicleStatus for the mission, one per frame)
//   pose     source: odometry (ODOMETRY, frame_id LOCAL_NED or LOCAL_FRD, child BODY_FRD:
//            its velocity is in the body frame) | local_position (LOCAL_POSITION_NED with the
//            newest ATTITUDE_QUATERNION) | auto (default: ODOMETRY once one is seen, else the
//            pair). Converted once, in mavlink_frames.hpp. request_hz (default 50; 0 = no)
//            asks the autopilot for those messages at that rate (MAV_CMD_SET_MESSAGE_INTERVAL)
//   time     timesync: true (default) maps the autopilot's stamps onto the engine's clock
//            with the link's TIMESYNC estimate (until its first answer, a pose is stamped when
//            it arrived: counted); false takes them as the frames' clock already (a camera
//            stamped by the autopilot, or the simulator)
//   waiting  a frame newer than the newest pose waits up to pose_wait_ms (default 20) for
//            one (100 us naps; no lock), then extrapolates with the velocity and the body
//            rates, at most max_extrapolation_s (0.1 s); beyond that the pose is stale
//            (counted)
//   status   odometry and velocity at the frame's stamp; on_ground from EXTENDED_SYS_STATE
//            (MAV_LANDED_STATE_ON_GROUND), else from the HEARTBEAT's armed flag (disarmed = on
//            the ground); survey_done from MISSION_CURRENT (MISSION_STATE_COMPLETE: the
//            autopilot flew its survey mission); survey_start_W is where the vehicle is once
//            it flies (takeoff_height_m above it on the ground: the mission's take-off waits
//            for the autopilot to fly); link_lost when the link is down or the pose stale
//   images   copied into the output's buffers (sized from the board's rig at start): the
//            input message cannot be shared, its buffers go back to the camera's pool
//   report   poses taken, interpolated, extrapolated, stale, unstamped; link losses; the
//            link's and the parser's counters; the TIMESYNC offset and RTT
class MavlinkOdometryStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config : MavlinkLinkParams {
    std::string source = "auto";
    bool timesync = true;
    double request_hz = 50.0;
    double pose_wait_ms = 20.0;
    double max_extrapolation_s = 0.1;
    double takeoff_height_m = 2.0;
  };
  MavlinkOdometryStage();
  ~MavlinkOdometryStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;

  engine::Input<Frame> frame_in{this, "frame"};
  engine::Output<Frame> frame{this, "frame"};
  engine::Output<VehicleStatus> status{this, "status"};

  struct Counts {
    std::uint64_t frames = 0, interpolated = 0, extrapolated = 0, stale = 0, before_first = 0,
                  no_pose = 0, poses = 0, unstamped = 0, out_of_order = 0, queue_full = 0;
    std::uint64_t link_lost_frames = 0;
  };
  const Counts& counts() const { return counts_; }
  const mavlink::Link* link() const { return link_.get(); }  // between start() and stop()
  // The link's TIMESYNC estimate (remote - local), live or as it was at stop(); false when
  // there was none.
  bool timesync(TimeNs* offset_ns, TimeNs* rtt_ns) const;

 private:
  class Client;
  bool pose_at(TimeNs t, AutopilotPose* out);
  void drain();

  Config config_;
  std::shared_ptr<mavlink::Link> link_;
  std::unique_ptr<Client> client_;
  std::unique_ptr<engine::SpscQueue<AutopilotPose>> poses_;  // link thread -> process()
  // The newest poses, oldest first, in a ring.
  std::array<AutopilotPose, 256> history_{};
  std::size_t head_ = 0, size_ = 0;
  Counts counts_;
  // Taken at stop(), for the report.
  mavlink::Link::Counters link_counters_;
  bool timesync_valid_ = false;
  TimeNs timesync_offset_ns_ = 0, timesync_rtt_ns_ = 0;
};

// mavlink_landing — the mission's landing site and commands to the autopilot.
//   inputs   command (VehicleCommand, over a delayed edge from the mission)
//   engage   from the first command that names a site (VehicleCommand::has_site: the
//            approach) on; before it (take-off, survey) the autopilot flies its own mission
//   target   LANDING_TARGET at rate_hz (10-50, default 20) while a site is named,
//            position_valid 1, type VISION_OTHER, time_usec our clock (the autopilot maps it
//            with TIMESYNC, which the link answers). autopilot: px4 (default): in
//            MAV_FRAME_LOCAL_NED, x/y/z the site (PX4 takes no other frame); ardupilot: in
//            MAV_FRAME_BODY_FRD, the line of sight from the vehicle to the site with its
//            distance (ArduPilot takes BODY_FRD or LOCAL_FRD only), from the newest ODOMETRY
//            or LOCAL_POSITION_NED + ATTITUDE_QUATERNION on the link; none before one came
//   mode     precland (default): the autopilot flies the approach and descent to the target
//            (PX4 Precision Land, ArduPilot PLND); set_mode switches it into that mode when a
//            site is named (PX4 AUTO.PRECLAND, ArduPilot LAND) and into a hold when the
//            mission drops the site (an abort: PX4 AUTO.LOITER, ArduPilot BRAKE).
//            offboard: SET_POSITION_TARGET_LOCAL_NED at rate_hz along the mission's plan
//            (position, velocity and acceleration of its min-snap leg, sampled on the link
//            thread; a hold is a position); set_mode switches into OFFBOARD (PX4) / GUIDED
//            (ArduPilot) after half a second of setpoints; the touchdown leg (the one that
//            ends below the site) is replaced by MAV_CMD_NAV_LAND
//   commands COMMAND_LONG to the autopilot's ids, resent every command_timeout_s (1 s) until
//            its COMMAND_ACK, at most command_retries (3) times; a refusal or no answer is
//            said on stderr and counted. A refused NAV_LAND falls back to the touchdown leg
//   link     while the link is lost nothing is commanded (only HEARTBEATs go out); when it is
//            back, the mode is set again
//   clock    the plan's times are on the frames' clock: the engine's (live cameras) or, when
//            the commands' stamps are far from it (the simulator's clock), mapped through the
//            newest command's stamp and arrival
//   report   targets, setpoints and commands sent, acks, refusals, time-outs, link losses
class MavlinkLandingStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config : MavlinkLinkParams {
    std::string mode = "precland";
    std::string autopilot = "px4";
    bool set_mode = true;
    double rate_hz = 20.0;
    double command_timeout_s = 1.0;
    std::int64_t command_retries = 3;
  };
  MavlinkLandingStage();
  ~MavlinkLandingStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;

  engine::Input<VehicleCommand> command{this, "command"};

  // The driver half's record of the mission's command.
  struct Order {
    VehicleCommand cmd;
    TimeNs stamp_ns = 0;  // the frame's (the mission's clock)
    TimeNs mono_ns = 0;   // when process() handed it over
  };
  struct Counts {
    std::uint64_t targets = 0, setpoints = 0, commands = 0, accepted = 0, refused = 0,
                  timed_out = 0, paused_ticks = 0, orders = 0, orders_dropped = 0;
  };
  Counts counts() const;
  const mavlink::Link* link() const { return link_.get(); }

 private:
  class Client;
  Config config_;
  std::shared_ptr<mavlink::Link> link_;
  std::unique_ptr<Client> client_;
  std::unique_ptr<engine::SpscQueue<Order>> orders_;  // process() -> link thread
  std::uint64_t dropped_ = 0;
  mavlink::Link::Counters link_counters_;
};

// sim_autopilot — a small simulated autopilot between sim_flight and the MAVLink stages: it
// stands where PX4 would (graphs/px4_landing.yaml), on its own link.
//   inputs   status (VehicleStatus: sim_flight's vehicle)
//   outputs  command (VehicleCommand, to sim_flight over a delayed edge)
//   link     url (default udpout://127.0.0.1:14540: PX4 SITL's onboard link), ids 1/1, a
//            quadrotor HEARTBEAT; ODOMETRY (LOCAL_NED / BODY_FRD, stamped with the
//            simulator's clock), EXTENDED_SYS_STATE and MISSION_CURRENT once per frame;
//            TIMESYNC and every COMMAND_LONG answered
//   flies    its mission first, once it hears the companion: take-off to the survey's start
//            and the scenario's survey, then a hold (MISSION_STATE_COMPLETE). Then as PX4
//            does: OFFBOARD (on MAV_CMD_DO_SET_MODE) flies each SET_POSITION_TARGET_LOCAL_NED
//            (position + velocity from its time on), holding after offboard_loss_s without
//            one; AUTO.PRECLAND flies over the newest LANDING_TARGET (within
//            precland_acceptance_m) and descends onto it at land_speed_mps, holding where it
//            is when none came for a second; AUTO.LAND (MAV_CMD_NAV_LAND) descends where it
//            is; AUTO.LOITER holds. On the ground after a flight: motors off
//   modes    PX4's custom modes (main 4 AUTO: sub 3 LOITER, 6 LAND, 9 PRECLAND; main 6
//            OFFBOARD) and ArduPilot's (4 GUIDED, 9 LAND, 17 BRAKE) are both understood
class SimAutopilotStage final : public engine::Stage {
 public:
  struct Config : MavlinkLinkParams {
    Config() { url = "udpout://127.0.0.1:14540"; }
    double land_speed_mps = 0.5;
    double precland_acceptance_m = 0.1;
    double offboard_loss_s = 1.0;
  };
  SimAutopilotStage();
  ~SimAutopilotStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;

  engine::Input<VehicleStatus> status{this, "status"};
  engine::Output<VehicleCommand> command{this, "command"};

  enum class Mode : std::uint8_t {
    kWaiting,
    kTakeoff,
    kSurvey,
    kLoiter,
    kOffboard,
    kPrecland,
    kLand,
    kLanded
  };
  Mode mode() const { return mode_; }

  // Records between the stage and its driver half.
  struct Telemetry {
    TimeNs stamp_ns = 0;
    Transform T_W_B = Transform::Identity();
    Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
    std::uint8_t landed_state = 0, mission_state = 0;
  };
  struct Input {
    enum class Kind : std::uint8_t { kSetpoint, kTarget, kMode, kLand } kind = Kind::kSetpoint;
    TimeNs rx_ns = 0;
    Eigen::Vector3d p_W = Eigen::Vector3d::Zero(), v_W = Eigen::Vector3d::Zero();
    double yaw_W = 0.0;
    bool has_velocity = false, has_yaw = false;
    TimeNs t_ns = 0;  // a setpoint's time_boot_ms, on the frames' clock
    Mode mode = Mode::kLoiter;
  };

 private:
  class Client;
  void fly(const VehicleStatus& s, TimeNs t);
  void new_plan(VehicleCommand::Mode m, const Eigen::Vector3d& hold, TimeNs t);
  // A descent at land_speed_mps over xy from height z on.
  void descend(const Eigen::Vector2d& xy, double z, TimeNs t);

  Config config_;
  std::shared_ptr<mavlink::Link> link_;
  std::unique_ptr<Client> client_;
  std::unique_ptr<engine::SpscQueue<Telemetry>> telemetry_;  // process() -> link thread
  std::unique_ptr<engine::SpscQueue<Input>> inputs_;         // link thread -> process()
  Mode mode_ = Mode::kWaiting;
  VehicleCommand cmd_;
  bool airborne_ = false, survey_done_ = false, have_target_ = false;
  Input setpoint_, target_;
  Eigen::Vector2d land_xy_ = Eigen::Vector2d::Zero();
  TimeNs setpoint_mono_ns_ = 0, target_mono_ns_ = 0;
};

void register_mavlink_stages(engine::StageRegistry& r);

}  // namespace alight::drivers
