// assess_survey: a world-frame cloud through overlapping blocks of the planes test into the
// landing grid (`alight assess`).
#include <gtest/gtest.h>

#include <cmath>

#include "alight/kernels/assess.hpp"
#include "alight/stages/survey_assess.hpp"
#include "alight/types.hpp"

namespace alight::stages {
namespace {

using kernels::GridMap;
using kernels::PointCloud;

constexpr double kSpacing = 0.05;

// A 6 x 6 m level floor at z = 0 sampled every 5 cm at sample centres, with:
//   a 0.6 x 0.6 m box, 0.5 m tall, over [1.5, 2.1) x [1.5, 2.1) (its top is a level plane too
//     small for the patch);
//   a 1 x 1 m patch of water over [4, 5) x [4, 5) (level, but of an unsafe class);
//   a 25 deg slope over x in [5, 6), rising from z = 0 at x = 5.
PointCloud survey_cloud(bool labelled) {
  PointCloud c;
  c.has_label = labelled;
  const int n = static_cast<int>(std::lround(6.0 / kSpacing));
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double x = (i + 0.5) * kSpacing, y = (j + 0.5) * kSpacing;
      double z = 0.0;
      SemanticClass cls = SemanticClass::kSafeLanding;
      if (x >= 1.5 && x < 2.1 && y >= 1.5 && y < 2.1) {
        z = 0.5;
        cls = SemanticClass::kManMadeObstacles;
      } else if (x >= 4.0 && x < 5.0 && y >= 4.0 && y < 5.0) {
        cls = SemanticClass::kWater;
      } else if (x >= 5.0) {
        z = (x - 5.0) * std::tan(25.0 * M_PI / 180.0);
      }
      c.push_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
      if (labelled) c.label.back() = static_cast<std::uint32_t>(cls);
    }
  }
  return c;
}

struct Assessed {
  GridMap grid;
  SurveyAssessStats stats;
};

void assess(const PointCloud& cloud, bool use_labels, Assessed* out) {
  GridMap::Config gc;
  gc.max_tiles = 64;
  gc.max_points_per_frame = static_cast<std::int32_t>(2 * kMaxCloudPoints);
  ASSERT_TRUE(out->grid.configure(gc).is_ok());
  SurveyAssessConfig sc;
  sc.use_labels = use_labels;
  const Status s = assess_survey(cloud, sc, &out->grid, &out->stats);
  ASSERT_TRUE(s.is_ok()) << s.message();
}

// Cells whose centre lies in [x0, x1) x [y0, y1), all safe or all not.
int count_safe(const GridMap& g, double x0, double y0, double x1, double y1, int* cells) {
  int safe = 0;
  *cells = 0;
  for (int iy = static_cast<int>(std::floor(y0 / 0.1)); (iy + 0.5) * 0.1 < y1; ++iy)
    for (int ix = static_cast<int>(std::floor(x0 / 0.1)); (ix + 0.5) * 0.1 < x1; ++ix) {
      if ((ix + 0.5) * 0.1 < x0 || (iy + 0.5) * 0.1 < y0) continue;
      ++*cells;
      safe += g.is_safe(ix, iy) ? 1 : 0;
    }
  return safe;
}

TEST(SurveyAssess, EveryPointIsJudgedInFourBlocks) {
  Assessed a;
  assess(survey_cloud(true), true, &a);
  // Stride 2 m: lattice squares 0..2 on each axis, block corners -1..2, 4 x 4 blocks.
  EXPECT_EQ(a.stats.blocks, 16u);
  EXPECT_EQ(a.stats.points, 120u * 120u);
  EXPECT_EQ(a.stats.safe_evidence + a.stats.unsafe_evidence, 4u * a.stats.points);
  EXPECT_EQ(a.stats.points_unsafe_class, 12u * 12u + 20u * 20u);  // box + water samples
  EXPECT_EQ(a.stats.points_nonfinite, 0u);
}

TEST(SurveyAssess, FloorIsSafeBoxWaterAndSlopeAreNot) {
  Assessed a;
  assess(survey_cloud(true), true, &a);
  int cells = 0;
  // Open floor, away from the box, the water and the slope: every cell safe.
  EXPECT_EQ(count_safe(a.grid, 0.0, 2.5, 4.9, 3.8, &cells), cells);
  EXPECT_EQ(count_safe(a.grid, 2.4, 0.0, 4.9, 1.2, &cells), cells);
  EXPECT_GT(cells, 100);
  // The box, the water, and the slope 0.3 m past its foot (over 0.14 m up), none.
  EXPECT_EQ(count_safe(a.grid, 1.5, 1.5, 2.1, 2.1, &cells), 0);
  EXPECT_EQ(cells, 36);
  EXPECT_EQ(count_safe(a.grid, 4.0, 4.0, 5.0, 5.0, &cells), 0);
  EXPECT_EQ(cells, 100);
  EXPECT_EQ(count_safe(a.grid, 5.3, 0.0, 6.0, 6.0, &cells), 0);
  EXPECT_GT(cells, 300);
  // Every cell was observed.
  for (int iy = 0; iy < 60; ++iy)
    for (int ix = 0; ix < 60; ++ix) ASSERT_TRUE(a.grid.is_known(ix, iy)) << ix << ", " << iy;

  // The assessor picks a patch on the open floor: none of its cells is unsafe.
  kernels::Assessor assessor;
  ASSERT_TRUE(assessor.configure(&a.grid, kernels::Assessor::Config{}).is_ok());
  assessor.recompute_all();
  const kernels::LandingSite site = assessor.best(Eigen::Vector3d(1.8, 1.8, 0.0));
  ASSERT_TRUE(site.found);
  for (int iy = site.patch.min_y; iy <= site.patch.max_y; ++iy)
    for (int ix = site.patch.min_x; ix <= site.patch.max_x; ++ix)
      EXPECT_TRUE(a.grid.is_safe(ix, iy));
  EXPECT_GT(site.j_un_m, 0.2);
}

TEST(SurveyAssess, WithoutLabelsOnlyGeometryCounts) {
  Assessed a;
  assess(survey_cloud(true), false, &a);
  int cells = 0;
  EXPECT_EQ(a.stats.points_unsafe_class, 0u);
  // The water is level floor to the plane test.
  EXPECT_EQ(count_safe(a.grid, 4.0, 4.0, 5.0, 5.0, &cells), cells);
  EXPECT_EQ(cells, 100);
  EXPECT_EQ(count_safe(a.grid, 1.5, 1.5, 2.1, 2.1, &cells), 0);
  // An unlabelled cloud gives the same map.
  Assessed b;
  assess(survey_cloud(false), true, &b);
  for (int iy = 0; iy < 60; ++iy)
    for (int ix = 0; ix < 60; ++ix)
      ASSERT_EQ(a.grid.logodds_q(ix, iy), b.grid.logodds_q(ix, iy)) << ix << ", " << iy;
}

TEST(SurveyAssess, FourSafeBlocksMakeACellSafeThreeDoNot) {
  // The datasheet's rule with the grid's defaults: every point is judged in four blocks, and
  // only four safe observations out of four reach p >= 0.95.
  GridMap g;
  ASSERT_TRUE(g.configure(GridMap::Config{}).is_ok());
  EXPECT_TRUE(g.is_safe_q(static_cast<std::int16_t>(4 * g.hit_q())));
  EXPECT_FALSE(g.is_safe_q(static_cast<std::int16_t>(3 * g.hit_q() + g.miss_q())));
  EXPECT_FALSE(g.is_safe_q(static_cast<std::int16_t>(3 * g.hit_q())));
}

TEST(SurveyAssess, NonFinitePointsAreDroppedAndCounted) {
  PointCloud c = survey_cloud(true);
  c.x[0] = NAN;
  c.z[1] = INFINITY;
  Assessed a;
  assess(c, true, &a);
  EXPECT_EQ(a.stats.points_nonfinite, 2u);
  EXPECT_EQ(a.stats.safe_evidence + a.stats.unsafe_evidence, 4u * (a.stats.points - 2));
}

// 3 cm of Gaussian height noise on the floor (deterministic): without smoothing, a sample
// beyond 5 cm somewhere in a cell keeps it unsafe (over a fifth of the cells); MLS smoothing first
// recovers the floor (over 99 %).
TEST(SurveyAssess, SmoothingRecoversANoisyFloor) {
  PointCloud c = survey_cloud(true);
  std::uint64_t state = 12345;
  auto uniform = [&state] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return ((state >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  };
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double g = std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * M_PI * uniform());
    c.z[i] += static_cast<float>(0.03 * g);
  }
  Assessed raw, smooth;
  assess(c, true, &raw);
  GridMap::Config gc;
  gc.max_tiles = 64;
  gc.max_points_per_frame = static_cast<std::int32_t>(2 * kMaxCloudPoints);
  ASSERT_TRUE(smooth.grid.configure(gc).is_ok());
  SurveyAssessConfig sc;
  sc.mls_radius_m = 0.15;
  ASSERT_TRUE(assess_survey(c, sc, &smooth.grid, &smooth.stats).is_ok());
  EXPECT_EQ(smooth.stats.points_unsmoothed, 0u);
  int cells = 0;
  const int raw_safe = count_safe(raw.grid, 0.0, 2.5, 4.9, 3.8, &cells);
  const int smooth_safe = count_safe(smooth.grid, 0.0, 2.5, 4.9, 3.8, &cells);
  EXPECT_LT(raw_safe, cells * 8 / 10);
  EXPECT_GE(smooth_safe, cells - cells / 100);                        // 634 of 637 when written
  EXPECT_EQ(count_safe(smooth.grid, 1.5, 1.5, 2.1, 2.1, &cells), 0);  // the box stays unsafe
}

TEST(SurveyAssess, RejectsAnUnconfiguredGridAndABadBlockSize) {
  GridMap g;
  SurveyAssessStats st;
  EXPECT_FALSE(assess_survey(survey_cloud(false), SurveyAssessConfig{}, &g, &st).is_ok());
  ASSERT_TRUE(g.configure(GridMap::Config{}).is_ok());
  SurveyAssessConfig sc;
  sc.block_m = 0.1;
  const Status s = assess_survey(survey_cloud(false), sc, &g, &st);
  EXPECT_EQ(s.code(), StatusCode::kOutOfRange);
  EXPECT_NE(std::string(s.message()).find("block_m"), std::string::npos);
}

}  // namespace
}  // namespace alight::stages
