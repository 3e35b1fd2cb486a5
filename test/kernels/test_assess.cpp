#include "alight/kernels/assess.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace alight::kernels {
namespace {

// Fills cells [x0, x1] × [y0, y1] with log-odds q.
void fill(GridMap& g, int x0, int y0, int x1, int y1, std::int16_t q,
          std::int16_t height_cm = GridMap::kUnknownHeight) {
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) ASSERT_TRUE(g.set_cell(x, y, q, height_cm));
}

class AssessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(grid.configure(GridMap::Config{}));
    safe = grid.clamp_max_q();
    unsafe = grid.clamp_min_q();
  }
  void assess() {
    ASSERT_TRUE(assessor.configure(&grid, Assessor::Config{}));
    assessor.recompute_all();
  }
  GridMap grid;
  Assessor assessor;
  std::int16_t safe = 0, unsafe = 0;
};

TEST_F(AssessTest, PatchIsFiveCellsForTheDefaultDrone) {
  assess();
  EXPECT_EQ(assessor.patch_cells(), 5);  // ceil(1.85 · 0.27 / 0.1) = ceil(4.995)
  EXPECT_EQ(assessor.cap_cells(), 20);
}

TEST_F(AssessTest, NoCandidatesMeansNoSite) {
  fill(grid, 0, 0, 3, 3, safe);  // 4 × 4 is smaller than a patch
  assess();
  EXPECT_FALSE(assessor.best(Eigen::Vector3d(0, 0, 3)).found);
}

TEST_F(AssessTest, SquareWithDroneAboveCentre) {
  fill(grid, 0, 0, 10, 10, safe, 150);  // 11 × 11 safe cells, unknown around
  assess();
  const LandingSite s = assessor.best(Eigen::Vector3d(0.55, 0.55, 3.0));
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.centre, (CellIndex{5, 5}));
  EXPECT_NEAR(s.j_d_m, 0.0, 1e-12);
  EXPECT_NEAR(s.j_un_m, 0.6, 1e-12);  // 6 cells to the unknown ring at -1 and 11
  EXPECT_NEAR(s.cost, 0.35 / 0.6, 1e-12);
  EXPECT_NEAR(s.position_W.x(), 0.55, 1e-12);
  EXPECT_NEAR(s.position_W.y(), 0.55, 1e-12);
  EXPECT_NEAR(s.position_W.z(), 1.5, 1e-12);
  EXPECT_EQ(s.patch, (CellBox{3, 3, 7, 7}));
  EXPECT_NEAR(s.energy_m, 1.5, 1e-12);
}

TEST_F(AssessTest, LongStripTradesDistanceAgainstClearance) {
  fill(grid, 0, 0, 199, 10, safe);  // 20 m × 1.1 m strip
  assess();
  // Drone far beyond the strip's end. Centre x = 194 is the last with J_un = 0.6 m; x = 195
  // is 0.1 m closer (α·0.1 = 0.065) but loses β(1/0.5 − 1/0.6) = 0.117.
  const Eigen::Vector3d drone(50.0, 0.55, 3.0);
  const LandingSite s = assessor.best(drone);
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.centre, (CellIndex{194, 5}));
  EXPECT_NEAR(s.j_un_m, 0.6, 1e-12);
  EXPECT_NEAR(s.j_d_m, 50.0 - 19.45, 1e-9);
  EXPECT_NEAR(s.cost, 0.65 * (50.0 - 19.45) + 0.35 / 0.6, 1e-9);
  const LandingSite next = assessor.evaluate({195, 5}, drone);
  ASSERT_TRUE(next.found);
  EXPECT_NEAR(next.j_un_m, 0.5, 1e-12);
  EXPECT_GT(next.cost, s.cost);
}

TEST_F(AssessTest, JunIsTheEuclideanDistanceToTheNearestBadCell) {
  fill(grid, 0, 0, 99, 99, safe);
  ASSERT_TRUE(grid.set_cell(53, 54, unsafe, 0));
  assess();
  const LandingSite s = assessor.evaluate({50, 50}, Eigen::Vector3d(5.05, 5.05, 0));
  ASSERT_TRUE(s.found);
  EXPECT_NEAR(s.j_un_m, 0.5, 1e-12);  // (3, 4) cells away
  // Far from every bad cell J_un saturates at the cap.
  fill(grid, 100, 0, 199, 99, safe);
  assess();
  EXPECT_NEAR(assessor.evaluate({150, 50}, Eigen::Vector3d::Zero()).j_un_m, 2.0, 1e-12);
}

TEST_F(AssessTest, ClearanceKeepsSitesAwayFromBadCells) {
  fill(grid, 0, 0, 99, 99, safe);
  ASSERT_TRUE(grid.set_cell(53, 54, unsafe, 0));  // a person's cell, say
  Assessor::Config c;
  c.min_clearance_m = 0.6;
  ASSERT_TRUE(assessor.configure(&grid, c));
  assessor.recompute_all();
  EXPECT_FALSE(assessor.evaluate({50, 50}, Eigen::Vector3d::Zero()).found);  // 0.5 m away
  EXPECT_TRUE(assessor.evaluate({53, 60}, Eigen::Vector3d::Zero()).found);   // 0.6 m away
  // The drone right above the bad cell lands at least 0.6 m from it, not next to it.
  const LandingSite s = assessor.best(Eigen::Vector3d(5.35, 5.45, 2.0));
  ASSERT_TRUE(s.found);
  EXPECT_GE(s.j_un_m, 0.6 - 1e-12);
  EXPECT_GE(std::hypot(s.centre.x - 53, s.centre.y - 54), 6.0 - 1e-9);
  c.min_clearance_m = 2.5;  // beyond the cap: refused
  EXPECT_FALSE(assessor.configure(&grid, c));
}

TEST_F(AssessTest, UnknownCellInsideBlocksPatches) {
  fill(grid, 0, 0, 20, 20, safe);
  ASSERT_TRUE(grid.set_cell(10, 10, GridMap::kUnknownLogOdds, 0));
  assess();
  for (int y = 8; y <= 12; ++y)
    for (int x = 8; x <= 12; ++x) EXPECT_EQ(assessor.layer(x, y), 0) << x << "," << y;
  EXPECT_GT(assessor.layer(7, 10), 0);
}

TEST_F(AssessTest, ThresholdBoundaryDecidesCandidacy) {
  const std::int16_t t = grid.safe_threshold_q();
  fill(grid, 0, 0, 4, 4, t);  // exactly at threshold: candidate
  fill(grid, 10, 0, 14, 4, t);
  ASSERT_TRUE(grid.set_cell(12, 2, static_cast<std::int16_t>(t - 1), 0));  // one just below
  assess();
  EXPECT_GT(assessor.layer(2, 2), 0);
  EXPECT_EQ(assessor.layer(12, 2), 0);
  const LandingSite s = assessor.best(Eigen::Vector3d(1.25, 0.25, 2));
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.centre, (CellIndex{2, 2}));
}

TEST_F(AssessTest, FollowsAReconfiguredGrid) {
  fill(grid, 0, 0, 10, 10, safe);
  assess();
  ASSERT_TRUE(assessor.best(Eigen::Vector3d(0.5, 0.5, 2)).found);
  ASSERT_TRUE(grid.configure(grid.config()));  // as load_map does
  EXPECT_EQ(assessor.layer(5, 5), 0);
  fill(grid, 100, 100, 110, 110, safe);  // new content, no delta: the rebuild must see it
  const LandingSite s = assessor.best(Eigen::Vector3d(0.5, 0.5, 2));
  ASSERT_TRUE(s.found);
  EXPECT_EQ(s.centre, (CellIndex{105, 105}));
  GridMap::Config other = grid.config();
  other.max_tiles = 8;
  ASSERT_TRUE(grid.configure(other));
  fill(grid, 0, 0, 10, 10, safe);
  EXPECT_FALSE(assessor.best(Eigen::Vector3d(0.5, 0.5, 2)).found);  // needs configure()
}

TEST_F(AssessTest, SiteStillSafeFollowsTheMap) {
  fill(grid, 0, 0, 10, 10, safe);
  assess();
  const LandingSite s = assessor.best(Eigen::Vector3d(0.5, 0.5, 2));
  ASSERT_TRUE(s.found);
  EXPECT_TRUE(site_still_safe(grid, s));
  ASSERT_TRUE(grid.set_cell(s.patch.max_x, s.patch.min_y, unsafe, 0));
  EXPECT_FALSE(site_still_safe(grid, s));
  EXPECT_FALSE(site_still_safe(grid, LandingSite{}));
}

TEST_F(AssessTest, EnergyTermPrefersTheLowerSite) {
  fill(grid, 0, 0, 10, 10, safe, 200);           // a 2 m high platform centred at x = 0.55
  fill(grid, 30, 0, 40, 10, safe, 0);            // ground centred at x = 3.55
  const Eigen::Vector3d drone(2.05, 0.55, 0.0);  // on the ground, midway in 2D
  ASSERT_TRUE(assessor.configure(&grid, Assessor::Config{}));
  assessor.recompute_all();
  // Without the energy term both squares are mirror images.
  EXPECT_NEAR(assessor.evaluate({5, 5}, drone).cost, assessor.evaluate({35, 5}, drone).cost, 1e-9);
  Assessor::Config c;
  c.gamma_energy = 1.0;
  ASSERT_TRUE(assessor.configure(&grid, c));
  assessor.recompute_all();
  const LandingSite s = assessor.best(drone);
  ASSERT_TRUE(s.found);
  EXPECT_GE(s.centre.x, 30);
  EXPECT_NEAR(s.position_W.z(), 0.0, 1e-12);
  EXPECT_NEAR(assessor.evaluate({5, 5}, drone).energy_m, 2.5, 1e-9);  // hypot(1.5, 2)
}

// ---- incremental against brute force ----

struct Reference {
  int min_sq = 0;  // min_clearance², cells²
  std::uint16_t value(const GridMap& g, int k, int cap, std::uint16_t cap_sq, int x, int y) {
    const int h = k / 2;
    for (int j = y - h; j < y - h + k; ++j)
      for (int i = x - h; i < x - h + k; ++i)
        if (!g.is_safe(i, j)) return 0;
    int best = std::numeric_limits<int>::max();
    for (int j = y - cap; j <= y + cap; ++j)
      for (int i = x - cap; i <= x + cap; ++i)
        if (!g.is_safe(i, j)) best = std::min(best, (i - x) * (i - x) + (j - y) * (j - y));
    if (best < min_sq) return 0;
    return static_cast<std::uint16_t>(std::min<int>(best, cap_sq));
  }
};

void random_frame(std::mt19937& rng, float cx, float cy, std::vector<float>* safe_xy,
                  std::vector<float>* unsafe_xy) {
  safe_xy->clear();
  unsafe_xy->clear();
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::bernoulli_distribution is_unsafe(0.01);
  for (int i = 0; i < 1500; ++i) {
    const float x = cx + 2.0f * u(rng), y = cy + 1.5f * u(rng);
    std::vector<float>* out = is_unsafe(rng) ? unsafe_xy : safe_xy;
    out->insert(out->end(), {x, y});
  }
}

void check_against_reference(const GridMap& grid, Assessor& inc, const Assessor::Config& cfg,
                             std::mt19937& rng, int step) {
  Reference ref;
  ref.min_sq =
      static_cast<int>(std::lround(std::pow(cfg.min_clearance_m / grid.config().cell_size_m, 2)));
  const int k = inc.patch_cells(), cap = inc.cap_cells();
  const double cap_cells = cfg.j_un_cap_m / grid.config().cell_size_m;
  const auto cap_sq = static_cast<std::uint16_t>(std::ceil(cap_cells * cap_cells - 1e-9));
  const CellBox all = grid.tiles_box();
  std::int64_t candidates = 0;
  LandingSite brute;
  std::uniform_real_distribution<double> u(-6.0, 6.0);
  const Eigen::Vector3d drone(u(rng), u(rng), 2.0);
  for (int y = all.min_y; y <= all.max_y; ++y)
    for (int x = all.min_x; x <= all.max_x; ++x) {
      const std::uint16_t expect = ref.value(grid, k, cap, cap_sq, x, y);
      ASSERT_EQ(inc.layer(x, y), expect) << "step " << step << " cell " << x << "," << y;
      if (expect == 0) continue;
      ++candidates;
      const LandingSite s = inc.evaluate({x, y}, drone);
      if (!brute.found || s.cost < brute.cost) brute = s;  // row-major scan: first wins ties
    }
  const LandingSite fast = inc.best(drone);
  ASSERT_EQ(fast.found, brute.found) << "step " << step;
  if (brute.found) {
    EXPECT_EQ(fast.centre, brute.centre) << "step " << step;
    EXPECT_EQ(fast.cost, brute.cost) << "step " << step;
  }
  // And a from-scratch assessor agrees everywhere.
  Assessor full;
  ASSERT_TRUE(full.configure(&grid, cfg));
  full.recompute_all();
  for (int y = all.min_y; y <= all.max_y; ++y)
    for (int x = all.min_x; x <= all.max_x; ++x)
      ASSERT_EQ(full.layer(x, y), inc.layer(x, y)) << "step " << step;
  const LandingSite again = full.best(drone);
  EXPECT_EQ(again.centre, fast.centre);
  std::printf("step %d: %lld candidates, best %s\n", step, static_cast<long long>(candidates),
              fast.found ? "found" : "none");
  if (step > 30) {
    EXPECT_GT(candidates, 100) << "the sequence should build landable areas";
  }
}

void run_random_sequence(const Assessor::Config& cfg, unsigned seed, bool sparse_frames,
                         bool prefilled_field = false) {
  GridMap grid;
  GridMap::Config gc;
  gc.max_tiles = 64;
  ASSERT_TRUE(grid.configure(gc));
  Assessor inc;
  ASSERT_TRUE(inc.configure(&grid, cfg));
  std::mt19937 rng(seed);
  if (prefilled_field) {
    // A wide field just above the threshold: one unsafe observation flips a cell, so a few
    // isolated obstacles move J_un far out to the cap.
    const auto q = static_cast<std::int16_t>(grid.safe_threshold_q() + 100);
    for (int y = -40; y < 40; ++y)
      for (int x = -40; x < 40; ++x) ASSERT_TRUE(grid.set_cell(x, y, q, 0));
    inc.recompute_all();
  }
  // Frames revisit a few places (as a survey pattern does), so cells get the four hits that
  // make them safe, while jitter and random unsafe points keep changing the patches.
  const float centres[3][2] = {{-2.0f, -1.0f}, {1.0f, 1.0f}, {3.0f, -2.0f}};
  std::uniform_real_distribution<float> jitter(-0.4f, 0.4f);
  std::vector<float> s, un;
  GridDelta delta;
  for (int step = 0; step < 36; ++step) {
    const float* c = centres[rng() % 3];
    random_frame(rng, c[0] + jitter(rng), c[1] + jitter(rng), &s, &un);
    if (prefilled_field) {  // only a handful of obstacles, anywhere in the field
      s.clear();
      un.clear();
      std::uniform_real_distribution<float> field(-3.9f, 3.9f);
      for (int i = 0; i < 1 + step % 3; ++i) un.insert(un.end(), {field(rng), field(rng)});
    }
    if (sparse_frames && step % 3 == 2) {  // two far-apart points: a huge, sparse delta box
      s = {-7.9f, -7.9f, 7.9f, 7.9f};
      un = {7.0f, -7.5f};
    }
    ASSERT_TRUE(grid.update(s.data(), static_cast<std::int32_t>(s.size() / 2), un.data(),
                            static_cast<std::int32_t>(un.size() / 2), &delta));
    inc.apply(delta);
    if (step % 3 == 2 || step > 30) {
      check_against_reference(grid, inc, cfg, rng, step);
      if (::testing::Test::HasFatalFailure()) return;
    }
  }
}

TEST(AssessIncremental, EqualsFullRecomputationSmallCap) {
  Assessor::Config c;
  c.j_un_cap_m = 0.8;
  c.max_chunk_cells = 64;
  run_random_sequence(c, 7, false);
}

TEST(AssessIncremental, EqualsFullRecomputationDefaultCapAndSparseDeltas) {
  Assessor::Config c;
  c.j_un_cap_m = 1.25;     // not a whole number of cells: cap² = 156.25 → 157
  c.max_chunk_cells = 64;  // the sparse 158-cell deltas take the per-tile path
  run_random_sequence(c, 99, true);
}

TEST(AssessIncremental, EqualsFullRecomputationWithAClearance) {
  Assessor::Config c;
  c.j_un_cap_m = 1.2;
  c.min_clearance_m = 0.5;  // (3, 4) cells: a Euclidean, not a square, margin
  run_random_sequence(c, 31, false, true);
}

TEST(AssessIncremental, EqualsFullRecomputationWithIsolatedObstacles) {
  Assessor::Config c;
  c.j_un_cap_m = 1.5;
  run_random_sequence(c, 2024, false, true);
}

TEST(AssessIncremental, OverflowingDeltaFallsBackToChunksOfItsBox) {
  GridMap grid;
  ASSERT_TRUE(grid.configure(GridMap::Config{}));
  Assessor::Config c;
  c.j_un_cap_m = 1.0;
  c.max_chunk_cells = 64;
  Assessor inc, full;
  ASSERT_TRUE(inc.configure(&grid, c));
  std::mt19937 rng(3);
  const std::int16_t safe = grid.clamp_max_q(), bad = grid.clamp_min_q();
  GridDelta delta;
  for (int y = -70; y < 90; ++y)
    for (int x = -30; x < 200; ++x)
      ASSERT_TRUE(grid.set_cell(x, y, rng() % 150 == 0 ? bad : safe, 0, &delta));
  delta.tiles_overflow = true;  // as if more than kMaxTiles tiles had changed
  inc.apply(delta);
  ASSERT_TRUE(full.configure(&grid, c));
  full.recompute_all();
  const CellBox all = grid.tiles_box();
  std::int64_t candidates = 0;
  for (int y = all.min_y; y <= all.max_y; ++y)
    for (int x = all.min_x; x <= all.max_x; ++x) {
      ASSERT_EQ(inc.layer(x, y), full.layer(x, y)) << x << "," << y;
      candidates += inc.layer(x, y) > 0;
    }
  EXPECT_GT(candidates, 10000);
  const Eigen::Vector3d drone(3.0, 2.0, 1.0);
  EXPECT_EQ(inc.best(drone).centre, full.best(drone).centre);
}

TEST(AssessConfig, RejectsUnconfiguredGridAndBadCap) {
  GridMap grid;
  Assessor a;
  EXPECT_EQ(a.configure(&grid, Assessor::Config{}).code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(grid.configure(GridMap::Config{}));
  Assessor::Config c;
  c.j_un_cap_m = 0.05;
  const Status s = a.configure(&grid, c);
  EXPECT_FALSE(s);
  EXPECT_NE(std::string(s.message()).find("j_un_cap_m"), std::string::npos);
}

}  // namespace
}  // namespace alight::kernels
