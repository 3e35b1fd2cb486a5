// StereoDisparity: SGBM accuracy on Middlebury Cones, rectification geometry, depth path; the
// disparity score's robust noise figures and the truth built from a dataset's depth.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <vector>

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
  RigCalibration rig = rectified_rig(96, 48);
  rig.baseline_m = 0;
  EXPECT_FALSE(disparity.configure({}, rig).is_ok());
  // Images no wider than the search range and the block: OpenCV's 3-way SGBM terminates the
  // process on them (it throws from a destructor), so configure refuses them.
  const Status narrow = disparity.configure({}, rectified_rig(64, 48));
  EXPECT_EQ(narrow.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(narrow.message()).find("num_disparities=64"), std::string::npos)
      << narrow.message();
  ASSERT_TRUE(disparity.configure({}, rectified_rig(96, 48)).is_ok());
  cv::Mat d;
  EXPECT_EQ(disparity.compute(cv::Mat(48, 32, CV_8UC1), cv::Mat(48, 32, CV_8UC1), d).code(),
            StatusCode::kInvalidArgument);
}

// A 400×300 truth ramp from 2 to 60 px, an estimate of truth + N(0, noise) with a share of
// gross errors (+3 to +30 px, one-sided so that they also pull the median), unmatched pixels,
// unknown truth and an occluded strip.
struct NoisyCase {
  cv::Mat truth, estimate, occlusion;
  int gross = 0, unmatched = 0, evaluated = 0;
};

NoisyCase noisy_case(double noise_px, double gross_share, std::uint64_t seed) {
  NoisyCase c;
  const int w = 400, h = 300;
  c.truth.create(h, w, CV_32FC1);
  c.estimate.create(h, w, CV_32FC1);
  c.occlusion = cv::Mat(h, w, CV_8UC1, cv::Scalar(255));
  c.occlusion(cv::Rect(100, 0, 10, h)).setTo(0);
  cv::RNG rng(seed);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float t = v == 7 ? 0.0f : static_cast<float>(2.0 + 58.0 * u / (w - 1));
      c.truth.at<float>(v, u) = t;
      float& e = c.estimate.at<float>(v, u);
      e = static_cast<float>(t + rng.gaussian(noise_px));
      const bool counted = t > 0 && (u < 100 || u >= 110);
      c.evaluated += counted;
      const double r = rng.uniform(0.0, 1.0);
      if (r < 0.02) {
        e = -1.0f;  // SGBM's "no match" after /16
        c.unmatched += counted;
      } else if (r < 0.02 + gross_share) {
        e = static_cast<float>(t + rng.uniform(3.0, 30.0));
        c.gross += counted;
      }
    }
  return c;
}

TEST(DisparityScore, SigmaOfGaussianNoiseWithFewGrossOutliers) {
  const NoisyCase c = noisy_case(0.3, 0.03, 11);
  DisparityScore s;
  ASSERT_TRUE(score_disparity(c.estimate, c.truth, c.occlusion, 2.0, s).is_ok());
  EXPECT_EQ(s.evaluated, c.evaluated);
  EXPECT_EQ(s.matched, c.evaluated - c.unmatched);
  // Gaussian tails beyond 2 px (6.7 sigma) do not occur in 100k draws: bad = the gross ones.
  EXPECT_EQ(s.bad, c.gross);
  EXPECT_NEAR(s.sigma_px, 0.3, 0.03);
  EXPECT_NEAR(s.median_error_px, 0.0, 0.01);
  // median |N(0, 0.3)| = 0.6745 * 0.3, a little more with 3 % of gross errors in.
  EXPECT_NEAR(s.median_abs_error_px, 0.6745 * 0.3, 0.02);
  // The fixed-point form (what SGBM writes) gives the same figures to within its 1/16 px.
  cv::Mat q4;
  c.estimate.convertTo(q4, CV_16SC1, 16.0);
  DisparityScore sq;
  ASSERT_TRUE(score_disparity(q4, c.truth, c.occlusion, 2.0, sq).is_ok());
  EXPECT_EQ(sq.matched, s.matched);
  EXPECT_NEAR(sq.sigma_px, 0.3, 0.03);
}

TEST(DisparityScore, SigmaLeavesGrossErrorsOut) {
  // 20 % gross errors: a MAD over every matched pixel would say about 0.42 px.
  const NoisyCase c = noisy_case(0.3, 0.20, 12);
  DisparityErrors errors;
  ASSERT_TRUE(errors.add(c.estimate, c.truth, c.occlusion).is_ok());
  const DisparityScore s = errors.score(2.0);
  EXPECT_NEAR(s.bad_rate(), 0.20 / 0.98, 0.01);
  EXPECT_NEAR(s.sigma_px, 0.3, 0.03);
  EXPECT_NEAR(s.median_error_px, 0.0, 0.01);
  // The case tells the two apart: with no threshold the outliers inflate it beyond 10 %.
  EXPECT_GT(errors.score(1e9).sigma_px, 0.3 * 1.1);
}

TEST(DisparityScore, FixedPointSigmaDoesNotSnapToTheLattice) {
  // Constant truth 6.2 px (flat ground seen from above) and noise 0.04 px, below SGBM's 1/16-px
  // step: 54 % of the estimates round to 6.1875, so the MAD of the raw errors is 0. Spread
  // over its step, the error's sigma is that of the quantised output, about 0.04 px.
  cv::Mat truth(200, 200, CV_32FC1, cv::Scalar(6.2f)), q4(200, 200, CV_16SC1);
  cv::RNG rng(3);
  for (int v = 0; v < 200; ++v)
    for (int u = 0; u < 200; ++u)
      q4.at<std::int16_t>(v, u) =
          static_cast<std::int16_t>(std::lround((6.2 + rng.gaussian(0.04)) * 16.0));
  DisparityScore s;
  ASSERT_TRUE(score_disparity(q4, truth, cv::Mat(), 2.0, s).is_ok());
  EXPECT_GT(s.sigma_px, 0.03);
  EXPECT_LT(s.sigma_px, 0.06);
  EXPECT_NEAR(s.std_px, 0.042, 0.005);
}

TEST(DisparityScore, BinsByTruthDisparity) {
  // Noise 0.2 px below 16 px of truth, 0.6 px from 16 px on; the bins must tell them apart and
  // the accumulator must merge frames.
  cv::Mat truth(200, 200, CV_32FC1), estimate(200, 200, CV_32FC1);
  cv::RNG rng(5);
  for (int v = 0; v < 200; ++v)
    for (int u = 0; u < 200; ++u) {
      const float t = u < 100 ? 10.0f : 30.0f;
      truth.at<float>(v, u) = t;
      estimate.at<float>(v, u) = static_cast<float>(t + rng.gaussian(t < 16 ? 0.2 : 0.6));
    }
  DisparityErrors a, b;
  ASSERT_TRUE(a.add(estimate, truth, cv::Mat()).is_ok());
  ASSERT_TRUE(b.add(estimate, truth, cv::Mat()).is_ok());
  a.add(b);
  EXPECT_EQ(a.size(), 2u * 200 * 200);
  const DisparityScore near = a.score(2.0, 16, 64), far = a.score(2.0, 0, 16);
  EXPECT_EQ(near.evaluated, 2 * 200 * 100);
  EXPECT_NEAR(far.sigma_px, 0.2, 0.02);
  EXPECT_NEAR(near.sigma_px, 0.6, 0.06);
  EXPECT_EQ(a.score(2.0, 40, 64).evaluated, 0);
  EXPECT_EQ(a.score(2.0, 40, 64).sigma_px, 0.0);
}

TEST(DisparityTruth, FromDepthOfAPlaneThroughDistortedRectification) {
  // A plane z = a + b·y in S seen by a distorted left camera: depth on the raw grid comes from
  // cv::undistortPoints; in the rectified view (R_S_rect = I here) the truth is the closed
  // form fx'·B'·(1 − b·y')/a with y' = (v − cy')/fy'.
  RigCalibration rig = rectified_rig(320, 240);
  rig.left.distortion = rig.right.distortion = {-0.15, 0.02, 0, 0, 0};
  rig.baseline_m = 0.08;
  StereoDisparity disparity;
  ASSERT_TRUE(disparity.configure({}, rig).is_ok());
  const auto& r = disparity.rectified();
  ASSERT_TRUE(r.R_S_rect.isIdentity(1e-9));
  const double a = 3.0, b = 0.5;
  std::vector<cv::Point2f> raw, normalised;
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) raw.emplace_back(u, v);
  const cv::Matx33d K(rig.left.fx, 0, rig.left.cx, 0, rig.left.fy, rig.left.cy, 0, 0, 1);
  cv::undistortPoints(raw, normalised, K, rig.left.distortion);
  cv::Mat depth(240, 320, CV_32FC1);
  for (int i = 0; i < 240 * 320; ++i)
    depth.at<float>(i / 320, i % 320) = static_cast<float>(a / (1.0 - b * normalised[i].y));
  depth.at<float>(120, 160) = 0.0f;  // a hole stays a hole
  cv::Mat truth;
  ASSERT_TRUE(truth_disparity_from_depth(depth, rig.left, r, truth).is_ok());
  ASSERT_EQ(truth.size(), cv::Size(320, 240));
  int known = 0;
  double worst = 0;
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      const float t = truth.at<float>(v, u);
      if (!(t > 0)) continue;
      ++known;
      const double expected = r.fx * r.baseline_m * (1.0 - b * (v - r.cy) / r.fy) / a;
      worst = std::max(worst, std::abs(t - expected));
    }
  EXPECT_GT(known, 240 * 320 * 9 / 10);
  // Nearest-neighbour sampling moves y by up to half a raw pixel: fx·B·b·0.5/(fy·a) ≈ 0.007 px.
  EXPECT_LT(worst, 0.01);
  // Ideal rig: exactly fx·B/depth per pixel.
  RigCalibration ideal = rectified_rig(320, 240);
  ASSERT_TRUE(disparity.configure({}, ideal).is_ok());
  cv::Mat ideal_truth;
  ASSERT_TRUE(
      truth_disparity_from_depth(depth, ideal.left, disparity.rectified(), ideal_truth).is_ok());
  EXPECT_FLOAT_EQ(ideal_truth.at<float>(10, 20),
                  static_cast<float>(500 * ideal.baseline_m / depth.at<float>(10, 20)));
  EXPECT_EQ(ideal_truth.at<float>(120, 160), 0.0f);
  EXPECT_FALSE(truth_disparity_from_depth(cv::Mat(10, 10, CV_32FC1), ideal.left,
                                          disparity.rectified(), ideal_truth)
                   .is_ok());
}

TEST(DisparityTruth, VisibleInRightHidesBackgroundBehindAnEdge) {
  // One row: background at 4 px, a nearer box at 10 px on columns 20-29. The right view sees
  // the box's left edge at 20 − 10 = 10, so background pixels whose match u − 4 ≥ 10 (u =
  // 14..19) are hidden; the first 4 background pixels (u − 4 < 0) match outside the right image.
  cv::Mat truth(1, 40, CV_32FC1, cv::Scalar(4.0f));
  truth(cv::Rect(20, 0, 10, 1)).setTo(10.0f);
  truth.at<float>(0, 35) = 0.0f;
  cv::Mat mask;
  ASSERT_TRUE(visible_in_right(truth, mask).is_ok());
  for (int u = 0; u < 40; ++u) {
    const bool hidden = u < 4 || (u >= 14 && u < 20) || u == 35;
    EXPECT_EQ(mask.at<std::uint8_t>(0, u), hidden ? 0 : 255) << "u = " << u;
  }
}

}  // namespace
}  // namespace alight::vision
