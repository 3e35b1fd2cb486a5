// Disparity accuracy against ground truth, as defined in ../shared/data/README.md:
//   evaluated pixels: non-occluded (mask ≠ 0, or every pixel without a mask) with known truth
//                     (truth > 0);
//   density:          matched / evaluated, where matched means the estimate is valid (> min);
//   bad-2.0:          matched pixels with |estimate − truth| > 2 px, over matched pixels.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

#include "alight/status.hpp"

namespace alight::vision {

struct DisparityScore {
  std::int64_t evaluated = 0;
  std::int64_t matched = 0;
  std::int64_t bad = 0;
  double density() const { return evaluated ? double(matched) / double(evaluated) : 0.0; }
  double bad_rate() const { return matched ? double(bad) / double(matched) : 0.0; }
};

// estimate: CV_16SC1 (value/16 px) or CV_32FC1 (px); truth: CV_32FC1 px, 0 = unknown;
// occlusion: empty or CV_8UC1, non-zero where visible in both views.
Status score_disparity(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
                       double bad_threshold_px, DisparityScore& score, double min_valid_px = 0.0);

}  // namespace alight::vision
