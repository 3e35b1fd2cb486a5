// The ground-truth map of a hand-made scenario, cell by cell.
#include <gtest/gtest.h>

#include "alight/drivers/simulator.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

using testing::flat_scenario;

Scenario hand_made() {
  Scenario s = flat_scenario();
  s.world.size_m = {12.0, 6.0};
  Obstacle box;  // 5 cm tall: low, but an obstacle
  box.center = {2.0, 2.0};
  box.size = {0.45, 0.45, 0.05};
  s.obstacles.push_back(box);
  Region water;
  water.cls = SemanticClass::kWater;
  water.center = {5.0, 1.5};
  water.size = {1.0, 1.0};
  s.regions.push_back(water);
  Ramp gentle;  // 10 deg: safe
  gentle.center = {8.0, 1.5};
  gentle.size = {2.0, 2.0};
  gentle.angle_deg = 10.0;
  gentle.plateau_m = 1.0;
  s.ramps.push_back(gentle);
  Ramp steep;  // 25 deg: unsafe
  steep.center = {8.0, 4.5};
  steep.size = {1.5, 1.5};
  steep.angle_deg = 25.0;
  s.ramps.push_back(steep);
  RoughPatch rough;
  rough.center = {3.0, 4.5};
  rough.radius_m = 1.0;
  rough.amplitude_m = 0.4;
  rough.scale_m = 0.1;
  s.rough.push_back(rough);
  return s;
}

TEST(SimGroundTruth, HandMadeScenario) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(hand_made(), &sim).is_ok());
  const GroundTruthMap gt = sim->ground_truth();
  ASSERT_EQ(gt.cols, 120);
  ASSERT_EQ(gt.rows, 60);
  EXPECT_EQ(gt.ix0, 0);
  EXPECT_EQ(gt.iy0, 0);
  // The box covers x, y in [1.775, 2.225]: exactly cells 17..22 on both axes.
  int box_unsafe = 0;
  for (int iy = 14; iy < 26; ++iy)
    for (int ix = 14; ix < 26; ++ix) {
      const bool inside = ix >= 17 && ix <= 22 && iy >= 17 && iy <= 22;
      const bool safe = gt.is_safe_at((ix + 0.5) * 0.1, (iy + 0.5) * 0.1);
      EXPECT_EQ(safe, !inside) << "cell " << ix << "," << iy;
      box_unsafe += !safe;
    }
  EXPECT_EQ(box_unsafe, 36);
  // Water: class, not geometry.
  EXPECT_FALSE(gt.is_safe_at(5.0, 1.5));
  EXPECT_EQ(gt.cls[static_cast<std::size_t>(gt.rows - 1 - 15) * gt.cols + 50],
            static_cast<int>(SemanticClass::kWater));
  // Slopes: 10 deg safe, 25 deg unsafe; the plateau is flat and safe.
  EXPECT_TRUE(gt.is_safe_at(7.55, 1.55));
  EXPECT_TRUE(gt.is_safe_at(9.45, 1.55));
  EXPECT_FALSE(gt.is_safe_at(8.05, 4.55));
  // Rough ground (0.4 m amplitude at 0.1 m scale) is unsafe in the middle.
  int rough_unsafe = 0;
  for (double y = 4.2; y < 4.8; y += 0.1)
    for (double x = 2.7; x < 3.3; x += 0.1) rough_unsafe += !gt.is_safe_at(x, y);
  EXPECT_GE(rough_unsafe, 30);
  // Open floor far from everything is safe; outside the map is never safe.
  EXPECT_TRUE(gt.is_safe_at(0.55, 5.55));
  EXPECT_TRUE(gt.is_safe_cell(5, 55));
  EXPECT_FALSE(gt.is_safe_cell(20, 20));
  EXPECT_TRUE(gt.is_safe_at(11.45, 0.35));
  EXPECT_FALSE(gt.is_safe_at(-0.05, 1.0));
  EXPECT_FALSE(gt.is_safe_at(12.05, 1.0));
}

// The whole-patch test that `alight eval sites` applies to chosen landing patches.
TEST(SimGroundTruth, JudgesAWholePatchWithOnePlane) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(hand_made(), &sim).is_ok());
  const Simulator::PatchVerdict floor = sim->judge_patch(0.3, 5.0, 0.8, 5.5);
  EXPECT_TRUE(floor.safe);
  EXPECT_TRUE(floor.classes_ok);
  EXPECT_NEAR(floor.slope_deg, 0.0, 1e-6);
  EXPECT_NEAR(floor.roughness_m, 0.0, 1e-6);
  // A 5 cm box inside the patch: an obstacle, whatever the plane says.
  const Simulator::PatchVerdict box = sim->judge_patch(1.75, 1.75, 2.25, 2.25);
  EXPECT_FALSE(box.safe);
  EXPECT_FALSE(box.classes_ok);
  EXPECT_FALSE(sim->judge_patch(4.75, 1.25, 5.25, 1.75).safe);  // water
  // On the 10 deg ramp's slope: safe, and the plane's tilt is the ramp's.
  const Simulator::PatchVerdict gentle = sim->judge_patch(7.1, 1.25, 7.6, 1.75);
  EXPECT_TRUE(gentle.safe) << gentle.slope_deg << " deg, " << gentle.roughness_m << " m";
  EXPECT_NEAR(gentle.slope_deg, 10.0, 0.5);
  // The same patch judged against a 9 deg limit fails on slope alone.
  EXPECT_FALSE(sim->judge_patch(7.1, 1.25, 7.6, 1.75, 9.0).safe);
  // The 25 deg ramp and the 0.4 m bumps fail.
  const Simulator::PatchVerdict steep = sim->judge_patch(7.6, 4.25, 8.1, 4.75);
  EXPECT_FALSE(steep.safe);
  EXPECT_GT(steep.slope_deg, 15.0);
  const Simulator::PatchVerdict rough = sim->judge_patch(2.75, 4.25, 3.25, 4.75);
  EXPECT_FALSE(rough.safe);
  EXPECT_GT(rough.roughness_m, 0.05);
  // Outside the world: nothing to land on.
  EXPECT_FALSE(sim->judge_patch(-2.0, -2.0, -1.5, -1.5).safe);
}

// The truth's plane is the one under the drone's 0.3 m footprint, not each 0.1 m cell's own:
// the slope limit still holds on ramps, a cell beside a step is unsafe, and small bumps whose
// 10 cm facets tilt past 15° while staying within a few centimetres of level ground pass, as
// they pass the paper's rule.
TEST(SimGroundTruth, FitsEachCellsPlaneOverTheDronesFootprint) {
  Scenario s = flat_scenario();
  s.world.size_m = {12.0, 6.0};
  Ramp below;  // slope over x in [2, 4], y in [0.5, 2.5], then a plateau to x = 5
  below.center = {3.0, 1.5};
  below.size = {2.0, 2.0};
  below.angle_deg = 14.0;
  below.plateau_m = 1.0;
  s.ramps.push_back(below);
  Ramp above = below;  // the same at 16 deg, over y in [3.5, 5.5]
  above.center = {3.0, 4.5};
  above.angle_deg = 16.0;
  s.ramps.push_back(above);
  RoughPatch bumps;  // outdoor_field's rough ground: steep 10 cm facets, low relief
  bumps.center = {9.0, 3.0};
  bumps.radius_m = 1.5;
  bumps.amplitude_m = 0.12;
  bumps.scale_m = 0.2;
  s.rough.push_back(bumps);
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  const GroundTruthMap footprint = sim->ground_truth();
  const GroundTruthMap facet = sim->ground_truth(0.1, 15.0, 0.05, /*plane_radius_cells=*/0);
  EXPECT_EQ(footprint.plane_radius_cells, 1);
  EXPECT_EQ(facet.plane_radius_cells, 0);
  // On both ramps' slopes (cells at least 0.3 m from their edges) the two truths agree: 14 deg
  // is safe, 16 deg is not.
  for (int iy = 8; iy < 22; ++iy)
    for (int ix = 23; ix < 37; ++ix) {
      EXPECT_TRUE(footprint.is_safe_cell(ix, iy)) << ix << "," << iy;
      EXPECT_TRUE(facet.is_safe_cell(ix, iy)) << ix << "," << iy;
      EXPECT_FALSE(footprint.is_safe_cell(ix, iy + 30)) << ix << "," << iy + 30;
      EXPECT_FALSE(facet.is_safe_cell(ix, iy + 30)) << ix << "," << iy + 30;
    }
  // At the 16 deg ramp's 0.57 m drop (x = 5) the footprint straddles both levels: the last
  // plateau cell (x in [4.9, 5)) and the first floor cell are unsafe, though each one's own
  // samples are level; one cell further on either side, the footprint is on one level again.
  for (int ix : {49, 50}) {
    EXPECT_FALSE(footprint.is_safe_cell(ix, 45)) << ix;
    EXPECT_TRUE(facet.is_safe_cell(ix, 45)) << ix;
  }
  EXPECT_TRUE(footprint.is_safe_cell(48, 45));
  EXPECT_TRUE(footprint.is_safe_cell(51, 45));
  // Inside the bumps: the facet truth rejects many cells that no landing gear would feel.
  int facet_unsafe = 0, footprint_unsafe = 0, cells = 0;
  for (int iy = 20; iy < 40; ++iy)
    for (int ix = 80; ix < 100; ++ix) {
      const double dx = (ix + 0.5) * 0.1 - 9.0, dy = (iy + 0.5) * 0.1 - 3.0;
      if (dx * dx + dy * dy > 1.0) continue;
      ++cells;
      facet_unsafe += !facet.is_safe_cell(ix, iy);
      footprint_unsafe += !footprint.is_safe_cell(ix, iy);
    }
  // (x86-64: 316 cells, 124 and 0.)
  EXPECT_GT(cells, 300);
  EXPECT_GE(facet_unsafe, cells / 4);
  EXPECT_LE(footprint_unsafe, cells / 50);
}

// judge_cell is the map's own test, cell by cell, and reports why a cell fails.
TEST(SimGroundTruth, JudgesOneCellAsTheMapDoes) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(hand_made(), &sim).is_ok());
  for (int radius : {0, 1}) {
    const GroundTruthMap gt = sim->ground_truth(0.1, 15.0, 0.05, radius);
    int differ = 0;
    for (int iy = -1; iy <= gt.rows; ++iy)
      for (int ix = -1; ix <= gt.cols; ++ix)
        differ += sim->judge_cell(ix, iy, 0.1, 15.0, 0.05, radius).safe != gt.is_safe_cell(ix, iy);
    EXPECT_EQ(differ, 0) << "radius " << radius;
  }
  // The 25 deg ramp fails on slope, the 0.4 m bumps on roughness, the box on its class test.
  const auto steep = sim->judge_cell(80, 45);
  EXPECT_FALSE(steep.safe);
  EXPECT_NEAR(steep.slope_deg, 25.0, 0.5);
  const auto rough = sim->judge_cell(30, 45);
  EXPECT_FALSE(rough.safe);
  EXPECT_GT(rough.roughness_m, 0.05);
  EXPECT_FALSE(sim->judge_cell(20, 20).classes_ok);
  EXPECT_TRUE(sim->judge_cell(5, 55).safe);
  EXPECT_FALSE(sim->judge_cell(-3, 10).safe);  // outside the world
}

TEST(SimGroundTruth, WallsAreUnsafeAndTheMapRoundTrips) {
  Scenario s = flat_scenario();
  s.world.walls = true;
  s.world.indoor = true;
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  const GroundTruthMap gt = sim->ground_truth();
  EXPECT_FALSE(gt.is_safe_at(0.05, 3.0));
  EXPECT_FALSE(gt.is_safe_at(5.0, 5.95));
  EXPECT_TRUE(gt.is_safe_at(5.0, 3.0));
  testing::TempDir dir("gt");
  ASSERT_TRUE(write_ground_truth(gt, dir.str()).is_ok());
  GroundTruthMap back;
  ASSERT_TRUE(read_ground_truth(dir.str(), &back).is_ok());
  EXPECT_EQ(back.cols, gt.cols);
  EXPECT_EQ(back.rows, gt.rows);
  EXPECT_EQ(back.safe, gt.safe);
  EXPECT_EQ(back.cls, gt.cls);
  EXPECT_EQ(back.count_safe(), gt.count_safe());
  EXPECT_EQ(back.plane_radius_cells, gt.plane_radius_cells);
}

}  // namespace
}  // namespace alight::drivers
