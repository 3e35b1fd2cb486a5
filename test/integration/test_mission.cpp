// The closed loop end to end: graphs/mission.yaml flies a whole landing mission in the
// simulator (take-off, survey, select, approach, descent with re-assessment, touchdown) on
// the replay clock. Ground-truth labels and a 5 Hz camera keep it short; the touchdown is
// judged on the true surface, and the replay must give one digest in every thread layout.
#include <gtest/gtest.h>

#include <array>
#include <fstream>

#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/sim_flight.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/mission_stage.hpp"

namespace alight {
namespace {

struct Flown {
  std::uint64_t digest = 0;
  drivers::SimFlightStage::Outcome flight;
  stages::MissionState state = stages::MissionState::kTakeoff;
  kernels::LandingSite site;
  std::uint64_t allocs_in_process = 0;
  std::uint64_t failures = 0;
  std::string report;
  int transitions = 0;
  std::array<stages::MissionStage::Transition, 64> log{};
};

Flown fly(bool single_thread, const std::vector<std::string>& extra = {}) {
  engine::GraphSpec spec;
  EXPECT_TRUE(
      engine::load_graph_file(std::string(ALIGHT_SOURCE_DIR) + "/graphs/mission.yaml", &spec)
          .is_ok());
  std::vector<std::string> sets = {
      "driver.scenario=" + std::string(ALIGHT_SOURCE_DIR) +
          "/graphs/scenarios/hall_high_density_low.yaml",
      "driver.camera_rate_hz=5", "segment.mode=ground_truth", "mission.survey_min_s=8",
      "map_report.out_dir=" + ::testing::TempDir() + "/alight_mission_out"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  for (const auto& kv : sets) EXPECT_TRUE(engine::apply_param_override(spec, kv).is_ok()) << kv;
  engine::StageRegistry registry;
  stages::register_builtin_stages(registry);
  drivers::register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  Status s = engine::Graph::build(std::move(spec), registry, &graph);
  EXPECT_TRUE(s.is_ok()) << s.message();
  Flown out;
  if (!graph) return out;
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.single_thread = single_thread;
  o.quiet = true;
  EXPECT_TRUE(rt.run(o).is_ok());
  out.digest = rt.summary().digest;
  for (const auto& n : rt.summary().nodes) {
    out.allocs_in_process +=
        n.type == "disparity" || n.type == "segment" ? 0 : n.allocs_after_warmup;
    out.failures += n.failures;
  }
  auto* flight = static_cast<drivers::SimFlightStage*>(graph->find("driver")->stage.get());
  auto* mission = static_cast<stages::MissionStage*>(graph->find("mission")->stage.get());
  out.flight = flight->outcome();
  out.state = mission->state();
  out.site = mission->target();
  out.report = mission->report_text() + flight->report_text();
  out.transitions = mission->transitions();
  for (int i = 0; i < out.transitions; ++i) out.log[i] = mission->transition(i);
  return out;
}

TEST(Mission, LandsSafelyOnThePlannedPointAndReplaysIdentically) {
  const Flown a = fly(false);
  ASSERT_EQ(a.state, stages::MissionState::kLanded) << a.report;
  ASSERT_TRUE(a.flight.touched_down) << a.report;
  EXPECT_FALSE(a.flight.crashed);
  EXPECT_TRUE(a.flight.touchdown_safe) << a.report;
  ASSERT_TRUE(a.site.found);
  EXPECT_LT((a.flight.touchdown_W - a.site.position_W).head<2>().norm(), 0.1) << a.report;
  EXPECT_LT(a.flight.peak_tilt_deg, 30.0 + 1e-6);
  EXPECT_EQ(a.failures, 0u) << a.report;
  // The mission and the vehicle allocate nothing in process() (OpenCV's matcher and network
  // are accounted for in docs/benchmarks.md).
  EXPECT_EQ(a.allocs_in_process, 0u);
  const Flown b = fly(true);
  EXPECT_NE(a.digest, 0u);
  EXPECT_EQ(a.digest, b.digest) << "the loop closed differently on one thread";
  EXPECT_EQ(b.state, stages::MissionState::kLanded);
  EXPECT_EQ(a.flight.touchdown_W, b.flight.touchdown_W);
}

TEST(Mission, GivesUpSafelyWhenNothingIsSafe) {
  // Labels that call everything unsafe: no site ever appears, so the mission must hold, then
  // give up at a safe height, and never touch down.
  const std::string src = ALIGHT_SOURCE_DIR;
  const Flown a = fly(false, {"segment.safe_logit_bias=-100", "segment.mode=model",
                              "segment.model_path=" + src + "/models/alight11_bisenetv2.onnx",
                              "segment.class_table_path=" + src + "/graphs/classes/alight11.yaml",
                              "mission.survey_max_s=10", "mission.select_wait_s=2"});
  EXPECT_EQ(a.state, stages::MissionState::kGiveUp) << a.report;
  EXPECT_FALSE(a.flight.touched_down) << a.report;
  EXPECT_FALSE(a.flight.crashed) << a.report;
  EXPECT_TRUE(a.flight.finished) << a.report;
}

TEST(Mission, AbortsAboveOneMetreWhenAPersonWalksOntoTheSite) {
  // The shipped hall with an intruder: once the vehicle descends over its site below 2.5 m, a
  // person appears 3 m away and walks onto the site at 1.2 m/s (about 2.5 s, a 1 m descent).
  // The mission must see them coming and abort while still above 1 m, never touch them, and
  // land elsewhere safely or give up.
  const std::string src = ALIGHT_SOURCE_DIR;
  const std::string path = ::testing::TempDir() + "/alight_intruder_hall.yaml";
  {
    std::ifstream in(src + "/graphs/scenarios/hall_high_density_low.yaml");
    std::ofstream out(path);
    out << in.rdbuf() << "intruder: {speed_mps: 1.2, start_offset_m: 3.0, trigger_height_m: 2.5}\n";
  }
  const Flown a = fly(false, {"driver.scenario=" + path});
  ASSERT_TRUE(a.flight.intruder_sent) << a.report;
  EXPECT_FALSE(a.flight.crashed) << a.report;
  ASSERT_NE(a.report.find("-> abort"), std::string::npos) << a.report;
  // The first abort comes after the intruder was sent, and above 1 m.
  double first_abort_above_site = -1.0;
  for (int i = 0; i < a.transitions; ++i)
    if (a.log[i].to == stages::MissionState::kAbort) {
      first_abort_above_site = a.log[i].at_W.z() - a.log[i].site_W.z();
      break;
    }
  EXPECT_GT(first_abort_above_site, 1.0) << a.report;
  if (a.state == stages::MissionState::kLanded) {
    EXPECT_TRUE(a.flight.touchdown_safe) << a.report;
  } else {
    EXPECT_EQ(a.state, stages::MissionState::kGiveUp) << a.report;
    EXPECT_FALSE(a.flight.touched_down) << a.report;
  }
}

}  // namespace
}  // namespace alight
