// Disparity accuracy against ground truth, as defined in ../shared/data/README.md:
//   evaluated pixels: non-occluded (mask ≠ 0, or every pixel without a mask) with known truth
//                     (truth > 0);
//   density:          matched / evaluated, where matched means the estimate is valid (> min);
//   bad-N:            matched pixels with |estimate − truth| > N px, over matched pixels;
// and the matcher's noise, robustly (what the cloud stage's disparity_sigma_px stands for):
//   median |error|:   median of |estimate − truth| over matched pixels (gross errors included);
//   sigma_px:         1.4826 · MAD of the signed error e = estimate − truth over the matched
//                     pixels with |e| ≤ N (the inliers), MAD = median |e − median e|; 1.4826
//                     makes it the standard deviation for Gaussian noise, and leaving out the
//                     bad pixels keeps gross mismatches from inflating it. For the medians, a
//                     fixed-point (1/16 px) error is first spread uniformly over its step (a
//                     fixed, deterministic dither): where the truth is nearly constant, as on
//                     flat ground seen from above, the errors sit on a 1/16-px lattice and the
//                     MAD would snap to 0 or 1/16 px. The dither adds (1/16)²/12 px² to the
//                     variance, so sigma does not resolve much below 0.02 px there;
//   std:              the plain standard deviation of the same inliers, a cross-check (it
//                     grows with the mismatches just under the threshold; sigma does not).
// Not a hot path: DisparityErrors keeps three floats per evaluated pixel, so that medians can
// be taken over many frames and over any range of truth disparity (depth bins).
#pragma once

#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <vector>

#include "alight/kernels/stereo_cloud.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::vision {

struct DisparityScore {
  std::int64_t evaluated = 0;
  std::int64_t matched = 0;
  std::int64_t bad = 0;              // matched with |error| > the threshold
  double median_abs_error_px = 0.0;  // over matched pixels; 0 when none
  double median_error_px = 0.0;      // bias: median signed error over the inliers
  double sigma_px = 0.0;             // 1.4826 · MAD over the inliers; 0 when none
  double std_px = 0.0;               // standard deviation over the inliers; 0 when none
  double density() const { return evaluated ? double(matched) / double(evaluated) : 0.0; }
  double bad_rate() const { return matched ? double(bad) / double(matched) : 0.0; }
  std::int64_t inliers() const { return matched - bad; }
};

// Evaluated pixels of one or more frames: their truth and their signed error (NaN when the
// estimate is not valid), for scores over all of them or over a truth-disparity range.
class DisparityErrors {
 public:
  // estimate: CV_16SC1 (value/16 px) or CV_32FC1 (px); truth: CV_32FC1 px, 0 = unknown;
  // occlusion: empty or CV_8UC1, non-zero where visible in both views. An estimate ≤
  // min_valid_px (or not finite) is "no match".
  Status add(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
             double min_valid_px = 0.0);
  void add(const DisparityErrors& other);
  // Figures over the evaluated pixels whose truth is in [truth_min_px, truth_max_px).
  DisparityScore score(double bad_threshold_px, double truth_min_px = 0.0,
                       double truth_max_px = std::numeric_limits<double>::infinity()) const;
  std::size_t size() const { return truth_.size(); }

 private:
  std::vector<float> truth_, error_;
  std::vector<float> quantum_;  // the estimate's step: 1/16 px for fixed point, 0 for float
};

// One frame: DisparityErrors::add, then score.
Status score_disparity(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
                       double bad_threshold_px, DisparityScore& score, double min_valid_px = 0.0);

// Ground truth for a rectified matcher from metric depth along S.z on the raw left camera's
// pixel grid (a simulated or RGB-D dataset's depth/): truth_px(u, v) = fx'·B'/z' at each pixel
// of the rectified left image, with the depth sampled at the raw pixel that rectification maps
// there (nearest neighbour, so that depth edges are not blended) and z' the depth along the
// rectified axis. 0 where depth is 0, not finite, or the pixel falls outside the raw image.
// For an ideal rig (no distortion, R_S_rect = I, same K) this is fx·B/depth per pixel.
Status truth_disparity_from_depth(const cv::Mat& depth_m, const PinholeCamera& left,
                                  const kernels::RectifiedStereo& rectified, cv::Mat& truth_px);

// Visibility in the right view from the truth alone: 255 where the pixel's match u − d lies
// inside the right image and no pixel further right on its row lands at or left of it (which
// would be nearer and hide it, when surfaces are ordered); 0 elsewhere and where truth ≤ 0.
Status visible_in_right(const cv::Mat& truth_px, cv::Mat& mask);

}  // namespace alight::vision
