// StereoCloud: disparity → points in S, projection into a non-aligned RGB camera, labelling.
#include "alight/kernels/stereo_cloud.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace alight::kernels {
namespace {

constexpr std::uint8_t kSafe = static_cast<std::uint8_t>(SemanticClass::kSafeLanding);
constexpr std::uint8_t kTrees = static_cast<std::uint8_t>(SemanticClass::kTrees);
constexpr std::uint8_t kUnknown = static_cast<std::uint8_t>(SemanticClass::kUnknown);

RectifiedStereo make_stereo() {
  RectifiedStereo s;
  s.width = 640;
  s.height = 480;
  s.fx = s.fy = 400;
  s.cx = 320;
  s.cy = 240;
  s.baseline_m = 0.1;
  return s;
}

PinholeCamera make_rgb() {
  PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 500;
  c.cx = 320;
  c.cy = 240;
  return c;
}

// 90° about z, then a translation: x_RGB = −y_S + 0.1, y_RGB = x_S − 0.2, z_RGB = z_S + 0.5.
Transform make_T_RGB_S() {
  Transform T = Transform::Identity();
  T.linear() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  T.translation() << 0.1, -0.2, 0.5;
  return T;
}

template <typename T>
struct Image {
  int width, height;
  std::vector<T> pixels;
  Image(int w, int h, T fill) : width(w), height(h), pixels(std::size_t(w) * h, fill) {}
  T& at(int u, int v) { return pixels[std::size_t(v) * width + u]; }
  ImageView<T> view() const {
    return {pixels.data(), width, height, static_cast<std::ptrdiff_t>(width * sizeof(T))};
  }
};

struct Buffers {
  LabelledPoints safe, unsafe;
  StereoCloudStats stats;
  explicit Buffers(std::size_t cap = 640 * 480) {
    safe.reserve(cap);
    unsafe.reserve(cap);
  }
};

TEST(StereoCloud, ProjectsThroughNonIdentityExtrinsicsToHandComputedPixel) {
  StereoCloud cloud;
  ASSERT_TRUE(cloud.configure({}, make_stereo(), make_rgb(), make_T_RGB_S()).is_ok());
  // Pixel (400, 300), d = 20 px: Z = 400·0.1/20 = 2, X = 80/400·2 = 0.4, Y = 60/400·2 = 0.3.
  // In RGB: (−0.3 + 0.1, 0.4 − 0.2, 2 + 0.5) = (−0.2, 0.2, 2.5) → u = 500·(−0.08) + 320 = 280,
  // v = 500·0.08 + 240 = 280.
  double u = 0, v = 0;
  ASSERT_TRUE(cloud.project_to_rgb({0.4, 0.3, 2.0}, u, v));
  EXPECT_NEAR(u, 280.0, 1e-3);
  EXPECT_NEAR(v, 280.0, 1e-3);

  Image<float> disparity(640, 480, 0.0f);
  disparity.at(400, 300) = 20.0f;
  Image<std::uint8_t> labels(640, 480, kTrees);
  labels.at(280, 280) = kSafe;
  Buffers out;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  ASSERT_EQ(out.safe.size, 1u);
  EXPECT_EQ(out.unsafe.size, 0u);
  EXPECT_NEAR(out.safe.x[0], 0.4f, 1e-5);
  EXPECT_NEAR(out.safe.y[0], 0.3f, 1e-5);
  EXPECT_NEAR(out.safe.z[0], 2.0f, 1e-5);
  EXPECT_EQ(out.safe.label[0], kSafe);
  EXPECT_EQ(out.stats.invalid_disparity, 640u * 480u - 1u);

  // Move the safe label one pixel: the point must now be unsafe with the tree label.
  labels.at(280, 280) = kTrees;
  labels.at(281, 280) = kSafe;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  EXPECT_EQ(out.safe.size, 0u);
  ASSERT_EQ(out.unsafe.size, 1u);
  EXPECT_EQ(out.unsafe.label[0], kTrees);
}

TEST(StereoCloud, FixedPointDisparityAndRectificationRotation) {
  RectifiedStereo stereo = make_stereo();
  // Rectified frame rotated 5° about y relative to S.
  const double a = 5.0 * M_PI / 180.0;
  stereo.R_S_rect = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
  StereoCloud cloud;
  ASSERT_TRUE(cloud.configure({}, stereo, make_rgb(), Transform::Identity()).is_ok());
  Image<std::int16_t> disparity(640, 480, -16);  // SGBM's "no match"
  disparity.at(320, 240) = 16 * 10;              // 10 px at the principal point: Z = 4 m
  Image<std::uint8_t> labels(640, 480, kSafe);
  Buffers out;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  ASSERT_EQ(out.safe.size, 1u);
  // p_rect = (0, 0, 4); p_S = R_S_rect · p_rect = (4 sin a, 0, 4 cos a).
  EXPECT_NEAR(out.safe.x[0], 4 * std::sin(a), 1e-5);
  EXPECT_NEAR(out.safe.y[0], 0.0, 1e-5);
  EXPECT_NEAR(out.safe.z[0], 4 * std::cos(a), 1e-5);
  EXPECT_EQ(out.stats.invalid_disparity, 640u * 480u - 1u);
}

TEST(StereoCloud, CountsEveryDropReasonAndMarksOutsideRgbUnknown) {
  StereoCloudConfig config;
  config.max_range_m = 10.0;
  StereoCloud cloud;
  ASSERT_TRUE(cloud.configure(config, make_stereo(), make_rgb(), make_T_RGB_S()).is_ok());
  Image<float> disparity(640, 480, 0.0f);
  disparity.at(10, 10) = std::numeric_limits<float>::quiet_NaN();
  disparity.at(11, 10) = std::numeric_limits<float>::infinity();
  disparity.at(12, 10) = -3.0f;    // invalid
  disparity.at(13, 10) = 1.0f;     // Z = 40 m > max range
  disparity.at(320, 240) = 40.0f;  // Z = 1 m, in view
  disparity.at(0, 0) = 40.0f;      // Z = 1 m at the image corner: outside the rotated RGB view
  Image<std::uint8_t> labels(640, 480, kSafe);
  Buffers out;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  EXPECT_EQ(out.stats.non_finite, 2u);
  EXPECT_EQ(out.stats.beyond_range, 1u);
  EXPECT_EQ(out.stats.invalid_disparity, 640u * 480u - 5u);
  EXPECT_EQ(out.stats.outside_rgb, 1u);
  EXPECT_EQ(out.safe.size, 1u);
  ASSERT_EQ(out.unsafe.size, 1u);
  EXPECT_EQ(out.unsafe.label[0], kUnknown);
  EXPECT_EQ(out.stats.pixels_visited, 640u * 480u);
}

TEST(StereoCloud, StrideAndCapacityOverflow) {
  StereoCloudConfig config;
  config.pixel_stride = 4;
  StereoCloud cloud;
  PinholeCamera rgb = make_rgb();
  rgb.fx = rgb.fy = 400;  // same view as the stereo camera: every point lands on a safe label
  ASSERT_TRUE(cloud.configure(config, make_stereo(), rgb, Transform::Identity()).is_ok());
  Image<float> disparity(640, 480, 20.0f);
  Image<std::uint8_t> labels(640, 480, kSafe);
  Buffers out(1000);
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  EXPECT_EQ(out.stats.pixels_visited, 160u * 120u);
  EXPECT_EQ(out.safe.size, 1000u);
  EXPECT_EQ(out.stats.overflow, 160u * 120u - 1000u);
}

TEST(StereoCloud, EveryPointCarriesItsDepthSigmaAndTheRangeFollowsFromIt) {
  // fx·B = 40 px·m, σ_d = 0.25 px: σ_z = z² / 160. A 0.1 m limit keeps z ≤ 4 m.
  StereoCloudConfig config;
  config.disparity_sigma_px = 0.25;
  config.max_depth_sigma_m = 0.1;
  config.border_px = 8;
  PinholeCamera rgb = make_rgb();
  rgb.fx = rgb.fy = 400;
  StereoCloud cloud;
  ASSERT_TRUE(cloud.configure(config, make_stereo(), rgb, Transform::Identity()).is_ok());
  Image<float> disparity(640, 480, 0.0f);
  disparity.at(320, 240) = 20.0f;  // z = 2 m: σ_z = 0.025 m
  disparity.at(330, 240) = 8.0f;   // z = 5 m: σ_z = 0.156 m > 0.1 m, dropped
  disparity.at(3, 240) = 20.0f;    // inside the 8 px border: no point
  Image<std::uint8_t> labels(640, 480, kSafe);
  labels.at(323, 241) = kTrees;  // nothing: the label under (320, 240) stays safe
  Buffers out;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  ASSERT_EQ(out.safe.size, 1u);
  EXPECT_NEAR(out.safe.sigma[0], 4.0 / 160.0, 1e-6);
  EXPECT_EQ(out.stats.too_uncertain, 1u);
  EXPECT_EQ(out.stats.border, 640u * 480u - 624u * 464u);
}

TEST(StereoCloud, PointsThatProjectNearTheRgbBorderHaveNoClass) {
  // The RGB camera is the stereo one shifted 6 px: stereo column u lands on RGB column u − 6.
  StereoCloudConfig config;
  config.border_px = 8;
  PinholeCamera rgb = make_rgb();
  rgb.fx = rgb.fy = 400;
  rgb.cx = 314;
  StereoCloud cloud;
  ASSERT_TRUE(cloud.configure(config, make_stereo(), rgb, Transform::Identity()).is_ok());
  Image<float> disparity(640, 480, 0.0f);
  disparity.at(12, 240) = 20.0f;  // RGB column 6: within the RGB border, no class
  disparity.at(20, 240) = 20.0f;  // RGB column 14: labelled
  Image<std::uint8_t> labels(640, 480, kSafe);
  Buffers out;
  ASSERT_TRUE(
      cloud.process(disparity.view(), labels.view(), out.safe, out.unsafe, out.stats).is_ok());
  EXPECT_EQ(out.safe.size, 1u);
  ASSERT_EQ(out.unsafe.size, 1u);
  EXPECT_EQ(out.unsafe.label[0], kUnknown);
  EXPECT_EQ(out.stats.outside_rgb, 1u);
}

TEST(StereoCloud, RejectsBadConfigurationAndMismatchedImages) {
  StereoCloud cloud;
  RectifiedStereo bad = make_stereo();
  bad.baseline_m = 0;
  EXPECT_EQ(cloud.configure({}, bad, make_rgb(), Transform::Identity()).code(),
            StatusCode::kInvalidArgument);
  StereoCloudConfig config;
  config.pixel_stride = 0;
  EXPECT_FALSE(cloud.configure(config, make_stereo(), make_rgb(), Transform::Identity()).is_ok());
  ASSERT_TRUE(cloud.configure({}, make_stereo(), make_rgb(), Transform::Identity()).is_ok());
  Image<float> small(320, 240, 1.0f);
  Image<std::uint8_t> labels(640, 480, kSafe);
  Buffers out(10);
  const Status s = cloud.process(small.view(), labels.view(), out.safe, out.unsafe, out.stats);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find("320x240"), std::string::npos);
}

}  // namespace
}  // namespace alight::kernels
