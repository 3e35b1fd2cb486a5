#include "alight/kernels/grid_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace alight::kernels {
namespace {

double logit(double p) {
  return std::log(p / (1.0 - p));
}

class GridMapTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(grid.configure(GridMap::Config{})); }
  // One frame of `n` safe points at (x, y).
  void safe_frame(float x, float y, int n = 1) {
    std::vector<float> xy;
    for (int i = 0; i < n; ++i) xy.insert(xy.end(), {x, y});
    ASSERT_TRUE(grid.update(xy.data(), n, nullptr, 0, &delta));
  }
  void unsafe_frame(float x, float y) {
    const float xy[2] = {x, y};
    ASSERT_TRUE(grid.update(nullptr, 0, xy, 1, &delta));
  }
  GridMap grid;
  GridDelta delta;
};

TEST_F(GridMapTest, QuantisedConstantsFollowOctoMapDefaults) {
  const double s = GridMap::kLogOddsScale;
  EXPECT_EQ(grid.hit_q(), std::lround(logit(0.7) * s));
  EXPECT_EQ(grid.miss_q(), std::lround(logit(0.4) * s));
  EXPECT_EQ(grid.clamp_min_q(), std::lround(logit(0.1192) * s));
  EXPECT_EQ(grid.clamp_max_q(), std::lround(logit(0.971) * s));
}

TEST_F(GridMapTest, UnknownUntilObservedAndDistinctFromHalf) {
  const CellIndex c = grid.cell_of(1.23, 4.56);
  EXPECT_FALSE(grid.is_known(c.x, c.y));
  EXPECT_TRUE(std::isnan(grid.probability_safe(c.x, c.y)));
  EXPECT_FALSE(grid.is_safe(c.x, c.y));
  // A cell explicitly at p = 0.5 is known, yet not safe.
  ASSERT_TRUE(grid.set_cell(c.x, c.y, 0, GridMap::kUnknownHeight));
  EXPECT_TRUE(grid.is_known(c.x, c.y));
  EXPECT_DOUBLE_EQ(grid.probability_safe(c.x, c.y), 0.5);
  EXPECT_FALSE(grid.is_known(c.x + 1, c.y));
}

TEST_F(GridMapTest, OneSafeFrameGivesHitProbability) {
  safe_frame(0.05f, 0.05f);
  EXPECT_NEAR(grid.probability_safe(0, 0), 0.7, 1e-4);
  EXPECT_EQ(grid.logodds_q(0, 0), grid.hit_q());
}

TEST_F(GridMapTest, ClampsAtBothEnds) {
  for (int i = 0; i < 30; ++i) safe_frame(0.05f, 0.05f);
  EXPECT_EQ(grid.logodds_q(0, 0), grid.clamp_max_q());
  EXPECT_NEAR(grid.probability_safe(0, 0), 0.971, 1e-4);
  for (int i = 0; i < 30; ++i) unsafe_frame(0.05f, 0.05f);
  EXPECT_EQ(grid.logodds_q(0, 0), grid.clamp_min_q());
  EXPECT_NEAR(grid.probability_safe(0, 0), 0.1192, 1e-4);
  // Clamped: one more miss changes nothing, so the delta is empty.
  unsafe_frame(0.05f, 0.05f);
  EXPECT_TRUE(delta.box.empty());
  EXPECT_EQ(delta.changed_cells, 0);
}

TEST_F(GridMapTest, FourSafeFramesReachTheThresholdButThreeDoNot) {
  // logit: 3 · 0.847 = 2.54 (p 0.927) < logit(0.95) = 2.944 < 4 · 0.847 = 3.39 (p 0.967).
  for (int i = 0; i < 3; ++i) safe_frame(0.05f, 0.05f);
  EXPECT_FALSE(grid.is_safe(0, 0));
  safe_frame(0.05f, 0.05f);
  EXPECT_TRUE(grid.is_safe(0, 0));
}

TEST_F(GridMapTest, ThresholdIsExactAtItsQuantisedBoundary) {
  const std::int16_t t = grid.safe_threshold_q();
  EXPECT_GE(GridMap::q_to_probability(t), 0.95);
  EXPECT_LT(GridMap::q_to_probability(static_cast<std::int16_t>(t - 1)), 0.95);
  ASSERT_TRUE(grid.set_cell(0, 0, t, GridMap::kUnknownHeight));
  ASSERT_TRUE(grid.set_cell(1, 0, static_cast<std::int16_t>(t - 1), GridMap::kUnknownHeight));
  EXPECT_TRUE(grid.is_safe(0, 0));
  EXPECT_FALSE(grid.is_safe(1, 0));
}

TEST_F(GridMapTest, OneUpdatePerCellPerFrame) {
  safe_frame(0.05f, 0.05f, 10);
  EXPECT_EQ(grid.logodds_q(0, 0), grid.hit_q());
  EXPECT_EQ(delta.changed_cells, 1);
}

TEST_F(GridMapTest, UnsafeWinsWithinAFrame) {
  const float safe[4] = {0.05f, 0.05f, 0.06f, 0.04f};
  const float unsafe[2] = {0.07f, 0.07f};
  ASSERT_TRUE(grid.update(safe, 2, unsafe, 1, &delta));
  EXPECT_EQ(grid.logodds_q(0, 0), grid.miss_q());
}

TEST_F(GridMapTest, DeltaCoversChangedCellsAcrossTiles) {
  const float safe[6] = {-0.05f, -0.05f, 6.45f, 0.15f, 0.25f, 12.85f};
  ASSERT_TRUE(grid.update(safe, 3, nullptr, 0, &delta));
  EXPECT_EQ(delta.changed_cells, 3);
  EXPECT_EQ(delta.box, (CellBox{-1, -1, 64, 128}));
  EXPECT_EQ(delta.num_tiles, 3);
  EXPECT_EQ(grid.num_tiles(), 3);
  EXPECT_TRUE(grid.is_known(-1, -1));
  EXPECT_TRUE(grid.is_known(64, 1));
  EXPECT_TRUE(grid.is_known(2, 128));
  EXPECT_EQ(grid.tiles_box(), (CellBox{-64, -64, 127, 191}));
}

TEST_F(GridMapTest, HeightIsTheMeanOfSafePointsThenBlended) {
  const float xy[4] = {0.05f, 0.05f, 0.06f, 0.06f};
  const float z[2] = {1.0f, 1.2f};
  ASSERT_TRUE(grid.update(xy, 2, nullptr, 0, &delta, z));
  EXPECT_NEAR(grid.height_m(0, 0), 1.1, 1e-9);
  const float z2[2] = {2.1f, 2.1f};
  ASSERT_TRUE(grid.update(xy, 2, nullptr, 0, &delta, z2));
  EXPECT_NEAR(grid.height_m(0, 0), 1.1 + 0.25 * 1.0, 0.011);
  EXPECT_TRUE(std::isnan(grid.height_m(5, 5)));
}

TEST_F(GridMapTest, DropsNonFiniteAndFarPoints) {
  const float xy[6] = {NAN, 0.0f, 1e30f, 0.0f, 0.05f, 0.05f};
  ASSERT_TRUE(grid.update(xy, 3, nullptr, 0, &delta));
  EXPECT_EQ(grid.points_dropped(), 2u);
  EXPECT_EQ(delta.changed_cells, 1);
}

TEST_F(GridMapTest, TooManyPointsIsAnErrorAndAppliesNothing) {
  GridMap::Config c;
  c.max_points_per_frame = 2;
  GridMap small;
  ASSERT_TRUE(small.configure(c));
  const float xy[6] = {0.05f, 0.05f, 0.15f, 0.05f, 0.25f, 0.05f};
  const Status s = small.update(xy, 3, nullptr, 0, &delta);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_FALSE(small.is_known(0, 0));
}

TEST_F(GridMapTest, FullPoolRefusesNewTilesAndCounts) {
  GridMap::Config c;
  c.max_tiles = 1;
  GridMap small;
  ASSERT_TRUE(small.configure(c));
  const float xy[4] = {0.05f, 0.05f, 100.0f, 100.0f};
  ASSERT_TRUE(small.update(xy, 2, nullptr, 0, &delta));
  EXPECT_TRUE(small.is_known(0, 0));
  EXPECT_FALSE(small.is_known(1000, 1000));
  EXPECT_EQ(small.points_refused(), 1u);
  EXPECT_EQ(small.set_cell(2000, 0, 0, 0).code(), StatusCode::kResourceExhausted);
}

TEST_F(GridMapTest, ManyTilesStayFindable) {
  GridMap::Config c;
  c.max_tiles = 500;
  GridMap g;
  ASSERT_TRUE(g.configure(c));
  for (int ty = -10; ty < 10; ++ty)
    for (int tx = -12; tx < 13; ++tx) ASSERT_TRUE(g.set_cell(tx * 64 + 3, ty * 64 + 5, 100, 0));
  EXPECT_EQ(g.num_tiles(), 500);
  for (int ty = -10; ty < 10; ++ty)
    for (int tx = -12; tx < 13; ++tx) {
      const std::int32_t s = g.find_tile(tx, ty);
      ASSERT_GE(s, 0);
      EXPECT_EQ(g.tile_x(s), tx);
      EXPECT_EQ(g.tile_y(s), ty);
      EXPECT_EQ(g.logodds_q(tx * 64 + 3, ty * 64 + 5), 100);
    }
  EXPECT_EQ(g.find_tile(100, 100), -1);
}

TEST(GridMapConfig, RejectsBadValuesNamingTheField) {
  GridMap g;
  GridMap::Config c;
  c.cell_size_m = 0.0;
  Status s = g.configure(c);
  EXPECT_FALSE(s);
  EXPECT_NE(std::string(s.message()).find("cell_size_m"), std::string::npos);
  c = GridMap::Config{};
  c.p_hit = 0.3;
  s = g.configure(c);
  EXPECT_NE(std::string(s.message()).find("p_hit"), std::string::npos);
}

}  // namespace
}  // namespace alight::kernels
