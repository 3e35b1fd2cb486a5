// StereoDisparity: SGBM accuracy on Middlebury Cones, rectification geometry, depth path.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "alight/vision/disparity_metrics.hpp"
#include "alight/vision/stereo_disparity.hpp"

namespace alight::vision {
namespace {

const std::filesystem::path kCones =
    std::filesystem::path(ALIGHT_SHARED_DATA_DIR) / "middlebury-cones";

RigCalibration rectified_rig(int width, int height) {
  RigCalibration rig;
  rig.left.width = rig.right.width = width;
  rig.left.height = rig.right.height = height;
  rig.left.cx = rig.right.cx = (width - 1) / 2.0;
  rig.left.cy = rig.right.cy = (height - 1) / 2.0;
  return rig;
}

TEST(StereoDisparity, ConesSgbm3WayDensityAndBad2) {
  if (!std::filesystem::exists(kCones / "left.tif"))
    GTEST_SKIP() << "shared data missing: " << kCones;
  const cv::Mat left = cv::imread((kCones / "left.tif").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread((kCones / "right.tif").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat truth = cv::imread((kCones / "disp_left.tif").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat occlusion = cv::imread((kCones / "occlusion.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(left.empty() || right.empty() || truth.empty() || occlusion.empty());
  StereoDisparity::Config config;  // defaults are the README's reference settings
  config.rectify = false;          // Cones is already rectified
  StereoDisparity disparity;
  ASSERT_TRUE(disparity.configure(config, rectified_rig(left.cols, left.rows)).is_ok());
  cv::Mat d;
  ASSERT_TRUE(disparity.compute(left, right, d).is_ok());
  ASSERT_EQ(d.type(), CV_16SC1);
  DisparityScore score;
  ASSERT_TRUE(score_disparity(d, truth, occlusion, 2.0, score).is_ok());
  EXPECT_GT(score.evaluated, 100000);
  EXPECT_GE(score.density(), 0.88);
  EXPECT_LE(score.bad_rate(), 0.030);
}

TEST(StereoDisparity, RectificationKeepsIdealRigAndRecoversShift) {
  // An ideal, distortion-free rig: rectification is the identity and a texture shifted by 8 px
  // between the views must come back as disparity 8.
  RigCalibration rig = rectified_rig(320, 240);
  rig.baseline_m = 0.1;
  StereoDisparity disparity;
  ASSERT_TRUE(disparity.configure({}, rig).is_ok());
  const auto& r = disparity.rectified();
  EXPECT_NEAR(r.fx, 500.0, 1e-6);
  EXPECT_NEAR(r.baseline_m, 0.1, 1e-9);
  EXPECT_TRUE(r.R_S_rect.isIdentity(1e-9));
  cv::Mat texture(240, 400, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  const cv::Mat left = texture(cv::Rect(40, 0, 320, 240)).clone();
  const cv::Mat right = texture(cv::Rect(48, 0, 320, 240)).clone();
  cv::Mat d;
  ASSERT_TRUE(disparity.compute(left, right, d).is_ok());
  int good = 0, valid = 0;
  for (int v = 20; v < 220; ++v)
    for (int u = 80; u < 300; ++u) {
      const int q = d.at<std::int16_t>(v, u);
      if (q <= 0) continue;
      ++valid;
      good += std::abs(q / 16.0 - 8.0) <= 0.5;
    }
  EXPECT_GT(valid, 200 * 220 * 9 / 10);
  EXPECT_GT(good, valid * 95 / 100);
}

TEST(StereoDisparity, RotatedRightCameraIntrinsicsAndDistortionProduceValidRectification) {
  RigCalibration rig = rectified_rig(320, 240);
  rig.left.distortion = {-0.1, 0.01, 0, 0, 0};
  rig.right.cx = 165;
  StereoDisparity disparity;
  ASSERT_TRUE(disparity.configure({}, rig).is_ok());
  const auto& r = disparity.rectified();
  EXPECT_GT(r.fx, 0);
  EXPECT_NEAR(r.baseline_m, rig.baseline_m, 1e-6);
  EXPECT_NEAR(r.R_S_rect.determinant(), 1.0, 1e-9);
  EXPECT_EQ(disparity.Q().rows, 4);
}

TEST(StereoDisparity, DepthPathGivesDisparityAndInvalidatesHoles) {
  RigCalibration rig = rectified_rig(4, 2);
  rig.baseline_m = 0.05;
  StereoDisparity disparity;
  ASSERT_TRUE(disparity.configure_depth(rig).is_ok());
  cv::Mat depth = (cv::Mat_<float>(2, 4) << 1.0f, 2.5f, 0.0f, -1.0f, NAN, INFINITY, 10.0f, 0.5f);
  cv::Mat d;
  ASSERT_TRUE(disparity.from_depth(depth, d).is_ok());
  ASSERT_EQ(d.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(d.at<float>(0, 0), 500 * 0.05f / 1.0f);
  EXPECT_FLOAT_EQ(d.at<float>(0, 1), 500 * 0.05f / 2.5f);
  EXPECT_EQ(d.at<float>(0, 2), 0.0f);
  EXPECT_EQ(d.at<float>(0, 3), 0.0f);
  EXPECT_EQ(d.at<float>(1, 0), 0.0f);
  EXPECT_EQ(d.at<float>(1, 1), 0.0f);
  EXPECT_FLOAT_EQ(d.at<float>(1, 3), 500 * 0.05f / 0.5f);
  // The stereo entry point refuses in depth mode.
  EXPECT_EQ(disparity.compute(cv::Mat(), cv::Mat(), d).code(), StatusCode::kFailedPrecondition);
}

TEST(StereoDisparity, RejectsBadConfiguration) {
  StereoDisparity disparity;
  StereoDisparity::Config c;
  c.num_disparities = 60;
  EXPECT_EQ(disparity.configure(c, rectified_rig(64, 48)).code(), StatusCode::kInvalidArgument);
  c = {};
  c.block_size = 4;
  EXPECT_FALSE(disparity.configure(c, rectified_rig(64, 48)).is_ok());
  c = {};
  c.p1 = 100;
  c.p2 = 50;
  EXPECT_FALSE(disparity.configure(c, rectified_rig(64, 48)).is_ok());
  RigCalibration rig = rectified_rig(64, 48);
  rig.baseline_m = 0;
  EXPECT_FALSE(disparity.configure({}, rig).is_ok());
  ASSERT_TRUE(disparity.configure({}, rectified_rig(64, 48)).is_ok());
  cv::Mat d;
  EXPECT_EQ(disparity.compute(cv::Mat(48, 32, CV_8UC1), cv::Mat(48, 32, CV_8UC1), d).code(),
            StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace alight::vision
