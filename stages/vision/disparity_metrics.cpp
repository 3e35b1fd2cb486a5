#include "alight/vision/disparity_metrics.hpp"

#include <cmath>

namespace alight::vision {

Status score_disparity(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
                       double bad_threshold_px, DisparityScore& score, double min_valid_px) {
  score = {};
  if (estimate.type() != CV_16SC1 && estimate.type() != CV_32FC1)
    return Status(StatusCode::kInvalidArgument,
                  "score_disparity: estimate must be CV_16SC1 or CV_32FC1");
  if (truth.type() != CV_32FC1 || truth.size() != estimate.size())
    return Status::make(StatusCode::kInvalidArgument,
                        "score_disparity: truth must be CV_32FC1 %dx%d (got type %d, %dx%d)",
                        estimate.cols, estimate.rows, truth.type(), truth.cols, truth.rows);
  if (!occlusion.empty() && (occlusion.type() != CV_8UC1 || occlusion.size() != estimate.size()))
    return Status(StatusCode::kInvalidArgument,
                  "score_disparity: occlusion mask must be CV_8UC1 of the estimate's size");
  const bool fixed = estimate.type() == CV_16SC1;
  for (int v = 0; v < estimate.rows; ++v) {
    const float* t = truth.ptr<float>(v);
    const std::uint8_t* m = occlusion.empty() ? nullptr : occlusion.ptr<std::uint8_t>(v);
    for (int u = 0; u < estimate.cols; ++u) {
      if (!(t[u] > 0) || (m && m[u] == 0)) continue;
      ++score.evaluated;
      const double d = fixed ? estimate.ptr<std::int16_t>(v)[u] / 16.0 : estimate.ptr<float>(v)[u];
      if (!(d > min_valid_px) || !std::isfinite(d)) continue;
      ++score.matched;
      if (std::abs(d - t[u]) > bad_threshold_px) ++score.bad;
    }
  }
  return Status::ok();
}

}  // namespace alight::vision
