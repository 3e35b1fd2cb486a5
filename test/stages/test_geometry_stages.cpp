// The planes stage's decision on analytic clouds: the paper's 15° slope limit against
// gravity and its 0.05 m plane distance, seen as the grid's safe and unsafe evidence.
#include <gtest/gtest.h>

#include <cmath>

#include "alight/stages/geometry_stages.hpp"

namespace alight::stages {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A 2 m × 2 m square of points tilted by tilt_deg about the y axis, with a deterministic
// ±noise_m ripple along the normal, expressed in S = B = W (identity poses).
Cloud tilted_square(double tilt_deg, double noise_m) {
  Cloud c;
  const int side = 60;
  c.points.resize(static_cast<std::size_t>(side) * side);
  const double s = std::sin(tilt_deg * kDeg), co = std::cos(tilt_deg * kDeg);
  for (int j = 0; j < side; ++j)
    for (int i = 0; i < side; ++i) {
      const double u = -1.0 + 2.0 * i / (side - 1), v = -1.0 + 2.0 * j / (side - 1);
      const double n = noise_m * std::sin(12.9898 * i + 78.233 * j);
      const std::size_t k = static_cast<std::size_t>(j) * side + i;
      c.points.x[k] = static_cast<float>(u * co - n * s);
      c.points.y[k] = static_cast<float>(v);
      c.points.z[k] = static_cast<float>(u * s + n * co);
    }
  c.points.width = static_cast<std::uint32_t>(c.points.size());
  c.points.height = 1;
  return c;
}

Evidence sized_evidence() {
  Evidence e;
  e.xy_safe.resize(2 * kMaxCloudPoints);
  e.z_safe.resize(kMaxCloudPoints);
  e.xy_unsafe.resize(2 * kMaxCloudPoints);
  return e;
}

Evidence classify(const Cloud& safe, const Cloud& unsafe) {
  PlanesStage st;
  EXPECT_TRUE(st.configure(PlanesStage::Config{}).is_ok());
  Evidence e = sized_evidence();
  const Status s = st.classify(safe, unsafe, &e);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return e;
}

TEST(PlanesStage, FourteenDegreesIsSafeSixteenIsNot) {
  const Cloud none;
  const Evidence at14 = classify(tilted_square(14.0, 0.01), none);
  EXPECT_EQ(at14.planes_accepted, 1);
  EXPECT_EQ(at14.n_safe, 3600);
  EXPECT_EQ(at14.n_unsafe, 0);
  const Evidence at16 = classify(tilted_square(16.0, 0.01), none);
  EXPECT_EQ(at16.planes_accepted, 0);
  EXPECT_EQ(at16.n_safe, 0);
  EXPECT_EQ(at16.n_unsafe, 3600);
}

// A level square with a square block of points lifted 0.12 m (a box top, or a platform).
Cloud with_lifted_block(double half_side_m, int* lifted) {
  Cloud c = tilted_square(0.0, 0.005);
  *lifted = 0;
  for (std::size_t k = 0; k < c.points.size(); ++k)
    if (std::abs(c.points.x[k]) < half_side_m && std::abs(c.points.y[k]) < half_side_m) {
      c.points.z[k] += 0.12f;
      ++*lifted;
    }
  return c;
}

TEST(PlanesStage, ALevelTopSmallerThanThePatchIsUnsafe) {
  // 0.3 m box top: not within 0.05 m of the floor, and though level, too small to land on.
  int lifted = 0;
  const Evidence e = classify(with_lifted_block(0.15, &lifted), Cloud{});
  ASSERT_GT(lifted, 0);
  EXPECT_EQ(e.n_unsafe, lifted);
  EXPECT_EQ(e.n_safe, 3600 - lifted);
  for (int i = 0; i < e.n_safe; ++i) EXPECT_LT(std::abs(e.z_safe[i]), 0.05f);
  EXPECT_EQ(e.planes_accepted, 1);
  EXPECT_EQ(e.planes_rejected, 1);
}

TEST(PlanesStage, ALevelPlatformLargerThanThePatchIsSafe) {
  int lifted = 0;
  const Evidence e = classify(with_lifted_block(0.4, &lifted), Cloud{});
  ASSERT_GT(lifted, 0);
  EXPECT_EQ(e.planes_accepted, 2);
  EXPECT_EQ(e.n_safe, 3600);
  int high = 0;
  for (int i = 0; i < e.n_safe; ++i) high += e.z_safe[i] > 0.06f ? 1 : 0;
  EXPECT_EQ(high, lifted);
}

TEST(PlanesStage, UnsafeClassPointsAreUnsafeEvidenceInTheWorldFrame) {
  Cloud unsafe = tilted_square(0.0, 0.0);
  unsafe.points.resize(3);
  unsafe.pose.T_W_B = Transform::Identity();
  unsafe.pose.T_W_B.translation() = Eigen::Vector3d(10.0, -5.0, 2.0);
  const Evidence e = classify(tilted_square(0.0, 0.005), unsafe);
  EXPECT_EQ(e.n_unsafe, 3);
  EXPECT_NEAR(e.xy_unsafe[2 * 0], 10.0 + unsafe.points.x[0], 1e-4);
  EXPECT_NEAR(e.xy_unsafe[2 * 0 + 1], -5.0 + unsafe.points.y[0], 1e-4);
}

TEST(PlanesStage, EvidenceBelowCapacityIsAnError) {
  PlanesStage st;
  ASSERT_TRUE(st.configure(PlanesStage::Config{}).is_ok());
  Evidence small;
  EXPECT_FALSE(st.classify(tilted_square(0.0, 0.0), Cloud{}, &small).is_ok());
}

}  // namespace
}  // namespace alight::stages
