#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/neighbor_grid.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "test_cloud_util.hpp"

namespace alight::kernels {
namespace {

TEST(NeighborGrid, NearestKMatchesBruteForce) {
  auto cloud = testing::noisy_plane({0, 0, 1}, {0.2, 0.1, 1}, 2.0, 3000, 0.01, 11);
  testing::append(cloud, testing::noisy_sphere({3, 0, 1}, 0.2, 500, 0.0, 12));
  cloud.push_back(10, 10, 10);  // an isolated point far from everything
  NeighborGrid grid;
  grid.reserve(cloud.size());
  ASSERT_TRUE(grid.build_for_knn(cloud, 11).is_ok());
  std::vector<std::uint32_t> idx(11);
  std::vector<float> d2(11);
  for (std::size_t q = 0; q < cloud.size(); q += 7) {
    std::vector<float> all;
    for (std::size_t j = 0; j < cloud.size(); ++j) {
      const float dx = cloud.x[q] - cloud.x[j], dy = cloud.y[q] - cloud.y[j],
                  dz = cloud.z[q] - cloud.z[j];
      all.push_back(dx * dx + dy * dy + dz * dz);
    }
    std::sort(all.begin(), all.end());
    ASSERT_EQ(grid.nearest_k(cloud.x[q], cloud.y[q], cloud.z[q], 11, idx.data(), d2.data()), 11);
    for (int k = 0; k < 11; ++k) ASSERT_EQ(d2[k], all[k]) << "query " << q << " rank " << k;
    std::vector<float> scratch(cloud.size() + 4), fast(11);
    ASSERT_EQ(
        grid.nearest_k_sq_dist(cloud.x[q], cloud.y[q], cloud.z[q], 11, fast.data(), scratch.data()),
        11);
    for (int k = 0; k < 11; ++k) ASSERT_EQ(fast[k], all[k]) << "query " << q << " rank " << k;
  }
}

TEST(NeighborGrid, RadiusSearchMatchesBruteForce) {
  auto cloud = testing::noisy_sphere({0, 0, 0}, 1.0, 4000, 0.05, 5);
  NeighborGrid grid;
  ASSERT_TRUE(grid.build(cloud, 0.1f).is_ok());
  for (std::size_t q = 0; q < cloud.size(); q += 13) {
    std::size_t expect = 0, got = 0;
    for (std::size_t j = 0; j < cloud.size(); ++j) {
      const float dx = cloud.x[q] - cloud.x[j], dy = cloud.y[q] - cloud.y[j],
                  dz = cloud.z[q] - cloud.z[j];
      expect += dx * dx + dy * dy + dz * dz < 0.1f * 0.1f;
    }
    grid.for_each_within(cloud.x[q], cloud.y[q], cloud.z[q], 0.1f,
                         [&](std::uint32_t, float) { ++got; });
    ASSERT_EQ(got, expect);
  }
}

TEST(StatisticalOutlierRemoval, InjectedOutliersAreRemoved) {
  auto cloud = testing::noisy_plane({0, 0, 2}, {0, 0, 1}, 1.0, 5000, 0.002, 21);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f), h(0.3f, 1.0f);
  const std::size_t first_outlier = cloud.size();
  for (int i = 0; i < 50; ++i) cloud.push_back(u(rng), u(rng), 2.0f + h(rng));
  StatisticalOutlierRemoval sor;
  ASSERT_TRUE(sor.configure({.mean_k = 20, .stddev_mul = 1.0}, cloud.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(sor.run(cloud, out).is_ok());
  for (std::size_t i = 0; i < out.size(); ++i) EXPECT_LT(std::abs(out.z[i] - 2.0f), 0.05f);
  EXPECT_GT(out.size(), first_outlier * 8 / 10);  // most of the plane survives
  for (std::size_t i = first_outlier; i < cloud.size(); ++i)
    EXPECT_GT(sor.mean_distances()[i], sor.threshold_m());
}

TEST(StatisticalOutlierRemoval, DegenerateInputs) {
  StatisticalOutlierRemoval sor;
  EXPECT_FALSE(sor.configure({.mean_k = 0}, 10).is_ok());
  ASSERT_TRUE(sor.configure({.mean_k = 5}, 10).is_ok());
  PointCloud empty, out;
  EXPECT_TRUE(sor.run(empty, out).is_ok());
  EXPECT_EQ(out.size(), 0u);
  PointCloud few;
  for (int i = 0; i < 5; ++i) few.push_back(float(i), 0, 0);
  few.push_back(NAN, 0, 0);
  const Status s = sor.run(few, out);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(out.size(), 0u);
  PointCloud same;  // all points coincide: every distance is 0, all kept
  for (int i = 0; i < 20; ++i) same.push_back(1, 2, 3);
  ASSERT_TRUE(sor.run(same, out).is_ok());
  EXPECT_EQ(out.size(), 20u);
}

TEST(StatisticalOutlierRemoval, ParallelEqualsSerial) {
#ifndef ALIGHT_HAVE_TBB
  GTEST_SKIP() << "built without oneTBB: there is no parallel path to compare";
#endif
  auto cloud = testing::noisy_sphere({0, 0, 0}, 1.0, 60000, 0.01, 9);
  StatisticalOutlierRemoval a, b;
  ASSERT_TRUE(a.configure({.mean_k = 20}, cloud.size()).is_ok());
  ASSERT_TRUE(b.configure({.mean_k = 20, .use_parallel = true}, cloud.size()).is_ok());
  PointCloud oa, ob;
  ASSERT_TRUE(a.run(cloud, oa).is_ok());
  ASSERT_TRUE(b.run(cloud, ob).is_ok());
  EXPECT_EQ(a.mean_distances(), b.mean_distances());
  EXPECT_EQ(oa.x, ob.x);
}

TEST(StatisticalOutlierRemoval, PclGoldenBunnyK50Keeps352) {
  const std::string path = testing::shared_pcl_file("bun0.pcd");
  ALIGHT_REQUIRE_SHARED_FILE(path);
  PointCloud in, out;
  ASSERT_TRUE(read_pcd(path, in).is_ok());
  StatisticalOutlierRemoval sor;
  ASSERT_TRUE(sor.configure({.mean_k = 50, .stddev_mul = 1.0}, in.size()).is_ok());
  ASSERT_TRUE(sor.run(in, out).is_ok());
  EXPECT_EQ(out.size(), 352u);
}

}  // namespace
}  // namespace alight::kernels
