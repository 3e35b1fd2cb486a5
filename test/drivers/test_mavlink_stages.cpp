// The MAVLink stages against a fake autopilot on loopback UDP (an in-process Link playing
// PX4): the frame conversions on known rotations, mavlink_odometry's poses at the frames'
// stamps and its status, mavlink_landing's LANDING_TARGET, modes, setpoints and NAV_LAND, a
// lost link, and the mission's hold while the link is lost.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <vector>

#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/mavlink_frames.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/mission_stage.hpp"
#include "mavlink_test_util.hpp"

namespace alight::drivers {
namespace {

namespace mav = mavlink;
using engine::ParamTable;
using mav::testing::free_udp_port;
using mav::testing::wait_until;
constexpr double kPi = 3.14159265358979323846;

// --- frames ---------------------------------------------------------------------------

Eigen::Quaterniond ned_rotation(double yaw, double pitch, double roll) {  // ZYX, FRD into NED
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
}
Eigen::Matrix3d w_b(const Eigen::Quaterniond& q_ned_frd) {
  return mav::ned_frd_to_w_b(q_ned_frd).toRotationMatrix();
}

TEST(MavlinkFrames, PositionsNorthEastDownAreWorldYXMinusZ) {
  EXPECT_TRUE(mav::ned_to_w({1, 0, 0}).isApprox(Eigen::Vector3d(0, 1, 0)));   // north: +y
  EXPECT_TRUE(mav::ned_to_w({0, 1, 0}).isApprox(Eigen::Vector3d(1, 0, 0)));   // east: +x
  EXPECT_TRUE(mav::ned_to_w({0, 0, 1}).isApprox(Eigen::Vector3d(0, 0, -1)));  // down: -z
  const Eigen::Vector3d p(1.5, -2.25, -3.0);
  EXPECT_TRUE(mav::w_to_ned(mav::ned_to_w(p)).isApprox(p));
  EXPECT_TRUE(mav::frd_to_b({1, 1, 1}).isApprox(Eigen::Vector3d(1, -1, -1)));
}

TEST(MavlinkFrames, KnownAttitudes) {
  const Eigen::Vector3d fwd = Eigen::Vector3d::UnitX(), left = Eigen::Vector3d::UnitY(),
                        up = Eigen::Vector3d::UnitZ();
  // Level, facing north: forward is +y_W (north), left is -x_W (west), up is up.
  Eigen::Matrix3d R = w_b(Eigen::Quaterniond::Identity());
  EXPECT_TRUE((R * fwd).isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_TRUE((R * left).isApprox(Eigen::Vector3d(-1, 0, 0)));
  EXPECT_TRUE((R * up).isApprox(Eigen::Vector3d(0, 0, 1)));
  // Facing east (heading 90°): the body is the world's axes.
  R = w_b(ned_rotation(kPi / 2, 0, 0));
  EXPECT_TRUE(R.isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  // Facing west: forward is -x_W.
  EXPECT_TRUE((w_b(ned_rotation(-kPi / 2, 0, 0)) * fwd).isApprox(Eigen::Vector3d(-1, 0, 0)));
  // Nose up 20° (positive pitch in FRD) facing north: forward climbs.
  R = w_b(ned_rotation(0, 20 * kPi / 180, 0));
  EXPECT_NEAR((R * fwd).z(), std::sin(20 * kPi / 180), 1e-12);
  EXPECT_NEAR((R * fwd).y(), std::cos(20 * kPi / 180), 1e-12);
  // Right wing down 30° (positive roll in FRD): the left wing rises.
  R = w_b(ned_rotation(0, 0, 30 * kPi / 180));
  EXPECT_NEAR((R * left).z(), 0.5, 1e-12);
  EXPECT_NEAR((R * fwd).z(), 0.0, 1e-12);
  // Headings: the yaw of R_W_B, as sim_flight and the mission read it, is pi/2 - heading.
  for (double psi : {0.0, 0.3, kPi / 2, 2.5, -1.0, kPi}) {
    SCOPED_TRACE(psi);
    const Eigen::Matrix3d Ry = w_b(ned_rotation(psi, 0, 0));
    const double yaw = std::atan2(Ry(1, 0), Ry(0, 0));
    EXPECT_NEAR(std::remainder(yaw - mav::yaw_ned_to_w(psi), 2 * kPi), 0, 1e-12);
    EXPECT_NEAR(std::remainder(mav::yaw_w_to_ned(yaw) - psi, 2 * kPi), 0, 1e-12);
  }
}

TEST(MavlinkFrames, AttitudesRoundTrip) {
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond::UnitRandom();
    const Eigen::Quaterniond back = mav::w_b_to_ned_frd(mav::ned_frd_to_w_b(q));
    EXPECT_NEAR(std::abs(back.dot(q)), 1.0, 1e-12);
    // A body vector reaches the same world vector either way.
    const Eigen::Vector3d v_frd(0.3, -0.2, 0.9);
    EXPECT_TRUE((mav::ned_frd_to_w_b(q) * mav::frd_to_b(v_frd)).isApprox(mav::ned_to_w(q * v_frd)));
  }
}

// --- a fake autopilot -----------------------------------------------------------------

// PX4 at the other end of a loopback link: heartbeats (while `alive`), ODOMETRY along a
// circle at 50 Hz on its clock (CLOCK_MONOTONIC, so TIMESYNC finds no offset), landed and
// mission states, and a COMMAND_ACK for every COMMAND_LONG.
class FakeAutopilot final : public mav::LinkClient {
 public:
  static constexpr double kRadius = 2.0, kOmega = 0.8, kDown = -3.0;
  static Eigen::Vector3d position_ned(double t) {
    return {kRadius * std::cos(kOmega * t), kRadius * std::sin(kOmega * t), kDown};
  }
  static Eigen::Quaterniond attitude_ned(double t) {  // heading along the circle, tilted in
    return ned_rotation(kOmega * t + kPi / 2, 0.05, 0.1);
  }

  explicit FakeAutopilot(int port) {
    mav::Link::Config c = mav::testing::autopilot_config(port);
    c.heartbeat_hz = 0;  // ours, below: they stop when `alive` is false
    EXPECT_TRUE(mav::Link::open(c, &link_).is_ok());
    t0_ = engine::monotonic_now_ns();
    link_->attach(this);
  }
  ~FakeAutopilot() override { link_->detach(this); }

  void on_frame(const mav::Frame& f, TimeNs, mav::LinkSender& out) override {
    std::lock_guard<std::mutex> lock(mu);
    if (f.msgid == mav::LandingTarget::kId) {
      mav::LandingTarget m;
      (void)mav::decode(f, &m);
      targets.push_back(m);
    } else if (f.msgid == mav::SetPositionTargetLocalNed::kId) {
      mav::SetPositionTargetLocalNed m;
      (void)mav::decode(f, &m);
      setpoints.push_back(m);
    } else if (f.msgid == mav::CommandLong::kId) {
      mav::CommandLong m;
      (void)mav::decode(f, &m);
      commands.push_back(m);
      mav::CommandAck a;
      a.command = m.command;
      a.result = m.command == refuse ? 4 : 0;  // MAV_RESULT_FAILED or ACCEPTED
      if (m.command != ignore) (void)out.send(a);
    }
  }
  void on_tick(TimeNs now, mav::LinkSender& out) override {
    if (!alive.load()) return;
    if (++ticks_ % 5 == 1) {  // 10 Hz
      mav::Heartbeat hb;
      hb.type = mav::kMavTypeQuadrotor;
      hb.autopilot = mav::kMavAutopilotPx4;
      hb.base_mode = mav::kMavModeFlagSafetyArmed;
      (void)out.send(hb);
      mav::ExtendedSysState e;
      e.landed_state = 2;  // in the air
      (void)out.send(e);
      mav::MissionCurrent mc;
      mc.mission_state = mission_state.load();
      (void)out.send(mc);
    }
    if (!odometry.load()) return;
    const double t = (now - t0_) / 1e9;
    mav::Odometry o;
    o.time_usec = static_cast<std::uint64_t>(now / 1000);
    o.frame_id = 1;
    o.child_frame_id = 12;
    const Eigen::Vector3d p = position_ned(t);
    const Eigen::Quaterniond q = attitude_ned(t);
    const Eigen::Vector3d v_ned(-kRadius * kOmega * std::sin(kOmega * t),
                                kRadius * kOmega * std::cos(kOmega * t), 0);
    const Eigen::Vector3d v_frd = q.conjugate() * v_ned;
    // The heading turns at omega about NED's z (the tilt is fixed): that, in the body frame.
    const Eigen::Vector3d w_frd = q.conjugate() * Eigen::Vector3d(0, 0, kOmega);
    o.rollspeed = static_cast<float>(w_frd.x());
    o.pitchspeed = static_cast<float>(w_frd.y());
    o.yawspeed = static_cast<float>(w_frd.z());
    o.x = static_cast<float>(p.x());
    o.y = static_cast<float>(p.y());
    o.z = static_cast<float>(p.z());
    o.q = {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
           static_cast<float>(q.z())};
    o.vx = static_cast<float>(v_frd.x());
    o.vy = static_cast<float>(v_frd.y());
    o.vz = static_cast<float>(v_frd.z());
    (void)out.send(o);
  }
  double tick_hz() const override { return 50.0; }
  double seconds(TimeNs mono) const { return (mono - t0_) / 1e9; }

  std::atomic<bool> alive{true}, odometry{true};
  std::atomic<std::uint8_t> mission_state{3};
  std::uint16_t refuse = 0, ignore = 0;  // under mu
  std::mutex mu;
  std::vector<mav::LandingTarget> targets;
  std::vector<mav::SetPositionTargetLocalNed> setpoints;
  std::vector<mav::CommandLong> commands;

 private:
  std::shared_ptr<mav::Link> link_;
  TimeNs t0_ = 0;
  int ticks_ = 0;
};

// --- test stages ----------------------------------------------------------------------

using TestCamera = mav::testing::EngineClockCamera<true>;
using mav::testing::PoseSink;
using Seen = PoseSink::Seen;

// The mission's commands, scripted by frame (see LandingScript below).
class TestMission final : public engine::Stage {
 public:
  struct Config {
    std::int64_t count = 40;
    std::string script = "precland";
  };
  static void declare(ParamTable<Config>& t) {
    t.add("count", &Config::count, "", "frames");
    t.add("script", &Config::script, "which commands");
  }
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(engine::Context& ctx) override;
  engine::Output<VehicleCommand> command{this, "command"};
  static VehicleCommand approach(TimeNs t0);
  TimeNs t0() const { return t0_; }

 private:
  Config config_;
  std::int64_t next_ = 0;
  TimeNs t0_ = -1;
};

const Eigen::Vector3d kSite(3.0, -1.0, 0.2);

VehicleCommand TestMission::approach(TimeNs t0) {
  VehicleCommand c;
  c.mode = VehicleCommand::Mode::kTrajectory;
  kernels::TrajectoryState a, b;
  a.position = Eigen::Vector3d(0, 0, 3);
  b.position = kSite + Eigen::Vector3d(0, 0, 2);
  c.segment = kernels::solve_snap_segment(a, b, 2.0);
  c.hold_W = b.position;
  c.t0_ns = t0;
  c.yaw_rad = 0.4;
  c.has_site = true;
  c.site_W = kSite;
  return c;
}

// Frames 0-4: the survey (no site); then the approach (a site; its 2 s leg from frame 0's
// time); the last 10 frames of "offboard": the touchdown leg (ending below the site).
Status TestMission::process(engine::Context& ctx) {
  if (next_ >= config_.count) return Status(StatusCode::kEndOfStream, "");
  const TimeNs now = ctx.now_ns();
  if (t0_ < 0) t0_ = now;
  auto m = command.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "pool");
  if (next_ < 5) {
    m->mode = VehicleCommand::Mode::kSurvey;
  } else {
    *m = approach(t0_);
    if (config_.script == "offboard" && next_ >= config_.count - 10) {
      // The touchdown leg: from the hover point to 0.15 m below the site, in a second.
      kernels::TrajectoryState a, b;
      a.position = kSite + Eigen::Vector3d(0, 0, 2);
      b.position = kSite - Eigen::Vector3d(0, 0, 0.15);
      b.velocity = Eigen::Vector3d(0, 0, -0.25);
      m->segment = kernels::solve_snap_segment(a, b, 1.0);
      m->hold_W = b.position;
      m->t0_ns = t0_ + (config_.count - 10) * 100 * kNsPerMs;
    }
  }
  ++next_;
  command.publish(std::move(m));
  return Status::ok();
}

engine::StageRegistry test_registry() {
  engine::StageRegistry r;
  stages::register_builtin_stages(r);
  register_driver_stages(r);
  r.add<TestCamera>("test_camera", "frames on the engine's clock");
  r.add<PoseSink>("pose_sink", "keeps posed frames and statuses");
  r.add<TestMission>("test_mission", "scripted commands");
  return r;
}

std::unique_ptr<engine::Graph> build(const std::string& yaml, engine::StageRegistry& r) {
  engine::GraphSpec spec;
  Status s = engine::parse_graph(yaml, "test.yaml", &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  std::unique_ptr<engine::Graph> g;
  s = engine::Graph::build(std::move(spec), r, &g);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return g;
}

engine::RunSummary run(engine::Graph& g) {
  engine::Runtime rt(g);
  engine::RunOptions o;
  o.quiet = true;
  o.warmup_frames = 5;
  EXPECT_TRUE(rt.run(o).is_ok());
  return rt.summary();
}

std::uint64_t allocs_of(const engine::RunSummary& s, const std::string& node) {
  for (const auto& n : s.nodes)
    if (n.name == node) return n.allocs_after_warmup;
  return ~0ull;
}

// --- mavlink_odometry -----------------------------------------------------------------

TEST(MavlinkOdometry, PosesFramesAtTheirStampsAndSaysWhenTheLinkIsLost) {
  const int port = free_udp_port();
  FakeAutopilot ap(port);
  ap.mission_state = 5;  // its survey mission is complete
  engine::StageRegistry r = test_registry();
  const std::string url = "udpin://127.0.0.1:" + std::to_string(port);
  auto g = build(
      "name: t\nnodes:\n"
      "  - {name: cam, stage: test_camera, rate_hz: 20, params: {count: 60}}\n"
      "  - {name: odo, stage: mavlink_odometry, params: {url: '" +
          url +
          "', link_timeout_s: 0.5, request_hz: 0}}\n"
          "  - {name: sink, stage: pose_sink}\n"
          "edges:\n"
          "  - {from: cam.frame, to: odo.frame}\n"
          "  - {from: odo.frame, to: sink.frame}\n"
          "  - {from: odo.status, to: sink.status}\n",
      r);
  ASSERT_TRUE(g);
  std::atomic<TimeNs> silent_at{0};
  std::thread stopper([&] {  // the autopilot goes silent two seconds in
    std::this_thread::sleep_for(std::chrono::milliseconds(2000));
    ap.alive = false;
    ap.odometry = false;
    silent_at = engine::monotonic_now_ns();
  });
  const engine::RunSummary summary = run(*g);
  stopper.join();
  auto* odo = static_cast<MavlinkOdometryStage*>(g->find("odo")->stage.get());
  const auto& seen = static_cast<PoseSink*>(g->find("sink")->stage.get())->seen;
  ASSERT_EQ(seen.size(), 60u);
  const double silent_s = ap.seconds(silent_at.load());
  int checked = 0, lost_after = 0;
  for (const Seen& s : seen) {
    const double t = ap.seconds(s.stamp_ns);
    EXPECT_EQ(s.status.odometry.stamp_ns, s.stamp_ns);
    SCOPED_TRACE(t);
    if (t > silent_s + 0.1 + 0.05) {  // stale odometry, then no heartbeat: lost
      EXPECT_TRUE(s.status.link_lost);
      ++lost_after;
      continue;
    }
    if (s.status.link_lost || t < 0.5) continue;  // TIMESYNC settling; the edge of the silence
    ++checked;
    // Interpolated, or extrapolated up to 0.1 s with the velocity and the body rates.
    const double tol = t > silent_s ? 5e-3 + 0.1 * (t - silent_s) : 5e-3;
    const Eigen::Vector3d want = mav::ned_to_w(FakeAutopilot::position_ned(t));
    EXPECT_LT((s.T_W_B.translation() - want).norm(), tol);
    const Eigen::Quaterniond q_want = mav::ned_frd_to_w_b(FakeAutopilot::attitude_ned(t));
    EXPECT_LT(Eigen::Quaterniond(s.T_W_B.linear()).angularDistance(q_want), tol);
    EXPECT_TRUE(s.status.odometry.T_W_B.isApprox(s.T_W_B));
    EXPECT_NEAR(s.status.velocity_W.norm(), FakeAutopilot::kRadius * FakeAutopilot::kOmega, 0.02);
    EXPECT_FALSE(s.status.on_ground);
    EXPECT_TRUE(s.status.survey_done);
    EXPECT_TRUE(s.status.survey_start_W.isApprox(s.T_W_B.translation()));
  }
  EXPECT_GT(checked, 20);
  EXPECT_GT(lost_after, 5);
  EXPECT_EQ(odo->counts().stale + odo->counts().no_pose > 0, true);
  EXPECT_EQ(allocs_of(summary, "odo"), 0u);
  EXPECT_NE(odo->report_json().find("\"losses\": 1"), std::string::npos) << odo->report_json();
}

// --- mavlink_landing ------------------------------------------------------------------

struct LandingRun {
  std::vector<mav::LandingTarget> targets;
  std::vector<mav::SetPositionTargetLocalNed> setpoints;
  std::vector<mav::CommandLong> commands;
  MavlinkLandingStage::Counts counts;
  std::string report;
  TimeNs mission_t0 = 0;
};

LandingRun fly_landing(const std::string& mode, int frames, std::uint16_t refuse = 0,
                       bool lose_link = false, const std::string& autopilot = "px4") {
  const int port = free_udp_port();
  FakeAutopilot ap(port);
  {
    std::lock_guard<std::mutex> lock(ap.mu);  // its link thread reads it
    ap.refuse = refuse;
  }
  engine::StageRegistry r = test_registry();
  const std::string url = "udpin://127.0.0.1:" + std::to_string(port);
  auto g = build(
      "name: t\nnodes:\n"
      "  - {name: mission, stage: test_mission, rate_hz: 10, params: {count: " +
          std::to_string(frames) + ", script: " + mode +
          "}}\n"
          "  - {name: land, stage: mavlink_landing, params: {url: '" +
          url + "', mode: " + mode + ", autopilot: " + autopilot +
          ", rate_hz: 25, link_timeout_s: 0.4, command_timeout_s: 0.2}}\n"
          "edges:\n"
          "  - {from: mission.command, to: land.command}\n",
      r);
  LandingRun out;
  if (!g) return out;
  std::thread stopper;
  if (lose_link)
    stopper = std::thread([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(1500));
      ap.alive = false;
    });
  const engine::RunSummary summary = run(*g);
  if (stopper.joinable()) stopper.join();
  EXPECT_EQ(allocs_of(summary, "land"), 0u);
  auto* land = static_cast<MavlinkLandingStage*>(g->find("land")->stage.get());
  out.counts = land->counts();
  out.report = land->report_text();
  out.mission_t0 = static_cast<TestMission*>(g->find("mission")->stage.get())->t0();
  std::lock_guard<std::mutex> lock(ap.mu);
  out.targets = ap.targets;
  out.setpoints = ap.setpoints;
  out.commands = ap.commands;
  return out;
}

TEST(MavlinkLanding, PreclandSendsTheSiteAndSwitchesToPrecisionLand) {
  const LandingRun r = fly_landing("precland", 30);  // 3 s: 0.5 s survey, 2.5 s approach
  ASSERT_FALSE(r.targets.empty()) << r.report;
  const Eigen::Vector3d want = mav::w_to_ned(kSite);
  for (const auto& t : r.targets) {
    EXPECT_EQ(t.frame, 1);  // MAV_FRAME_LOCAL_NED
    EXPECT_EQ(t.position_valid, 1);
    EXPECT_FLOAT_EQ(t.x, static_cast<float>(want.x()));
    EXPECT_FLOAT_EQ(t.y, static_cast<float>(want.y()));
    EXPECT_FLOAT_EQ(t.z, static_cast<float>(want.z()));
  }
  // About 2.5 s at 25 Hz (the rate itself is the peer test's bar).
  EXPECT_GT(r.targets.size(), 45u);
  EXPECT_LT(r.targets.size(), 75u);
  ASSERT_EQ(r.commands.size(), 1u) << r.report;
  EXPECT_EQ(r.commands[0].command, 176);  // DO_SET_MODE AUTO.PRECLAND
  EXPECT_EQ(r.commands[0].param[1], 4);
  EXPECT_EQ(r.commands[0].param[2], 9);
  EXPECT_EQ(r.counts.accepted, 1u);
  EXPECT_TRUE(r.setpoints.empty());
}

TEST(MavlinkLanding, ForArduPilotTheTargetIsTheLineOfSightInTheBodyFrame) {
  const LandingRun r = fly_landing("precland", 30, 0, false, "ardupilot");
  ASSERT_GT(r.targets.size(), 20u) << r.report;
  for (const auto& t : r.targets) {
    EXPECT_EQ(t.frame, 12);  // MAV_FRAME_BODY_FRD
    EXPECT_EQ(t.position_valid, 1);
    const Eigen::Vector3d v(t.x, t.y, t.z);
    EXPECT_NEAR(t.distance, v.norm(), 1e-4);
    EXPECT_GT(t.z, 0);  // below
    // The vehicle flies a circle 3 m up, tilted 0.1 rad at most; the site is 2.8 m below it.
    EXPECT_NEAR(v.z(), 2.8, 0.4);
    EXPECT_LT(v.norm(), std::hypot(2.8, 3.0 + 1.0 + 2.0) + 0.1);  // within the circle's reach
  }
  // The mode for ArduPilot's precision landing: LAND.
  ASSERT_EQ(r.commands.size(), 1u);
  EXPECT_EQ(r.commands[0].param[1], 9);
}

TEST(MavlinkLanding, OffboardStreamsThePlanThenLands) {
  const LandingRun r = fly_landing("offboard", 40);
  ASSERT_GT(r.setpoints.size(), 30u) << r.report;
  // Setpoints follow the approach leg: each is the leg at its own time stamp (until the
  // touchdown leg, frame 30 of 40).
  const VehicleCommand leg = TestMission::approach(r.mission_t0);
  int matched = 0;
  for (const auto& s : r.setpoints) {
    EXPECT_EQ(s.coordinate_frame, 1);
    const TimeNs t = static_cast<TimeNs>(s.time_boot_ms) * kNsPerMs;
    if (t > r.mission_t0 + 2500 * kNsPerMs) continue;
    const kernels::TrajectoryState want = leg.segment.sample((t - leg.t0_ns) / 1e9);
    const Eigen::Vector3d got = mav::ned_to_w(Eigen::Vector3d(s.x, s.y, s.z));
    // time_boot_ms is cut to the millisecond: a millisecond of the leg's speed and
    // acceleration.
    EXPECT_LT((got - want.position).norm(), 5e-3) << (t - leg.t0_ns) / 1e9;
    const Eigen::Vector3d v = mav::ned_to_w(Eigen::Vector3d(s.vx, s.vy, s.vz));
    EXPECT_LT((v - want.velocity).norm(), 1e-2);
    EXPECT_NEAR(s.yaw, mav::yaw_w_to_ned(0.4), 1e-6);
    ++matched;
  }
  EXPECT_GT(matched, 30);
  // The setpoints reach the site's hover point at the end of the leg.
  const Eigen::Vector3d end = mav::ned_to_w(
      Eigen::Vector3d(r.setpoints.back().x, r.setpoints.back().y, r.setpoints.back().z));
  EXPECT_LT((end - leg.hold_W).norm(), 0.05);
  // OFFBOARD after half a second of setpoints, then NAV_LAND for the touchdown leg.
  std::vector<std::uint16_t> ids;
  for (const auto& c : r.commands) ids.push_back(c.command);
  ASSERT_EQ(ids.size(), 2u) << r.report;
  EXPECT_EQ(ids[0], 176);
  EXPECT_EQ(r.commands[0].param[1], 6);
  EXPECT_EQ(ids[1], 21);
  EXPECT_EQ(r.counts.accepted, 2u);
}

TEST(MavlinkLanding, ARefusedLandFallsBackToTheTouchdownLeg) {
  const LandingRun r = fly_landing("offboard", 40, /*refuse=*/21);
  EXPECT_EQ(r.counts.refused, 1u) << r.report;
  // After the refusal the touchdown leg is flown by setpoints: the last ones are the site's.
  const Eigen::Vector3d last = mav::ned_to_w(
      Eigen::Vector3d(r.setpoints.back().x, r.setpoints.back().y, r.setpoints.back().z));
  EXPECT_LT((last.head<2>() - kSite.head<2>()).norm(), 0.05);
}

TEST(MavlinkLanding, StopsCommandingWhileTheLinkIsLost) {
  const LandingRun r = fly_landing("precland", 35, 0, /*lose_link=*/true);
  ASSERT_FALSE(r.targets.empty());
  // Heartbeats stop at 1.5 s; the link is lost 0.4 s later; nothing is sent after that (the
  // autopilot's end still listens).
  EXPECT_GT(r.counts.paused_ticks, 20u) << r.report;
  EXPECT_LT(r.targets.size(), 25u * 1.5 + 5) << r.report;
}

// --- the mission holds while the link is lost ------------------------------------------

// VehicleStatus and an empty map, scripted: airborne at the survey's start; the link lost
// from frame 40 to 60.
class StatusScript final : public engine::Stage {
 public:
  struct Config {
    std::int64_t lose_at = 40, back_at = 60, count = 200;
    bool on_ground = false;
  };
  static void declare(ParamTable<Config>& t) {
    t.add("lose_at", &Config::lose_at, "", "");
    t.add("back_at", &Config::back_at, "", "");
    t.add("count", &Config::count, "", "");
    t.add("on_ground", &Config::on_ground, "");
  }
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(engine::Context& ctx) override {
    if (next_ >= config_.count) return Status(StatusCode::kEndOfStream, "");
    const TimeNs t = next_ * 100 * kNsPerMs;  // 10 Hz
    ctx.set_stamp_ns(t);
    auto s = status.acquire();
    auto u = update.acquire();
    if (!s || !u) return Status(StatusCode::kResourceExhausted, "pool");
    s->odometry.stamp_ns = t;
    s->odometry.T_W_B = Transform::Identity();
    s->odometry.T_W_B.translation() = Eigen::Vector3d(1, 2, config_.on_ground ? 0 : 3);
    s->velocity_W.setZero();
    s->on_ground = config_.on_ground;
    s->survey_start_W = Eigen::Vector3d(1, 2, 3);
    s->link_lost = next_ >= config_.lose_at && next_ < config_.back_at;
    u->map = nullptr;
    ++next_;
    status.publish(std::move(s));
    update.publish(std::move(u));
    return Status::ok();
  }
  engine::Output<VehicleStatus> status{this, "status"};
  engine::Output<GridUpdate> update{this, "update"};

 private:
  Config config_;
  std::int64_t next_ = 0;
};

class CommandLog final : public engine::Stage {
 public:
  struct Config {};
  static void declare(ParamTable<Config>&) {}
  Status configure(const Config&) {
    log.reserve(1000);
    return Status::ok();
  }
  Status process(engine::Context&) override {
    log.push_back(command.get());
    return Status::ok();
  }
  engine::Input<VehicleCommand> command{this, "command"};
  std::vector<VehicleCommand> log;
};

stages::MissionStage* fly_mission(const std::string& params, std::unique_ptr<engine::Graph>* g,
                                  std::vector<VehicleCommand>* log) {
  engine::StageRegistry r = test_registry();
  r.add<StatusScript>("status_script", "");
  r.add<CommandLog>("command_log", "");
  *g = build(
      "name: t\nclock: replay\nnodes:\n"
      "  - {name: src, stage: status_script, thread: a, params: {" +
          params +
          "}}\n"
          "  - {name: mission, stage: mission, thread: a,\n"
          "     params: {survey_min_s: 1, survey_max_s: 2, select_wait_s: 1.5}}\n"
          "  - {name: log, stage: command_log, thread: a}\n"
          "edges:\n"
          "  - {from: src.status, to: mission.status}\n"
          "  - {from: src.update, to: mission.update}\n"
          "  - {from: mission.command, to: log.command}\n",
      r);
  if (!*g) return nullptr;
  engine::Runtime rt(**g);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  EXPECT_TRUE(rt.run(o).is_ok());
  *log = static_cast<CommandLog*>((*g)->find("log")->stage.get())->log;
  return static_cast<stages::MissionStage*>((*g)->find("mission")->stage.get());
}

TEST(MissionLinkLoss, HoldsWhileTheLinkIsLostAndCountsTheHoldFromItsReturn) {
  std::unique_ptr<engine::Graph> g;
  std::vector<VehicleCommand> log;
  // Survey from about frame 5 on; the link lost at frame 14 (in the survey), back at 40.
  stages::MissionStage* m = fly_mission("lose_at: 14, back_at: 40, count: 80", &g, &log);
  ASSERT_TRUE(m);
  ASSERT_EQ(log.size(), 80u);
  int hold_at = -1;
  for (int i = 0; i < m->transitions(); ++i) {
    const auto& t = m->transition(i);
    if (t.to == stages::MissionState::kHold && hold_at < 0) {
      hold_at = i;
      EXPECT_NE(std::string(t.reason.data()).find("link to the autopilot is lost"),
                std::string::npos)
          << t.reason.data();
      EXPECT_NEAR(t.t_s, 1.4, 1e-9);
    }
  }
  ASSERT_GE(hold_at, 0) << m->report_text();
  // While lost: one hold, at the vehicle, no new plan.
  for (int k = 15; k < 40; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(log[k].mode, VehicleCommand::Mode::kHold);
    EXPECT_EQ(log[k].plan_id, log[14].plan_id);
    EXPECT_TRUE(log[k].hold_W.isApprox(Eigen::Vector3d(1, 2, 3)));
    EXPECT_FALSE(log[k].has_site);
  }
  // Back at 4.0 s: no safe site (the map is empty), so the hold gives up select_wait_s
  // (1.5 s) after the link's return, not after the loss.
  EXPECT_EQ(m->state(), stages::MissionState::kGiveUp) << m->report_text();
  const auto& last = m->transition(m->transitions() - 1);
  EXPECT_EQ(last.to, stages::MissionState::kGiveUp);
  EXPECT_GT(last.t_s, 4.0 + 1.5 - 1e-9) << m->report_text();
  EXPECT_LT(last.t_s, 4.0 + 1.5 + 0.25) << m->report_text();
}

TEST(MissionLinkLoss, OnTheGroundBeforeTakeOffItJustWaits) {
  std::unique_ptr<engine::Graph> g;
  std::vector<VehicleCommand> log;
  stages::MissionStage* m =
      fly_mission("lose_at: 0, back_at: 30, count: 30, on_ground: true", &g, &log);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->state(), stages::MissionState::kTakeoff) << m->report_text();
  EXPECT_EQ(m->transitions(), 0) << m->report_text();
}

}  // namespace
}  // namespace alight::drivers
