#include <gtest/gtest.h>

#include <cmath>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "test_cloud_util.hpp"

namespace alight::kernels {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

TEST(RansacPlanes, RecoversTheSlopeOfANoisyTiltedPlane) {
  for (double tilt_deg : {0.0, 7.5, 14.0, 40.0}) {
    const Eigen::Vector3d n(std::sin(tilt_deg * kDeg), 0, std::cos(tilt_deg * kDeg));
    auto cloud = testing::noisy_plane({0.5, -0.3, 2.0}, n, 2.0, 5000, 0.01, 17);
    testing::append(cloud, testing::noisy_sphere({0, 0, 2.5}, 0.3, 1000, 0.0, 18));  // clutter
    RansacPlanes rp;
    ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.03}, cloud.size()).is_ok());
    ASSERT_TRUE(rp.run(cloud).is_ok());
    ASSERT_EQ(rp.planes().size(), 1u);
    const Plane& p = rp.planes()[0];
    EXPECT_NEAR(p.slope_rad / kDeg, tilt_deg, 0.5);
    EXPECT_NEAR(plane_slope_rad(p.normal) / kDeg, tilt_deg, 0.5);
    EXPECT_GT(p.inlier_count, 4800u);
    EXPECT_NEAR(p.rms_distance_m, 0.01, 0.002);
    const PlaneRoughness r = plane_roughness(cloud, p);
    EXPECT_EQ(r.count, cloud.size());
    EXPECT_GT(r.max_m, 0.1);  // the clutter is far from the plane
  }
}

TEST(RansacPlanes, ExtractsTheFacesOfABox) {
  // Three faces of an axis-aligned box, as a camera would see them.
  PointCloud cloud;
  testing::append(cloud, testing::noisy_plane({0, 0, 0}, {0, 0, 1}, 1.0, 3000, 0.001, 1));
  testing::append(cloud, testing::noisy_plane({0.5, 0, 0.5}, {1, 0, 0}, 1.0, 2000, 0.001, 2));
  testing::append(cloud, testing::noisy_plane({0, 0.5, 0.5}, {0, 1, 0}, 1.0, 1000, 0.001, 3));
  RansacPlanes rp;
  ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.01, .max_planes = 5, .min_inliers = 200},
                           cloud.size())
                  .is_ok());
  ASSERT_TRUE(rp.run(cloud).is_ok());
  ASSERT_EQ(rp.planes().size(), 3u);
  const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(),
                                   Eigen::Vector3d::UnitY()};
  for (int i = 0; i < 3; ++i) {  // largest face first
    EXPECT_LT(plane_slope_rad(rp.planes()[i].normal, axes[i]) / kDeg, 1.0) << i;
  }
  EXPECT_NEAR(static_cast<double>(rp.planes()[0].inlier_count), 3000, 60);
  PointCloud top;
  rp.extract_inliers(cloud, 0, top);
  EXPECT_EQ(top.size(), rp.planes()[0].inlier_count);
}

TEST(RansacPlanes, AxisConstraintAcceptsOnlyLevelPlanes) {
  PointCloud cloud;  // a 30° ramp holding more points than a level pad
  testing::append(
      cloud, testing::noisy_plane({0, 0, 0}, {std::sin(30 * kDeg), 0, std::cos(30 * kDeg)}, 2.0,
                                  6000, 0.005, 5));
  testing::append(cloud, testing::noisy_plane({3, 0, 1}, {0.05, 0, 1}, 1.0, 2000, 0.005, 6));
  RansacPlanes rp;
  ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.02, .use_axis = true, .axis_eps_deg = 15},
                           cloud.size())
                  .is_ok());
  ASSERT_TRUE(rp.run(cloud).is_ok());
  ASSERT_EQ(rp.planes().size(), 1u);
  EXPECT_LT(rp.planes()[0].slope_rad / kDeg, 15.0);
  EXPECT_NEAR(rp.planes()[0].slope_rad / kDeg, std::atan(0.05) / kDeg, 0.5);
  RansacPlanes free;
  ASSERT_TRUE(free.configure({.distance_threshold_m = 0.02}, cloud.size()).is_ok());
  ASSERT_TRUE(free.run(cloud).is_ok());
  EXPECT_NEAR(free.planes()[0].slope_rad / kDeg, 30.0, 0.5);
}

PointCloud plane_and_sphere() {
  auto cloud = testing::noisy_plane({0, 0, 1}, {0.1, 0.2, 1}, 3.0, 150000, 0.01, 9);
  testing::append(cloud, testing::noisy_sphere({0, 0, 1.5}, 0.4, 50000, 0.0, 10));
  return cloud;
}

TEST(RansacPlanes, SameSeedSameResult) {
  const PointCloud cloud = plane_and_sphere();
  const RansacPlaneConfig cfg{.distance_threshold_m = 0.02, .max_planes = 2, .seed = 77};
  RansacPlanes a, b;
  ASSERT_TRUE(a.configure(cfg, cloud.size()).is_ok());
  ASSERT_TRUE(b.configure(cfg, cloud.size()).is_ok());
  ASSERT_TRUE(a.run(cloud).is_ok());
  ASSERT_TRUE(b.run(cloud).is_ok());
  ASSERT_TRUE(b.run(cloud).is_ok());  // a rerun reproduces too
  ASSERT_EQ(a.planes().size(), 2u);
  ASSERT_EQ(a.planes().size(), b.planes().size());
  for (std::size_t i = 0; i < a.planes().size(); ++i) {
    EXPECT_EQ(a.planes()[i].inlier_count, b.planes()[i].inlier_count);
    EXPECT_EQ(a.planes()[i].normal, b.planes()[i].normal);
  }
  EXPECT_EQ(a.assignment(), b.assignment());
}

TEST(RansacPlanes, ParallelEqualsSerial) {
#ifndef ALIGHT_HAVE_TBB
  GTEST_SKIP() << "built without oneTBB: there is no parallel path to compare";
#endif
  const PointCloud cloud = plane_and_sphere();
  RansacPlaneConfig cfg{.distance_threshold_m = 0.02, .max_planes = 2, .seed = 77};
  RansacPlanes a, b;
  ASSERT_TRUE(a.configure(cfg, cloud.size()).is_ok());
  cfg.use_parallel = true;
  ASSERT_TRUE(b.configure(cfg, cloud.size()).is_ok());
  ASSERT_TRUE(a.run(cloud).is_ok());
  ASSERT_TRUE(b.run(cloud).is_ok());
  ASSERT_TRUE(a.run(cloud).is_ok());  // rerun reproduces too
  ASSERT_EQ(a.planes().size(), b.planes().size());
  for (std::size_t i = 0; i < a.planes().size(); ++i) {
    EXPECT_EQ(a.planes()[i].inlier_count, b.planes()[i].inlier_count);
    EXPECT_EQ(a.planes()[i].normal, b.planes()[i].normal);
  }
  EXPECT_EQ(a.assignment(), b.assignment());
}

TEST(RansacPlanes, DegenerateInputsGiveNoPlanes) {
  RansacPlanes rp;
  EXPECT_FALSE(rp.configure({.distance_threshold_m = 0}, 8).is_ok());
  EXPECT_FALSE(rp.configure({.probability = 1.0}, 8).is_ok());
  ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.01}, 64).is_ok());
  PointCloud empty;
  ASSERT_TRUE(rp.run(empty).is_ok());
  EXPECT_TRUE(rp.planes().empty());
  PointCloud nans;
  for (int i = 0; i < 10; ++i) nans.push_back(NAN, NAN, NAN);
  ASSERT_TRUE(rp.run(nans).is_ok());
  EXPECT_TRUE(rp.planes().empty());
  PointCloud two;
  two.push_back(0, 0, 0);
  two.push_back(1, 0, 0);
  ASSERT_TRUE(rp.run(two).is_ok());
  EXPECT_TRUE(rp.planes().empty());
  PointCloud line;
  for (int i = 0; i < 50; ++i) line.push_back(0.1f * i, 0.2f * i, 0.3f * i);
  ASSERT_TRUE(rp.run(line).is_ok());
  EXPECT_TRUE(rp.planes().empty());
  PointCloud same;
  for (int i = 0; i < 50; ++i) same.push_back(1, 1, 1);
  ASSERT_TRUE(rp.run(same).is_ok());
  EXPECT_TRUE(rp.planes().empty());
}

TEST(RansacPlanes, HugeCoordinatesStayPrecise) {
  // Float coordinates ~1e4 m from the origin, a 1 cm threshold: arithmetic must be centred.
  auto cloud = testing::noisy_plane({0, 0, 0}, {0.1, 0, 1}, 4.0, 5000, 0.002, 4);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    cloud.x[i] += 8000.0f;
    cloud.y[i] -= 12000.0f;
    cloud.z[i] += 300.0f;
  }
  RansacPlanes rp;
  ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.01}, cloud.size()).is_ok());
  ASSERT_TRUE(rp.run(cloud).is_ok());
  ASSERT_EQ(rp.planes().size(), 1u);
  EXPECT_GT(rp.planes()[0].inlier_count, 4900u);
  EXPECT_NEAR(rp.planes()[0].slope_rad, std::atan(0.1), 0.5 * kDeg);
  const Plane& p = rp.planes()[0];
  EXPECT_NEAR(p.normal.dot(Eigen::Vector3d(8000, -12000, 300)) + p.d, 0.0, 0.01);
}

TEST(RansacPlanes, PclGoldenSacPlaneTest) {
  const std::string path = testing::shared_pcl_file("sac_plane_test.pcd");
  ALIGHT_REQUIRE_SHARED_FILE(path);
  PointCloud in;
  ASSERT_TRUE(read_pcd(path, in).is_ok());
  RansacPlanes rp;
  ASSERT_TRUE(rp.configure({.distance_threshold_m = 0.03}, in.size()).is_ok());
  ASSERT_TRUE(rp.run(in).is_ok());
  ASSERT_EQ(rp.planes().size(), 1u);
  const Plane& p = rp.planes()[0];
  EXPECT_GT(p.inlier_count, 2000u);
  Eigen::Vector3d c = p.normal / p.d;
  EXPECT_NEAR(c.x(), -0.8964, 0.1);
  EXPECT_NEAR(c.y(), -0.5868, 0.1);
  EXPECT_NEAR(c.z(), -1.208, 0.1);
}

}  // namespace
}  // namespace alight::kernels
