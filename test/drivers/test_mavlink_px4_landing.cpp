// graphs/px4_landing.yaml: the closed-loop mission with the simulated vehicle behind a MAVLink
// link (sim_autopilot at PX4's end, mavlink_odometry and mavlink_landing at the companion's).
// The graph builds as shipped, differs from graphs/mission.yaml only in its source and sink
// nodes, and flies a whole mission to a safe touchdown in real time (about a minute).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/drivers/sim_flight.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/mission_stage.hpp"
#include "mavlink_test_util.hpp"

namespace alight {
namespace {

const std::string kSrc = ALIGHT_SOURCE_DIR;

engine::GraphSpec load(const std::string& file) {
  engine::GraphSpec spec;
  const Status s = engine::load_graph_file(kSrc + "/" + file, &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return spec;
}

engine::StageRegistry registry() {
  engine::StageRegistry r;
  stages::register_builtin_stages(r);
  drivers::register_driver_stages(r);
  return r;
}

TEST(Px4Landing, DiffersFromTheMissionGraphOnlyInItsSourcesAndSinks) {
  const engine::GraphSpec px4 = load("graphs/px4_landing.yaml");
  const engine::GraphSpec sim = load("graphs/mission.yaml");
  std::set<std::string> px4_nodes, sim_nodes;
  for (const auto& n : px4.nodes) px4_nodes.insert(n.name + ":" + n.type);
  for (const auto& n : sim.nodes) sim_nodes.insert(n.name + ":" + n.type);
  std::set<std::string> only_px4, only_sim;
  for (const auto& n : px4_nodes)
    if (!sim_nodes.count(n)) only_px4.insert(n);
  for (const auto& n : sim_nodes)
    if (!px4_nodes.count(n)) only_sim.insert(n);
  EXPECT_TRUE(only_sim.empty());
  EXPECT_EQ(only_px4, (std::set<std::string>{"autopilot:sim_autopilot", "odometry:mavlink_odometry",
                                             "landing:mavlink_landing"}));
  // The pipeline's nodes have the same parameters.
  for (const auto& a : px4.nodes)
    for (const auto& b : sim.nodes)
      if (a.name == b.name && a.name != "driver" && a.name != "map_report") {
        std::ostringstream pa, pb;
        pa << a.params;
        pb << b.params;
        EXPECT_EQ(pa.str(), pb.str()) << a.name;
      }
}

TEST(Px4Landing, TheShippedGraphBuilds) {
  const std::filesystem::path was = std::filesystem::current_path();
  std::filesystem::current_path(kSrc);  // the graph names its scenario and model so
  engine::StageRegistry r = registry();
  std::unique_ptr<engine::Graph> g;
  const Status s = engine::Graph::build(load("graphs/px4_landing.yaml"), r, &g);
  EXPECT_TRUE(s.is_ok()) << s.message();
  std::filesystem::current_path(was);
}

TEST(Px4Landing, FliesTheMissionThroughTheLinkToASafeTouchdown) {
  engine::GraphSpec spec = load("graphs/px4_landing.yaml");
  const int port = drivers::mavlink::testing::free_udp_port();
  const std::string p = std::to_string(port);
  for (const std::string& kv :
       {"driver.scenario=" + kSrc + "/graphs/scenarios/hall_high_density_low.yaml",
        std::string("segment.mode=ground_truth"), std::string("mission.survey_min_s=8"),
        "map_report.out_dir=" + ::testing::TempDir() + "/alight_px4_landing",
        "autopilot.url=udpout://127.0.0.1:" + p, "odometry.url=udpin://127.0.0.1:" + p,
        "landing.url=udpin://127.0.0.1:" + p})
    ASSERT_TRUE(engine::apply_param_override(spec, kv).is_ok()) << kv;
  engine::StageRegistry r = registry();
  std::unique_ptr<engine::Graph> g;
  Status s = engine::Graph::build(std::move(spec), r, &g);
  ASSERT_TRUE(s.is_ok()) << s.message();
  engine::Runtime rt(*g);
  engine::RunOptions o;
  o.quiet = true;
  s = rt.run(o);
  ASSERT_TRUE(s.is_ok()) << s.message();

  auto* flight = static_cast<drivers::SimFlightStage*>(g->find("driver")->stage.get());
  auto* mission = static_cast<stages::MissionStage*>(g->find("mission")->stage.get());
  auto* odometry = static_cast<drivers::MavlinkOdometryStage*>(g->find("odometry")->stage.get());
  auto* landing = static_cast<drivers::MavlinkLandingStage*>(g->find("landing")->stage.get());
  const std::string report = mission->report_text() + flight->report_text() +
                             odometry->report_text() + landing->report_text();
  std::printf("%s", report.c_str());
  const auto& f = flight->outcome();
  EXPECT_EQ(mission->state(), stages::MissionState::kLanded) << report;
  ASSERT_TRUE(f.touched_down) << report;
  EXPECT_FALSE(f.crashed) << report;
  EXPECT_TRUE(f.touchdown_safe) << report;
  ASSERT_TRUE(mission->target().found);
  // NAV_LAND lands where the vehicle is, over the site after the last checkpoint.
  EXPECT_LT((f.touchdown_W - mission->target().position_W).head<2>().norm(), 0.25) << report;
  // The link carried it all: the autopilot's pose on every frame, the mission's legs as
  // setpoints, OFFBOARD and NAV_LAND acknowledged, never a lost link.
  const auto& oc = odometry->counts();
  EXPECT_GT(oc.frames, 100u);
  EXPECT_LE(oc.stale + oc.no_pose, oc.frames / 20) << report;
  const auto lc = landing->counts();
  EXPECT_GT(lc.setpoints, 100u) << report;
  EXPECT_GT(lc.targets, 100u) << report;
  EXPECT_GE(lc.accepted, 2u) << report;
  EXPECT_EQ(lc.refused + lc.timed_out, 0u) << report;
  EXPECT_EQ(odometry->report_json().find("\"losses\": 0") != std::string::npos, true)
      << odometry->report_json();
}

}  // namespace
}  // namespace alight
