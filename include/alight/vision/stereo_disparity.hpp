// StereoDisparity: rectification + cv::StereoSGBM, or a camera's own metric depth, into one
// disparity representation for the cloud kernel.
//
// Datasheet
//   Inputs   left/right CV_8UC1 images as captured (frame S and its right partner), or a CV_32FC1
//            depth image in metres along S.z on the left camera's pixel grid (RealSense-like).
//   Outputs  stereo: CV_16SC1 fixed-point disparity of the *rectified* left image, value/16 =
//            pixels, SGBM's "no match" = (min_disparity − 1)·16 (−16 by default).
//            depth:  CV_32FC1 disparity in pixels, d = fx·B/Z, 0 where depth is 0/NaN/inf.
//            Both are read by kernels::StereoCloud with rectified() as the camera model.
//   Method   configure(): cv::stereoRectify + cv::initUndistortRectifyMap once (CV_16SC2 maps);
//            compute(): cv::remap into preallocated buffers, then StereoSGBM::compute.
//   Params   Config below; P1/P2 = 0 picks 8·cn·bs² and 32·cn·bs² (cn = 1 for grey).
//   Memory   two rectified images + four map planes at configure; OpenCV's SGBM keeps its own
//            scratch buffer (num_disparities·width·(block_size+…) bytes) that it may re-create
//            per call, the one allocation on this path that we do not control.
//   Threads  one instance per thread; OpenCV parallelises inside (cv::setNumThreads).
#pragma once

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "alight/kernels/stereo_cloud.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::vision {

class StereoDisparity {
 public:
  enum class Mode {
    kSgbm = cv::StereoSGBM::MODE_SGBM,
    kHh = cv::StereoSGBM::MODE_HH,
    kSgbm3Way = cv::StereoSGBM::MODE_SGBM_3WAY,
    kHh4 = cv::StereoSGBM::MODE_HH4
  };

  struct Config {
    int min_disparity = 0;          // pixels
    int num_disparities = 64;       // pixels, > 0 and divisible by 16
    int block_size = 5;             // pixels, odd, ≥ 1
    int p1 = 0;                     // smoothness penalty for ±1 changes; 0 = 8·bs²
    int p2 = 0;                     // penalty for larger changes; 0 = 32·bs²; must be > p1
    int uniqueness_ratio = 10;      // percent
    int speckle_window_size = 100;  // pixels; 0 disables speckle filtering
    int speckle_range = 2;          // pixels (multiplied by 16 internally)
    int disp12_max_diff = -1;       // pixels; < 0 disables the left-right check
    int pre_filter_cap = 0;         // 0 = OpenCV's default (15 in 4.6's SGBM)
    Mode mode = Mode::kSgbm3Way;
    bool rectify = true;         // false: inputs are already rectified and undistorted
    double rectify_alpha = 0.0;  // cv::stereoRectify alpha: 0 = only valid pixels, 1 = all
  };

  // Builds the rectification maps from the rig (left/right intrinsics, baseline along S.x).
  Status configure(const Config& config, const RigCalibration& rig);
  // Depth path: no stereo matching; the rectified camera is the left camera itself (R1 = I).
  // `baseline_m` only scales the disparity; rig.baseline_m is used when it is > 0, else 1 m.
  Status configure_depth(const RigCalibration& rig);

  // Rectifies and matches. disparity_q4 is (re)allocated only when its size or type differ.
  Status compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity_q4);
  // Converts metric depth (CV_32FC1, metres) into float disparity (CV_32FC1, pixels).
  Status from_depth(const cv::Mat& depth_m, cv::Mat& disparity_px) const;

  // The rectified left camera (fx, fy, cx, cy, baseline, R_S_rect = R1ᵀ) for StereoCloud.
  const kernels::RectifiedStereo& rectified() const { return rectified_; }
  const cv::Mat& Q() const { return Q_; }  // 4×4 reprojection matrix (CV_64F)
  const cv::Mat& rectified_left() const { return left_rect_; }
  const cv::Mat& rectified_right() const { return right_rect_; }
  const Config& config() const { return config_; }

  static Status validate(const Config& config);

 private:
  Config config_;
  kernels::RectifiedStereo rectified_;
  cv::Ptr<cv::StereoSGBM> sgbm_;
  cv::Mat map_left_1_, map_left_2_, map_right_1_, map_right_2_;
  cv::Mat left_rect_, right_rect_;
  cv::Mat Q_;
  int width_ = 0, height_ = 0;
  bool depth_mode_ = false;
  bool configured_ = false;
};

}  // namespace alight::vision
