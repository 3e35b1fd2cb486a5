// The landing pipeline end to end: a short simulated flight is recorded as a dataset, then
// replayed through graphs/landing_replay.yaml in deterministic mode. Ground-truth labels
// isolate the geometry from the network.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <fstream>
#include <sstream>
#include <vector>

#include <filesystem>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/scenario.hpp"
#include "alight/drivers/simulator.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/map_stages.hpp"

namespace alight {
namespace {

namespace fs = std::filesystem;
constexpr int kFrames = 24;

// Update when the pipeline's output changes on purpose: run this test and copy the digest it
// prints. It pins down every message of the replay (frames, labels, disparity, clouds, raw
// heights, evidence, the map cells each update changed, sites) on x86-64. It is a change
// detector only; the map's correctness is checked against the simulator's truth below.
constexpr std::uint64_t kGoldenDigest = 0x38253ee205ab115full;

std::string record_dataset() {
  const std::string dir = ::testing::TempDir() + "/alight_landing_dataset";
  fs::remove_all(dir);
  drivers::Scenario scenario;
  EXPECT_TRUE(drivers::load_scenario(
                  std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/hall_high_density_low.yaml",
                  &scenario)
                  .is_ok());
  scenario.path.camera_rate_hz = 4;
  std::unique_ptr<drivers::Simulator> sim;
  EXPECT_TRUE(drivers::Simulator::create(scenario, &sim).is_ok());
  std::unique_ptr<drivers::DatasetWriter> writer;
  EXPECT_TRUE(drivers::DatasetWriter::open(dir, sim->calibration(), {}, &writer).is_ok());
  Frame f;
  for (int i = 0; i < kFrames; ++i) {
    EXPECT_TRUE(sim->render(i, f).is_ok());
    EXPECT_TRUE(writer->write_frame(f).is_ok());
    EXPECT_TRUE(writer->write_pose(f.pose).is_ok());
  }
  EXPECT_TRUE(writer->write_ground_truth(sim->ground_truth()).is_ok());
  EXPECT_TRUE(writer->close().is_ok());
  return dir;
}

struct Outcome {
  std::uint64_t digest = 0;
  kernels::LandingSite site;
  kernels::MapScore score;
  bool scored = false;
  std::uint64_t frames = 0;
};

Outcome replay(const std::string& dataset, bool single_thread) {
  engine::GraphSpec spec;
  EXPECT_TRUE(
      engine::load_graph_file(std::string(ALIGHT_SOURCE_DIR) + "/graphs/landing_replay.yaml", &spec)
          .is_ok());
  EXPECT_TRUE(engine::apply_param_override(spec, "driver.dataset=" + dataset).is_ok());
  EXPECT_TRUE(engine::apply_param_override(spec, "segment.mode=ground_truth").is_ok());
  EXPECT_TRUE(engine::apply_param_override(
                  spec, "map_report.out_dir=" + ::testing::TempDir() + "/alight_landing_out")
                  .is_ok());
  engine::StageRegistry registry;
  stages::register_builtin_stages(registry);
  drivers::register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  Status s = engine::Graph::build(std::move(spec), registry, &graph);
  EXPECT_TRUE(s.is_ok()) << s.message();
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.single_thread = single_thread;
  o.quiet = true;
  s = rt.run(o);
  EXPECT_TRUE(s.is_ok()) << s.message();
  Outcome out;
  out.digest = rt.summary().digest;
  out.frames = rt.summary().frames;
  for (const auto& e : rt.summary().edges) {
    EXPECT_EQ(e.dropped_overflow, 0u) << e.label;
    EXPECT_EQ(e.dropped_unmatched, 0u) << e.label;
  }
  for (const auto& n : rt.summary().nodes)
    EXPECT_EQ(n.failures, 0u) << n.name << ": " << n.first_error;
  out.site = static_cast<stages::AssessStage*>(graph->find("assess")->stage.get())->best();
  auto* report = static_cast<stages::MapReportStage*>(graph->find("map_report")->stage.get());
  out.scored = report->scored();
  out.score = report->score();
  return out;
}

TEST(LandingPipeline, DeterministicReplayFindsASafeSite) {
  const std::string dataset = record_dataset();
  const Outcome threaded = replay(dataset, false);
  const Outcome again = replay(dataset, false);
  const Outcome one_thread = replay(dataset, true);
  EXPECT_EQ(threaded.frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_NE(threaded.digest, 0u);
  EXPECT_EQ(threaded.digest, again.digest);
  EXPECT_EQ(threaded.digest, one_thread.digest);
  std::printf("landing replay digest: 0x%016llx\n",
              static_cast<unsigned long long>(threaded.digest));
  if (kGoldenDigest != 0) {
    EXPECT_EQ(threaded.digest, kGoldenDigest);
  }

  // The map is scored against the simulator's truth, and no chosen cell is falsely safe.
  ASSERT_TRUE(threaded.scored);
  EXPECT_GT(threaded.score.evaluated, 500);
  EXPECT_EQ(threaded.score.fp, 0);
  ASSERT_TRUE(threaded.site.found);
  EXPECT_GT(threaded.site.j_un_m, 0.2);

  // sites.csv (written by the last replay): one row per published site, the last one is the
  // final site, and the ground truth finds no false-safe cell in any of them.
  std::ifstream sites(::testing::TempDir() + "/alight_landing_out/sites.csv");
  ASSERT_TRUE(sites.good());
  std::string line, last;
  ASSERT_TRUE(std::getline(sites, line));
  EXPECT_EQ(line.rfind("stamp_ns,x_m,y_m,", 0), 0u) << line;
  int rows = 0;
  while (std::getline(sites, line)) {
    ++rows;
    last = line;
    EXPECT_EQ(line.substr(line.rfind(',') + 1), "0") << line;
  }
  EXPECT_GT(rows, 0);
  char centre[64];
  std::snprintf(centre, sizeof(centre), ",%.3f,%.3f,", threaded.site.position_W.x(),
                threaded.site.position_W.y());
  EXPECT_NE(last.find(centre), std::string::npos) << last << " vs " << centre;
}

}  // namespace
}  // namespace alight

namespace alight {
namespace {

// The simulator-driven graph also judges every distinct chosen patch whole on the true
// surface (TruthMap::patch_safe): its counts must match an independent pass over sites.csv.
TEST(LandingPipeline, SimulatedFlightJudgesEachChosenPatchWhole) {
  const std::string scenario_path =
      std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/hall_high_density_low.yaml";
  const std::string out_dir = ::testing::TempDir() + "/alight_landing_sim_out";
  engine::GraphSpec spec;
  ASSERT_TRUE(
      engine::load_graph_file(std::string(ALIGHT_SOURCE_DIR) + "/graphs/landing.yaml", &spec)
          .is_ok());
  for (const std::string& o :
       {"driver.scenario=" + scenario_path, std::string("driver.frames=40"),
        std::string("segment.mode=ground_truth"), "map_report.out_dir=" + out_dir})
    ASSERT_TRUE(engine::apply_param_override(spec, o).is_ok()) << o;
  engine::StageRegistry registry;
  stages::register_builtin_stages(registry);
  drivers::register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  Status s = engine::Graph::build(std::move(spec), registry, &graph);
  ASSERT_TRUE(s.is_ok()) << s.message();
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  ASSERT_TRUE(rt.run(o).is_ok());
  auto* report = static_cast<stages::MapReportStage*>(graph->find("map_report")->stage.get());
  ASSERT_TRUE(report->scored());

  drivers::Scenario scenario;
  ASSERT_TRUE(drivers::load_scenario(scenario_path, &scenario).is_ok());
  std::unique_ptr<drivers::Simulator> sim;
  ASSERT_TRUE(drivers::Simulator::create(scenario, &sim).is_ok());
  std::ifstream sites(out_dir + "/sites.csv");
  std::string line;
  ASSERT_TRUE(std::getline(sites, line));
  std::vector<std::array<int, 4>> seen;
  int unsafe = 0;
  while (std::getline(sites, line)) {
    std::stringstream ss(line);
    std::vector<std::string> f;
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_GE(f.size(), 11u) << line;
    const std::array<int, 4> b = {std::stoi(f[7]), std::stoi(f[8]), std::stoi(f[9]),
                                  std::stoi(f[10])};
    if (std::find(seen.begin(), seen.end(), b) != seen.end()) continue;
    seen.push_back(b);
    unsafe +=
        sim->judge_patch(b[0] * 0.1, b[1] * 0.1, (b[2] + 1) * 0.1, (b[3] + 1) * 0.1).safe ? 0 : 1;
  }
  ASSERT_GT(seen.size(), 1u);
  EXPECT_EQ(report->distinct_patches(), static_cast<std::int64_t>(seen.size()));
  EXPECT_EQ(report->unsafe_patches_judged_whole(), unsafe);
  EXPECT_EQ(unsafe, 0);  // the hall's chosen patches are all landable
}

}  // namespace
}  // namespace alight
