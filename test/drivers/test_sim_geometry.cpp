// The renderer against the camera model: projections land on the expected pixels and depth
// is exact on analytic planes.
#include <gtest/gtest.h>

#include <cmath>

#include "alight/drivers/simulator.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

using testing::flat_scenario;

Transform body_at(double x, double y, double z, double yaw_rad = 0.0) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

TEST(SimGeometry, DepthIsExactOnAFlatFloorLookingDown) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(flat_scenario(), &sim).is_ok());
  Frame f;
  sim->render_at(body_at(5.0, 3.0, 2.0), 0, 0, f);
  const Transform T_W_S = body_at(5.0, 3.0, 2.0) * sim->calibration().T_B_S;
  const double expected = T_W_S.translation().z();  // camera z axis points straight down
  ASSERT_NEAR(expected, 1.95, 1e-12);
  for (int v = 0; v < f.depth.rows; ++v)
    for (int u = 0; u < f.depth.cols; ++u)
      ASSERT_NEAR(f.depth.at<float>(v, u), expected, 1e-4) << "pixel " << u << "," << v;
  for (int v = 0; v < f.labels.rows; ++v)
    for (int u = 0; u < f.labels.cols; ++u)
      ASSERT_EQ(f.labels.at<std::uint8_t>(v, u), static_cast<int>(SemanticClass::kSafeLanding));
}

TEST(SimGeometry, DepthIsExactOnATiltedRampPlane) {
  Scenario s = flat_scenario();
  Ramp r;
  r.center = {5.0, 3.0};
  r.size = {6.0, 4.0};
  r.angle_deg = 10.0;
  s.ramps.push_back(r);
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  Frame f;
  const Transform T_W_B = body_at(5.0, 3.0, 2.5, 0.3);
  sim->render_at(T_W_B, 0, 0, f);
  const Transform T_W_S = T_W_B * sim->calibration().T_B_S;
  const PinholeCamera& cam = sim->calibration().left;
  // The ramp plane: z = tan(10 deg) * (x - 2), for x in [2, 8].
  const double k = std::tan(10.0 * 3.14159265358979323846 / 180.0);
  int checked = 0;
  for (int v = 0; v < cam.height; v += 3)
    for (int u = 0; u < cam.width; u += 3) {
      const Eigen::Vector3d d_S((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Eigen::Vector3d o = T_W_S.translation(), d = T_W_S.linear() * d_S;
      // o.z + t d.z = k (o.x + t d.x - 2)  ->  t = (k (o.x - 2) - o.z) / (d.z - k d.x)
      const double t = (k * (o.x() - 2.0) - o.z()) / (d.z() - k * d.x());
      const Eigen::Vector3d p = o + t * d;
      if (p.x() < 2.3 || p.x() > 7.7 || std::abs(p.y() - 3.0) > 1.7) continue;
      ASSERT_NEAR(f.depth.at<float>(v, u), t, 2e-4) << "pixel " << u << "," << v;
      ++checked;
    }
  EXPECT_GT(checked, 200);
}

// A bright marker post at a known position appears where the camera model says, in the left,
// right (shifted by the disparity) and RGB images, for both mounts.
class SimProjection : public ::testing::TestWithParam<double> {};

TEST_P(SimProjection, MarkerLandsOnTheExpectedPixels) {
  Scenario s = flat_scenario(160, 120);
  s.rig.pitch_deg = GetParam();
  Obstacle post;
  post.type = ObstacleType::kBox;
  post.center = {5.0, 3.0};
  post.size = {0.12, 0.12, 0.6};
  post.cls = SemanticClass::kLight;  // rendered near-white
  s.obstacles.push_back(post);
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  const RigCalibration& c = sim->calibration();
  // Place the body so that the post's top centre is in view: above it looking down, or
  // behind it for the 45 degree mount.
  const double back = GetParam() < 60.0 ? 1.6 : 0.0;
  const Transform T_W_B = body_at(5.0 - back, 3.0 + 0.07, 2.2);
  Frame f;
  sim->render_at(T_W_B, 0, 0, f);
  const Eigen::Vector3d top_W(5.0, 3.0, 0.6);
  const Transform T_S_W = (T_W_B * c.T_B_S).inverse();
  const Eigen::Vector3d p_S = T_S_W * top_W;
  double u = 0, v = 0;
  ASSERT_TRUE(c.left.project(p_S, u, v));
  ASSERT_TRUE(c.left.contains(u, v));
  const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
  EXPECT_NEAR(f.depth.at<float>(vi, ui), p_S.z(), 0.01);
  EXPECT_GT(f.left.at<std::uint8_t>(vi, ui), 200);
  // Right camera: same row, shifted by the disparity fx * b / z.
  const double ur = u - c.left.fx * c.baseline_m / p_S.z();
  EXPECT_GT(f.right.at<std::uint8_t>(vi, static_cast<int>(std::lround(ur))), 200);
  // The floor beside the post is not bright.
  EXPECT_LT(f.left.at<std::uint8_t>(vi, std::max(0, ui - 25)), 200);
  // RGB: through T_RGB_S and K_rgb.
  const Eigen::Vector3d p_RGB = c.T_RGB_S * p_S;
  double ur_rgb = 0, vr_rgb = 0;
  ASSERT_TRUE(c.rgb.project(p_RGB, ur_rgb, vr_rgb));
  const int ug = static_cast<int>(std::lround(ur_rgb)), vg = static_cast<int>(std::lround(vr_rgb));
  EXPECT_EQ(f.labels.at<std::uint8_t>(vg, ug), static_cast<int>(SemanticClass::kLight));
  // The RGB camera is not aligned with S: the marker is not at the left image's pixel.
  EXPECT_GT(std::abs(ur_rgb - u) + std::abs(vr_rgb - v), 1.0);
}

INSTANTIATE_TEST_SUITE_P(Mounts, SimProjection, ::testing::Values(90.0, 45.0));

TEST(SimGeometry, CalibrationMatchesTheMount) {
  Scenario s = flat_scenario();
  s.rig.pitch_deg = 90.0;
  const RigCalibration down = make_calibration(s.rig);
  // Looking down: S.z is -W.z for a level body; S.x is the body's right (-y).
  EXPECT_NEAR((down.T_B_S.linear() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d(0, 0, -1)).norm(),
              0, 1e-12);
  EXPECT_NEAR((down.T_B_S.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d(0, -1, 0)).norm(),
              0, 1e-12);
  s.rig.pitch_deg = 45.0;
  const RigCalibration tilted = make_calibration(s.rig);
  const Eigen::Vector3d z = tilted.T_B_S.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(z.x(), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(z.z(), -std::sqrt(0.5), 1e-12);
  EXPECT_GT((down.T_RGB_S.matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-3);
}

TEST(SimTrajectory, PosesAt100HzAndNoisyOdometry) {
  Scenario s = flat_scenario();
  s.path.speed_mps = 2.0;
  s.odometry.position_noise_m = 0.02;
  s.odometry.drift_m_per_sqrt_s = 0.05;
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  const auto& truth = sim->true_poses();
  ASSERT_EQ(truth.size(), 301u);  // 6 m at 2 m/s = 3 s at 100 Hz, both ends
  EXPECT_EQ(truth[1].stamp_ns - truth[0].stamp_ns, 10'000'000);
  EXPECT_NEAR(truth.back().T_W_B.translation().x(), 8.0, 1e-9);
  EXPECT_EQ(sim->num_frames(), 61u);  // 20 Hz
  double max_err = 0;
  for (std::size_t i = 0; i < truth.size(); ++i)
    max_err = std::max(
        max_err, (truth[i].T_W_B.translation() - sim->odometry()[i].T_W_B.translation()).norm());
  EXPECT_GT(max_err, 0.005);
  EXPECT_LT(max_err, 1.0);
  Frame f;
  ASSERT_TRUE(sim->render(10, f).is_ok());
  EXPECT_EQ(f.stamp_ns, sim->frame_stamp_ns(10));
  EXPECT_TRUE(f.pose.T_W_B.isApprox(sim->odometry_pose(10).T_W_B));
  EXPECT_EQ(sim->render(61, f).code(), StatusCode::kOutOfRange);
}

TEST(SimGeometry, RenderReusesTheFrameBuffers) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(flat_scenario(), &sim).is_ok());
  Frame f;
  ASSERT_TRUE(sim->render(0, f).is_ok());
  const void* left = f.left.data;
  const void* rgb = f.rgb.data;
  const void* depth = f.depth.data;
  ASSERT_TRUE(sim->render(1, f).is_ok());
  EXPECT_EQ(left, f.left.data);
  EXPECT_EQ(rgb, f.rgb.data);
  EXPECT_EQ(depth, f.depth.data);
}

}  // namespace
}  // namespace alight::drivers
