#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "alight/kernels/moving_least_squares.hpp"
#include "test_cloud_util.hpp"

namespace alight::kernels {
namespace {

double sphere_rms(const PointCloud& c, const Eigen::Vector3d& centre, double r) {
  double s = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double e = (Eigen::Vector3d(c.x[i], c.y[i], c.z[i]) - centre).norm() - r;
    s += e * e;
  }
  return std::sqrt(s / c.size());
}

TEST(MovingLeastSquares, SmoothsANoisySphere) {
  const Eigen::Vector3d centre(0.2, -0.1, 1.5);
  auto in = testing::noisy_sphere(centre, 0.5, 20000, 0.005, 4);
  MovingLeastSquares mls;
  ASSERT_TRUE(
      mls.configure({.search_radius_m = 0.06, .polynomial_order = 2, .compute_normals = true},
                    in.size())
          .is_ok());
  PointCloud out;
  ASSERT_TRUE(mls.run(in, out).is_ok());
  ASSERT_EQ(out.size(), in.size());
  const double before = sphere_rms(in, centre, 0.5), after = sphere_rms(out, centre, 0.5);
  EXPECT_LT(after, 0.5 * before) << before << " -> " << after;
  ASSERT_TRUE(out.has_normals);
  for (std::size_t i = 0; i < out.size(); i += 97) {  // normals are radial
    const Eigen::Vector3d radial =
        (Eigen::Vector3d(out.x[i], out.y[i], out.z[i]) - centre).normalized();
    const Eigen::Vector3d n(out.normal_x[i], out.normal_y[i], out.normal_z[i]);
    EXPECT_GT(std::abs(n.dot(radial)), 0.99);
    EXPECT_GE(out.curvature[i], 0.0f);
  }
}

TEST(MovingLeastSquares, ReproducesAQuadraticSurfaceExactly) {
  // z = 0.5 x² − 0.3 xy + 0.2 y² is in the order-2 polynomial space: projection leaves it.
  PointCloud in;
  for (int i = -20; i <= 20; ++i)
    for (int j = -20; j <= 20; ++j) {
      const double x = 0.01 * i + 0.003 * std::sin(j), y = 0.01 * j + 0.002 * std::cos(i);
      in.push_back(float(x), float(y), float(0.5 * x * x - 0.3 * x * y + 0.2 * y * y));
    }
  MovingLeastSquares mls;
  ASSERT_TRUE(mls.configure({.search_radius_m = 0.04, .polynomial_order = 2}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(mls.run(in, out).is_ok());
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_NEAR(out.x[i], in.x[i], 2e-6);
    EXPECT_NEAR(out.z[i], in.z[i], 2e-6);
  }
}

TEST(MovingLeastSquares, OrderZeroProjectsOntoTheLocalPlane) {
  auto in = testing::noisy_plane({0, 0, 3}, {0.3, 0.2, 1}, 1.0, 4000, 0.003, 8);
  MovingLeastSquares mls;
  ASSERT_TRUE(mls.configure({.search_radius_m = 0.2, .polynomial_order = 0}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(mls.run(in, out).is_ok());
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, 0.2, 1).normalized();
  double before = 0, after = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    after += std::pow(n.dot(Eigen::Vector3d(out.x[i], out.y[i], out.z[i] - 3)), 2);
    before += std::pow(n.dot(Eigen::Vector3d(in.x[i], in.y[i], in.z[i] - 3)), 2);
  }
  EXPECT_LT(after, 0.1 * before);
}

TEST(MovingLeastSquares, SparsePointsAreDroppedAndDegenerateInputIsSafe) {
  MovingLeastSquares mls;
  EXPECT_FALSE(mls.configure({.search_radius_m = 0}, 8).is_ok());
  EXPECT_FALSE(mls.configure({.polynomial_order = 3}, 8).is_ok());
  ASSERT_TRUE(mls.configure({.search_radius_m = 0.1}, 8).is_ok());
  PointCloud in, out;
  EXPECT_TRUE(mls.run(in, out).is_ok());
  EXPECT_EQ(out.size(), 0u);
  in.push_back(0, 0, 0);
  in.push_back(0.01f, 0, 0);
  in.push_back(5, 5, 5);
  in.push_back(NAN, 0, 0);
  ASSERT_TRUE(mls.run(in, out).is_ok());
  EXPECT_EQ(out.size(), 0u);  // nobody has 3 neighbours
  PointCloud line;            // collinear: plane fit is degenerate but must not blow up
  for (int i = 0; i < 20; ++i) line.push_back(0.001f * i, 0, 0);
  ASSERT_TRUE(mls.run(line, out).is_ok());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_TRUE(std::isfinite(out.x[i]));
    EXPECT_NEAR(out.y[i], 0.0f, 1e-5);
  }
}

TEST(MovingLeastSquares, FarFromOriginKeepsPrecision) {
  auto in = testing::noisy_plane({0, 0, 0}, {0, 0, 1}, 1.0, 3000, 0.002, 2);
  in.origin_m = {500000.0, 4000000.0, 100.0};  // UTM: positions stored relative to origin
  MovingLeastSquares mls;
  ASSERT_TRUE(mls.configure({.search_radius_m = 0.1}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(mls.run(in, out).is_ok());
  EXPECT_EQ(out.origin_m, in.origin_m);
  double rms = 0;
  for (std::size_t i = 0; i < out.size(); ++i) rms += out.z[i] * out.z[i];
  EXPECT_LT(std::sqrt(rms / out.size()), 0.001);
}

TEST(MovingLeastSquares, ParallelEqualsSerial) {
#ifndef ALIGHT_HAVE_TBB
  GTEST_SKIP() << "built without oneTBB: there is no parallel path to compare";
#endif
  auto in = testing::noisy_sphere({0, 0, 0}, 1.0, 30000, 0.01, 6);
  MovingLeastSquares a, b;
  ASSERT_TRUE(a.configure({.search_radius_m = 0.05}, in.size()).is_ok());
  ASSERT_TRUE(b.configure({.search_radius_m = 0.05, .use_parallel = true}, in.size()).is_ok());
  PointCloud oa, ob;
  ASSERT_TRUE(a.run(in, oa).is_ok());
  ASSERT_TRUE(b.run(in, ob).is_ok());
  EXPECT_EQ(oa.x, ob.x);
  EXPECT_EQ(oa.z, ob.z);
}

// The float fast path agrees with the double (PCL-arithmetic) path on every point, falling
// back to it only rarely.
TEST(MovingLeastSquares, FastPathMatchesExactPath) {
  auto in = testing::noisy_sphere({0.1, 0.2, 1.2}, 0.3, 6000, 0.003, 21);
  MovingLeastSquares mls;
  ASSERT_TRUE(mls.configure({.search_radius_m = 0.05, .polynomial_order = 2}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(mls.run(in, out).is_ok());
  EXPECT_LT(mls.exact_fallbacks(), in.size() / 20);
  std::vector<float> scratch(mls.scratch_floats());
  std::vector<double> exact_scratch(3 * 4096);
  double worst = 0;
  std::size_t compared = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    bool truncated = false;
    const auto fast = mls.project(in, i, scratch.data(), exact_scratch.data(), truncated);
    const auto exact = mls.project_exact(in, i, exact_scratch.data(), truncated);
    ASSERT_EQ(fast.valid, exact.valid) << i;
    if (!fast.valid) continue;
    ++compared;
    worst = std::max({worst, std::abs(double(fast.x) - exact.x), std::abs(double(fast.y) - exact.y),
                      std::abs(double(fast.z) - exact.z)});
  }
  EXPECT_GT(compared, in.size() / 2);
  EXPECT_LE(worst, 1e-6);
}

}  // namespace
}  // namespace alight::kernels
