#include "alight/vision/disparity_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

namespace alight::vision {
namespace {

// 1 / Φ⁻¹(3/4): MAD × this = σ for Gaussian data.
constexpr double kMadToSigma = 1.4826;

// A deterministic uniform draw in [−0.5, 0.5) for entry i (splitmix64's finaliser).
float dither(std::uint64_t i) {
  i += 0x9e3779b97f4a7c15ull;
  i = (i ^ (i >> 30)) * 0xbf58476d1ce4e5b9ull;
  i = (i ^ (i >> 27)) * 0x94d049bb133111ebull;
  i ^= i >> 31;
  return static_cast<float>(static_cast<double>(i >> 11) * 0x1.0p-53 - 0.5);
}

// Median of v (reorders v); 0 when empty. Upper median for even sizes: the figures are over
// many thousands of pixels, where the difference does not show.
double median(std::vector<float>& v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

Status DisparityErrors::add(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
                            double min_valid_px) {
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
  constexpr float kNoMatch = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < estimate.rows; ++v) {
    const float* t = truth.ptr<float>(v);
    const std::uint8_t* m = occlusion.empty() ? nullptr : occlusion.ptr<std::uint8_t>(v);
    for (int u = 0; u < estimate.cols; ++u) {
      if (!(t[u] > 0) || (m && m[u] == 0)) continue;
      const double d = fixed ? estimate.ptr<std::int16_t>(v)[u] / 16.0 : estimate.ptr<float>(v)[u];
      truth_.push_back(t[u]);
      error_.push_back(d > min_valid_px && std::isfinite(d) ? static_cast<float>(d - t[u])
                                                            : kNoMatch);
      quantum_.push_back(fixed ? 1.0f / 16.0f : 0.0f);
    }
  }
  return Status::ok();
}

void DisparityErrors::add(const DisparityErrors& other) {
  truth_.insert(truth_.end(), other.truth_.begin(), other.truth_.end());
  error_.insert(error_.end(), other.error_.begin(), other.error_.end());
  quantum_.insert(quantum_.end(), other.quantum_.begin(), other.quantum_.end());
}

DisparityScore DisparityErrors::score(double bad_threshold_px, double truth_min_px,
                                      double truth_max_px) const {
  DisparityScore s;
  std::vector<float> abs_error, inlier;
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < truth_.size(); ++i) {
    if (!(truth_[i] >= truth_min_px && truth_[i] < truth_max_px)) continue;
    ++s.evaluated;
    const float e = error_[i];
    if (std::isnan(e)) continue;
    ++s.matched;
    // A fixed-point estimate is known to its step only: spread it over the step, so that the
    // medians do not snap to the lattice where the truth is nearly constant (a flat floor seen
    // from above gives every pixel the same fractional disparity). The counts use e itself.
    const float spread = e + quantum_[i] * dither(i);
    abs_error.push_back(std::abs(spread));
    if (std::abs(e) > bad_threshold_px) {
      ++s.bad;
      continue;
    }
    inlier.push_back(spread);
    sum += e;  // the standard deviation needs no dither
    sum2 += double(e) * e;
  }
  if (!inlier.empty()) {
    const double n = static_cast<double>(inlier.size()), mean = sum / n;
    s.std_px = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  }
  s.median_abs_error_px = median(abs_error);
  s.median_error_px = median(inlier);
  for (float& e : inlier) e = static_cast<float>(std::abs(e - s.median_error_px));
  s.sigma_px = kMadToSigma * median(inlier);
  return s;
}

Status score_disparity(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& occlusion,
                       double bad_threshold_px, DisparityScore& score, double min_valid_px) {
  score = {};
  DisparityErrors errors;
  ALIGHT_RETURN_IF_ERROR(errors.add(estimate, truth, occlusion, min_valid_px));
  score = errors.score(bad_threshold_px);
  return Status::ok();
}

Status truth_disparity_from_depth(const cv::Mat& depth_m, const PinholeCamera& left,
                                  const kernels::RectifiedStereo& r, cv::Mat& truth_px) {
  if (depth_m.type() != CV_32FC1 || depth_m.cols != left.width || depth_m.rows != left.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "truth_disparity_from_depth: depth must be CV_32FC1 %dx%d (got type %d, "
                        "%dx%d)",
                        left.width, left.height, depth_m.type(), depth_m.cols, depth_m.rows);
  if (r.width <= 0 || r.height <= 0 || !(r.fx > 0) || !(r.fy > 0) || !(r.baseline_m > 0))
    return Status(StatusCode::kInvalidArgument,
                  "truth_disparity_from_depth: rectified camera has no size, focal or baseline");
  // The same map StereoDisparity builds (there in CV_16SC2, 1/32 px), here in float.
  const cv::Matx33d K(left.fx, 0, left.cx, 0, left.fy, left.cy, 0, 0, 1);
  const cv::Matx33d P(r.fx, 0, r.cx, 0, r.fy, r.cy, 0, 0, 1);
  cv::Matx33d R1;  // S → rectified
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R1(i, j) = r.R_S_rect(j, i);
  const cv::Mat D(1, 5, CV_64F, const_cast<double*>(left.distortion.data()));
  cv::Mat map_u, map_v;
  cv::initUndistortRectifyMap(K, D, R1, P, cv::Size(r.width, r.height), CV_32FC1, map_u, map_v);
  truth_px.create(r.height, r.width, CV_32FC1);
  const double fb = r.fx * r.baseline_m;
  for (int v = 0; v < r.height; ++v) {
    const float* mu = map_u.ptr<float>(v);
    const float* mv = map_v.ptr<float>(v);
    float* out = truth_px.ptr<float>(v);
    for (int u = 0; u < r.width; ++u) {
      out[u] = 0.0f;
      const int su = static_cast<int>(std::lround(mu[u]));
      const int sv = static_cast<int>(std::lround(mv[u]));
      if (su < 0 || sv < 0 || su >= depth_m.cols || sv >= depth_m.rows) continue;
      const float z = depth_m.ptr<float>(sv)[su];
      if (!(z > 0) || !std::isfinite(z)) continue;
      // z is along S.z; along the rectified axis the same point is at z / (ray_S.z) with ray_S
      // the rectified pixel's ray (z_rect = 1) expressed in S.
      const Eigen::Vector3d ray =
          r.R_S_rect * Eigen::Vector3d((u - r.cx) / r.fx, (v - r.cy) / r.fy, 1.0);
      if (!(ray.z() > 0)) continue;
      out[u] = static_cast<float>(fb * ray.z() / z);
    }
  }
  return Status::ok();
}

Status visible_in_right(const cv::Mat& truth_px, cv::Mat& mask) {
  if (truth_px.type() != CV_32FC1)
    return Status(StatusCode::kInvalidArgument, "visible_in_right: truth must be CV_32FC1");
  mask.create(truth_px.size(), CV_8UC1);
  for (int v = 0; v < truth_px.rows; ++v) {
    const float* t = truth_px.ptr<float>(v);
    std::uint8_t* m = mask.ptr<std::uint8_t>(v);
    double min_right = std::numeric_limits<double>::infinity();  // min of u' − d(u'), u' > u
    for (int u = truth_px.cols - 1; u >= 0; --u) {
      m[u] = 0;
      if (!(t[u] > 0) || !std::isfinite(t[u])) continue;
      const double x_right = u - t[u];
      if (x_right >= -0.5 && x_right < min_right) m[u] = 255;
      min_right = std::min(min_right, x_right);
    }
  }
  return Status::ok();
}

}  // namespace alight::vision
