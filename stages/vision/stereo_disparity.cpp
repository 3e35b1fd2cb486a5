#include "alight/vision/stereo_disparity.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace alight::vision {
namespace {

cv::Matx33d camera_matrix(const PinholeCamera& c) {
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

Status check_camera(const char* name, const PinholeCamera& c) {
  if (c.width <= 0 || c.height <= 0 || !(c.fx > 0) || !(c.fy > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: rig.%s: size %dx%d, fx=%g, fy=%g must be positive", name,
                        c.width, c.height, c.fx, c.fy);
  return Status::ok();
}

}  // namespace

Status StereoDisparity::validate(const Config& c) {
  if (c.num_disparities <= 0 || c.num_disparities % 16 != 0)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: num_disparities=%d must be a positive multiple of 16",
                        c.num_disparities);
  if (c.block_size < 1 || c.block_size % 2 == 0 || c.block_size > 21)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: block_size=%d must be odd and in [1, 21]", c.block_size);
  if (c.p1 < 0 || c.p2 < 0 || (c.p2 > 0 && c.p2 <= c.p1))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: p1=%d, p2=%d: need 0 <= p1 < p2 (0 = auto)", c.p1, c.p2);
  if (c.uniqueness_ratio < 0 || c.speckle_window_size < 0 || c.speckle_range < 0 ||
      c.pre_filter_cap < 0)
    return Status(StatusCode::kInvalidArgument,
                  "stereo_disparity: uniqueness_ratio, speckle_window_size, speckle_range and "
                  "pre_filter_cap must be >= 0");
  if (!(c.rectify_alpha >= -1.0 && c.rectify_alpha <= 1.0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: rectify_alpha=%g must be in [-1, 1]", c.rectify_alpha);
  return Status::ok();
}

Status StereoDisparity::configure(const Config& config, const RigCalibration& rig) {
  configured_ = false;
  depth_mode_ = false;
  ALIGHT_RETURN_IF_ERROR(validate(config));
  ALIGHT_RETURN_IF_ERROR(check_camera("left", rig.left));
  ALIGHT_RETURN_IF_ERROR(check_camera("right", rig.right));
  if (rig.left.width != rig.right.width || rig.left.height != rig.right.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: left is %dx%d but right is %dx%d", rig.left.width,
                        rig.left.height, rig.right.width, rig.right.height);
  if (!(rig.baseline_m > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: rig.baseline_m=%g must be > 0", rig.baseline_m);
  // SGBM searches num_disparities columns to the left of each block: narrower images have no
  // pixel it can match (OpenCV throws on them from inside compute()).
  if (rig.left.width <= config.num_disparities + config.block_size ||
      rig.left.height < config.block_size)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: the images are %dx%d, too small for num_disparities=%d "
                        "and block_size=%d (the width must exceed their sum)",
                        rig.left.width, rig.left.height, config.num_disparities, config.block_size);
  config_ = config;
  width_ = rig.left.width;
  height_ = rig.left.height;
  const cv::Size size(width_, height_);

  if (config.rectify) {
    const cv::Matx33d K1 = camera_matrix(rig.left), K2 = camera_matrix(rig.right);
    const cv::Mat D1(1, 5, CV_64F, const_cast<double*>(rig.left.distortion.data()));
    const cv::Mat D2(1, 5, CV_64F, const_cast<double*>(rig.right.distortion.data()));
    // The right camera sits at +baseline along S.x, so x_right = x_S − (B, 0, 0).
    const cv::Matx33d R = cv::Matx33d::eye();
    const cv::Vec3d T(-rig.baseline_m, 0, 0);
    cv::Mat R1, R2, P1, P2;
    cv::stereoRectify(K1, D1, K2, D2, size, R, T, R1, R2, P1, P2, Q_, cv::CALIB_ZERO_DISPARITY,
                      config.rectify_alpha, size);
    cv::initUndistortRectifyMap(K1, D1, R1, P1, size, CV_16SC2, map_left_1_, map_left_2_);
    cv::initUndistortRectifyMap(K2, D2, R2, P2, size, CV_16SC2, map_right_1_, map_right_2_);
    rectified_.fx = P1.at<double>(0, 0);
    rectified_.fy = P1.at<double>(1, 1);
    rectified_.cx = P1.at<double>(0, 2);
    rectified_.cy = P1.at<double>(1, 2);
    rectified_.baseline_m = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
    Eigen::Matrix3d R1e;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R1e(r, c) = R1.at<double>(r, c);
    rectified_.R_S_rect = R1e.transpose();
    left_rect_.create(size, CV_8UC1);
    right_rect_.create(size, CV_8UC1);
  } else {
    rectified_.fx = rig.left.fx;
    rectified_.fy = rig.left.fy;
    rectified_.cx = rig.left.cx;
    rectified_.cy = rig.left.cy;
    rectified_.baseline_m = rig.baseline_m;
    rectified_.R_S_rect.setIdentity();
    Q_ = (cv::Mat_<double>(4, 4) << 1, 0, 0, -rig.left.cx, 0, 1, 0, -rig.left.cy, 0, 0, 0,
          rig.left.fx, 0, 0, 1.0 / rig.baseline_m, 0);
  }
  rectified_.width = width_;
  rectified_.height = height_;

  const int bs2 = config.block_size * config.block_size;
  const int p1 = config.p1 > 0 ? config.p1 : 8 * bs2;
  const int p2 = config.p2 > 0 ? config.p2 : 32 * bs2;
  if (p2 <= p1)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: effective p1=%d, p2=%d: need p1 < p2", p1, p2);
  sgbm_ = cv::StereoSGBM::create(config.min_disparity, config.num_disparities, config.block_size,
                                 p1, p2, config.disp12_max_diff, config.pre_filter_cap,
                                 config.uniqueness_ratio, config.speckle_window_size,
                                 config.speckle_range, static_cast<int>(config.mode));
  configured_ = true;
  return Status::ok();
}

Status StereoDisparity::configure_depth(const RigCalibration& rig) {
  configured_ = false;
  ALIGHT_RETURN_IF_ERROR(check_camera("left", rig.left));
  depth_mode_ = true;
  width_ = rig.left.width;
  height_ = rig.left.height;
  rectified_.width = width_;
  rectified_.height = height_;
  rectified_.fx = rig.left.fx;
  rectified_.fy = rig.left.fy;
  rectified_.cx = rig.left.cx;
  rectified_.cy = rig.left.cy;
  rectified_.baseline_m = rig.baseline_m > 0 ? rig.baseline_m : 1.0;
  rectified_.R_S_rect.setIdentity();
  sgbm_.reset();
  configured_ = true;
  return Status::ok();
}

Status StereoDisparity::compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity_q4) {
  if (!configured_ || depth_mode_)
    return Status(StatusCode::kFailedPrecondition,
                  "stereo_disparity: compute() needs configure() (not configure_depth())");
  if (left.type() != CV_8UC1 || right.type() != CV_8UC1)
    return Status(StatusCode::kInvalidArgument, "stereo_disparity: left/right must be CV_8UC1");
  if (left.cols != width_ || left.rows != height_ || right.size() != left.size())
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: images are %dx%d and %dx%d, calibration is %dx%d",
                        left.cols, left.rows, right.cols, right.rows, width_, height_);
  disparity_q4.create(height_, width_, CV_16SC1);
  if (config_.rectify) {
    cv::remap(left, left_rect_, map_left_1_, map_left_2_, cv::INTER_LINEAR);
    cv::remap(right, right_rect_, map_right_1_, map_right_2_, cv::INTER_LINEAR);
    sgbm_->compute(left_rect_, right_rect_, disparity_q4);
  } else {
    sgbm_->compute(left, right, disparity_q4);
  }
  return Status::ok();
}

Status StereoDisparity::from_depth(const cv::Mat& depth_m, cv::Mat& disparity_px) const {
  if (!configured_ || !depth_mode_)
    return Status(StatusCode::kFailedPrecondition,
                  "stereo_disparity: from_depth() needs configure_depth()");
  if (depth_m.type() != CV_32FC1 || depth_m.cols != width_ || depth_m.rows != height_)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_disparity: depth must be CV_32FC1 %dx%d (got type %d, %dx%d)",
                        width_, height_, depth_m.type(), depth_m.cols, depth_m.rows);
  disparity_px.create(height_, width_, CV_32FC1);
  const float fb = static_cast<float>(rectified_.fx * rectified_.baseline_m);
  for (int v = 0; v < height_; ++v) {
    const float* z = depth_m.ptr<float>(v);
    float* d = disparity_px.ptr<float>(v);
    for (int u = 0; u < width_; ++u) {
      // Zero, negative, NaN and inf depth all mean "no measurement": disparity 0 (invalid).
      d[u] = (z[u] > 0 && std::isfinite(z[u])) ? fb / z[u] : 0.0f;
    }
  }
  return Status::ok();
}

}  // namespace alight::vision
