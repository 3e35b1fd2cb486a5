// The grid's terrain layer (height fusion and the footprint verdict) and the height binner.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/height_binner.hpp"

namespace alight::kernels {
namespace {

class TerrainTest : public ::testing::Test {
 protected:
  void SetUp() override {
    GridMap::Config c;
    c.terrain.enabled = true;
    c.max_tiles = 64;
    ASSERT_TRUE(grid.configure(c));
  }
  // One frame of height samples over cells [x0, x1] × [y0, y1]: height(x, y) in metres, the
  // same standard deviation everywhere, no top or bottom bound unless a top is given.
  void frame(int x0, int x1, int y0, int y1, const std::function<double(int, int)>& height,
             double sigma, const std::function<double(int, int)>& top = nullptr) {
    std::vector<HeightSample> s;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        HeightSample h;
        h.x = x;
        h.y = y;
        h.mean_m = static_cast<float>(height(x, y));
        h.var_m2 = static_cast<float>(sigma * sigma);
        if (top) {
          h.top_m = static_cast<float>(top(x, y));
          h.bottom_m = h.mean_m;
        }
        s.push_back(h);
      }
    ASSERT_TRUE(grid.update(nullptr, 0, nullptr, 0, &delta));  // clears the delta
    ASSERT_TRUE(grid.fuse_heights(s.data(), static_cast<std::int32_t>(s.size()), &delta));
  }
  GridMap grid;
  GridDelta delta;
};

auto level(double z) {
  return [z](int, int) { return z; };
}

TEST_F(TerrainTest, PreciseLevelGroundIsFlatExceptWhereTheWindowLeavesTheSeenArea) {
  frame(0, 9, 0, 9, level(0.3), 0.01);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kFlat);
  EXPECT_EQ(grid.terrain(1, 1), Terrain::kFlat);
  // The edge cells' footprint windows reach unseen cells: undecided, not flat.
  EXPECT_EQ(grid.terrain(0, 5), Terrain::kUnknown);
  EXPECT_EQ(grid.terrain(9, 9), Terrain::kUnknown);
  EXPECT_EQ(grid.terrain(20, 20), Terrain::kUnknown);  // never seen
  GridMap::Elevation e{};
  ASSERT_TRUE(grid.elevation(4, 4, &e));
  EXPECT_NEAR(e.mean_m, 0.3, 1e-6);
  EXPECT_NEAR(grid.height_m(4, 4), 0.3, 0.006);  // the int16 cm layer follows the fusion
}

TEST_F(TerrainTest, TerrainVetoesSemanticSafety) {
  // Semantic evidence alone: four safe hits make p >= 0.95 but the terrain is undecided.
  std::vector<float> xy;
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) xy.insert(xy.end(), {x * 0.1f + 0.05f, y * 0.1f + 0.05f});
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(grid.update(xy.data(), 100, nullptr, 0, &delta));
  EXPECT_TRUE(grid.is_safe_q(grid.logodds_q(5, 5)));
  EXPECT_FALSE(grid.is_safe(5, 5)) << "semantics without terrain must not be safe";
  frame(0, 9, 0, 9, level(0.0), 0.01);
  EXPECT_TRUE(grid.is_safe(5, 5));
  // A 12 cm object appears in cell (5, 5): it and every cell whose footprint holds it turn
  // unsafe although the labels still say safe.
  frame(
      0, 9, 0, 9, [](int x, int y) { return x == 5 && y == 5 ? 0.12 : 0.0; }, 0.01);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kHazard);
  EXPECT_FALSE(grid.is_safe(5, 5));
  // Its neighbours' own ground is flat (the object stays out of their plane, as the truth
  // skips obstacle samples); a landing patch holding the object is refused through (5, 5).
  EXPECT_EQ(grid.terrain(4, 6), Terrain::kFlat);
  EXPECT_TRUE(grid.is_safe(2, 2));
  EXPECT_TRUE(grid.is_safe_q(grid.logodds_q(5, 5)));
  EXPECT_GE(grid.height_resets(), 1u) << "the jump is outside the gate: the cell was reset";
}

TEST_F(TerrainTest, UncertainHeightsStayUnknownNeitherSafeNorUnsafe) {
  // Flat ground seen with 20 cm of height noise: the 5 cm test cannot be decided.
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.2);
  std::vector<double> z(100);
  for (double& v : z) v = noise(rng);
  frame(
      0, 9, 0, 9, [&](int x, int y) { return z[y * 10 + x]; }, 0.2);
  for (int y = 1; y < 9; ++y)
    for (int x = 1; x < 9; ++x) EXPECT_EQ(grid.terrain(x, y), Terrain::kUnknown) << x << "," << y;
}

TEST_F(TerrainTest, FusionShrinksTheVarianceUntilTheGroundIsDecided) {
  // σ = 4 cm per frame: one frame is undecided, many frames decide flat.
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.04);
  frame(
      0, 9, 0, 9, [&](int, int) { return noise(rng); }, 0.04);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kUnknown);
  for (int k = 0; k < 40; ++k)
    frame(
        0, 9, 0, 9, [&](int, int) { return noise(rng); }, 0.04);
  GridMap::Elevation e{};
  ASSERT_TRUE(grid.elevation(5, 5, &e));
  EXPECT_NEAR(std::sqrt(e.var_m2), 0.04 / std::sqrt(41.0), 0.002);
  EXPECT_NEAR(e.mean_m, 0.0, 0.03);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kFlat);
}

TEST_F(TerrainTest, SlopesAreJudgedAgainstTheLimit) {
  const double t10 = std::tan(10.0 * M_PI / 180.0) * 0.1, t20 = std::tan(20.0 * M_PI / 180.0) * 0.1;
  frame(
      0, 9, 0, 9, [&](int x, int) { return x * t10; }, 0.005);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kFlat);
  frame(
      20, 29, 0, 9, [&](int x, int y) { return (x + y) * t20 / std::sqrt(2.0); }, 0.005);
  EXPECT_EQ(grid.terrain(25, 5), Terrain::kHazard);
}

TEST_F(TerrainTest, AThinPoleIsCaughtByTheTopBoundWhenTheMeanHidesIt) {
  // The cell's mean barely moves, but its top (a lower bound) stands 0.8 m above the floor.
  frame(0, 9, 0, 9, level(0.0), 0.01, [](int x, int y) { return x == 5 && y == 5 ? 0.8 : 0.0; });
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kHazard);
  EXPECT_EQ(grid.terrain(2, 2), Terrain::kFlat);
}

TEST_F(TerrainTest, AStepIsAHazardOnItsRimAndAHoleAtItsBottom) {
  // A 10 cm kerb: x >= 5 is raised. The rim cells (x = 5) see the drop as slope; the cells
  // at its foot (x = 4) keep their own flat ground. A patch across the step holds a rim cell.
  frame(
      0, 9, 0, 9, [](int x, int) { return x >= 5 ? 0.10 : 0.0; }, 0.005);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kHazard);
  EXPECT_EQ(grid.terrain(4, 5), Terrain::kFlat);
  EXPECT_EQ(grid.terrain(7, 5), Terrain::kFlat);
  // A 15 cm hole in cell (15, 5): its bottom is a hazard (every patch over it is refused);
  // its rim's own ground is level (the drop tilts the rim's 3 × 3 plane to 14°, short of the
  // limit, and the 5 × 5 slope plane far less).
  frame(
      10, 19, 0, 9, [](int x, int y) { return x == 15 && y == 5 ? -0.15 : 0.0; }, 0.005);
  EXPECT_EQ(grid.terrain(15, 5), Terrain::kHazard);
  EXPECT_EQ(grid.terrain(12, 2), Terrain::kFlat);
}

TEST_F(TerrainTest, TopBoundsAreAveragedNotMaximisedOverFrames) {
  // Noise in the per-frame top bound (up to 4 cm above the mean, now and then) never adds up
  // to a hazard, however many frames; a pole's top, there in every frame, does.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> top_noise(-0.02, 0.04);
  for (int k = 0; k < 200; ++k)
    frame(0, 9, 0, 9, level(0.0), 0.01,
          [&](int x, int y) { return x == 5 && y == 5 ? 0.5 : top_noise(rng); });
  EXPECT_EQ(grid.terrain(2, 2), Terrain::kFlat);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kHazard);
}

TEST_F(TerrainTest, BumpsThatEachFootprintForgivesAreJudgedOnThePatch) {
  // A 7 cm hollow ring two cells from (5, 5): its 3 × 3 footprint is level, but the 0.5 m
  // patch plane through the ring sits 4.5 cm below the cell; with 2σ of margin, undecided.
  frame(
      0, 10, 0, 10,
      [](int x, int y) { return std::max(std::abs(x - 5), std::abs(y - 5)) == 2 ? -0.07 : 0.0; },
      0.005);
  EXPECT_EQ(grid.terrain(5, 5), Terrain::kUnknown);
}

TEST_F(TerrainTest, ChangedVerdictsAreInTheDelta) {
  frame(0, 9, 0, 9, level(0.0), 0.01);
  EXPECT_GT(delta.changed_cells, 0);
  EXPECT_TRUE(delta.box.contains(5, 5));
  frame(0, 9, 0, 9, level(0.0), 0.01);  // same heights: no verdict changes
  EXPECT_EQ(delta.changed_cells, 0);
}

TEST_F(TerrainTest, DisabledTerrainLeavesSafetyToTheLogOdds) {
  GridMap g;
  ASSERT_TRUE(g.configure(GridMap::Config{}));
  const float xy[2] = {0.05f, 0.05f};
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(g.update(xy, 1, nullptr, 0, &delta));
  EXPECT_TRUE(g.is_safe(0, 0));
  EXPECT_EQ(g.terrain(0, 0), Terrain::kFlat);
  HeightSample s;
  ASSERT_TRUE(g.fuse_heights(&s, 1, &delta));  // a no-op
}

TEST_F(TerrainTest, BadSamplesAreDroppedAndCounted) {
  HeightSample s[2];
  s[0].mean_m = std::nanf("");
  s[1].x = 1;
  s[1].var_m2 = INFINITY;
  ASSERT_TRUE(grid.fuse_heights(s, 2, &delta));
  EXPECT_EQ(grid.points_dropped(), 2u);
  EXPECT_EQ(grid.fuse_heights(nullptr, 1, &delta).code(), StatusCode::kInvalidArgument);
}

// --- HeightBinner ---------------------------------------------------------------------

class BinnerTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(binner.configure(HeightBinnerConfig{})); }
  void add(float x, float y, float z, float sigma) {
    cloud.x.push_back(x);
    cloud.y.push_back(y);
    cloud.z.push_back(z);
    sig.push_back(sigma);
  }
  HeightBinner binner;
  PointCloud cloud;
  std::vector<float> sig;
  std::vector<HeightSample> out = std::vector<HeightSample>(64);
  HeightBinnerStats stats;
};

TEST_F(BinnerTest, WeightedMeanCorrelatedVarianceAndRobustBounds) {
  // A camera 2 m above the floor looking straight down: S = W shifted, z_S = depth, and the
  // height error equals the depth error (R_W_S maps S's z onto −W z).
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  T_W_S.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  T_W_S.translation() = Eigen::Vector3d(0, 0, 2);
  for (int i = 0; i < 8; ++i) add(0.01f * i + 0.01f, -0.05f, 2.0f, 0.02f);  // floor, cell (0, 0)
  add(0.05f, -0.05f, 1.2f, 0.02f);                                          // one wild point
  std::int32_t n = 0;
  ASSERT_TRUE(binner.run(cloud, sig.data(), T_W_S, out.data(), 64, &n, &stats));
  ASSERT_EQ(n, 1);
  EXPECT_EQ(out[0].x, 0);
  EXPECT_EQ(out[0].y, 0);
  EXPECT_NEAR(out[0].mean_m, 0.8 / 9.0, 1e-5);
  // 9 points are fewer than one measurement's 12.25: the variance of one point.
  EXPECT_NEAR(out[0].var_m2, 0.02f * 0.02f, 1e-8);
  // The top bound is the second highest z − 2σ: the wild point alone cannot raise it.
  // The top bound is the second highest z − 3σ (−0.06 m, a floor point): the wild point
  // (0.74 m) alone cannot lift it.
  EXPECT_NEAR(out[0].top_m, -0.06, 1e-5);
  EXPECT_NEAR(out[0].bottom_m, 0.06, 1e-5) << "second lowest z + 3σ";
}

TEST_F(BinnerTest, HeightSigmaIsTheVerticalPartOfTheDepthErrorAndGatesEvidence) {
  // A camera looking horizontally (S z along W x): depth error moves points sideways only.
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  T_W_S.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // S x → −W y, S y → −W z, S z → W x
  add(0.0f, 0.0f, 3.0f, 1.0f);                    // σ_z = 1 m, but the ray is horizontal: σ_h = 0
  add(0.0f, 1.0f, 3.0f, 1.0f);  // ray 18° below the horizontal: σ_h = 1 · 1/3 m > 0.25 m
  std::int32_t n = 0;
  ASSERT_TRUE(binner.run(cloud, sig.data(), T_W_S, out.data(), 64, &n, &stats));
  EXPECT_EQ(n, 1);
  EXPECT_EQ(stats.too_uncertain, 1u);
}

TEST_F(BinnerTest, AFrameNoisierThanItsModelScalesItsSigmasUp) {
  // 40 cells of 30 points each, looking down from 2 m: the points scatter with 3 cm while
  // their model claims 1 cm. The frame's sigmas are scaled by the median ratio (about 3).
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  T_W_S.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  T_W_S.translation() = Eigen::Vector3d(0, 0, 2);
  std::mt19937 rng(9);
  std::normal_distribution<float> noise(0.0f, 0.03f);
  for (int cell = 0; cell < 40; ++cell)
    for (int i = 0; i < 30; ++i) add(0.1f * cell + 0.05f, -0.05f, 2.0f + noise(rng), 0.01f);
  std::int32_t n = 0;
  ASSERT_TRUE(binner.run(cloud, sig.data(), T_W_S, out.data(), 64, &n, &stats));
  ASSERT_EQ(n, 40);
  EXPECT_NEAR(stats.last_noise_scale, 3.0, 0.4);
  // 30 points are 2.45 measurements: var = (3 cm)² / 2.45.
  EXPECT_NEAR(std::sqrt(out[0].var_m2), 0.03 / std::sqrt(30 / 12.25), 0.005);
  // A frame that matches its model is left alone (the scale never goes below 1).
  cloud = PointCloud{};
  sig.clear();
  std::normal_distribution<float> quiet(0.0f, 0.005f);
  for (int cell = 0; cell < 40; ++cell)
    for (int i = 0; i < 30; ++i) add(0.1f * cell + 0.05f, -0.05f, 2.0f + quiet(rng), 0.01f);
  ASSERT_TRUE(binner.run(cloud, sig.data(), T_W_S, out.data(), 64, &n, &stats));
  EXPECT_EQ(stats.last_noise_scale, 1.0f);
  EXPECT_NEAR(out[0].var_m2, 0.01f * 0.01f / (30 / 12.25f), 1e-7);
}

TEST_F(BinnerTest, CellsBeyondTheCapacityAreCountedAndTheTableIsReusable) {
  HeightBinnerConfig c;
  c.max_cells = 4;
  ASSERT_TRUE(binner.configure(c));
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 6; ++i) add(0.1f * i + 0.05f, 0.05f, 1.0f, 0.01f);
  std::int32_t n = 0;
  ASSERT_TRUE(binner.run(cloud, sig.data(), I, out.data(), 64, &n, &stats));
  EXPECT_EQ(n, 4);
  EXPECT_EQ(stats.cells_overflowed, 2u);
  ASSERT_TRUE(binner.run(cloud, sig.data(), I, out.data(), 64, &n, &stats));
  EXPECT_EQ(n, 4) << "the table was cleared after the first frame";
}

}  // namespace
}  // namespace alight::kernels
