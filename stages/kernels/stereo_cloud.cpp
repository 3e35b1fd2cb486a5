#include "alight/kernels/stereo_cloud.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace alight::kernels {

Status StereoCloud::configure(const StereoCloudConfig& config, const RectifiedStereo& stereo,
                              const PinholeCamera& rgb, const Transform& T_RGB_S) {
  configured_ = false;
  if (stereo.width <= 0 || stereo.height <= 0)
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: rectified size %dx%d",
                        stereo.width, stereo.height);
  if (!(stereo.fx > 0) || !(stereo.fy > 0))
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: focal length fx=%g fy=%g",
                        stereo.fx, stereo.fy);
  if (!(stereo.baseline_m > 0))
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: baseline_m=%g must be > 0",
                        stereo.baseline_m);
  if (rgb.width <= 0 || rgb.height <= 0 || !(rgb.fx > 0) || !(rgb.fy > 0))
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: rgb camera %dx%d fx=%g fy=%g",
                        rgb.width, rgb.height, rgb.fx, rgb.fy);
  if (config.pixel_stride < 1)
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: pixel_stride=%d must be >= 1",
                        config.pixel_stride);
  if (!(config.max_range_m > 0))
    return Status::make(StatusCode::kInvalidArgument, "stereo_cloud: max_range_m=%g must be > 0",
                        config.max_range_m);
  if (config.border_px < 0 || config.border_px * 2 >= std::min(stereo.width, stereo.height))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: border_px=%d must be >= 0 and leave an image",
                        config.border_px);
  if (!(std::isfinite(config.disparity_sigma_px) && config.disparity_sigma_px > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: disparity_sigma_px=%g must be finite and > 0",
                        config.disparity_sigma_px);
  if (!(config.max_depth_sigma_m > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: max_depth_sigma_m=%g must be > 0", config.max_depth_sigma_m);
  if (!(config.min_disparity_px >= 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: min_disparity_px=%g must be >= 0", config.min_disparity_px);

  config_ = config;
  config_.safe_classes[static_cast<int>(SemanticClass::kUnknown)] = false;
  stereo_ = stereo;
  rgb_ = rgb;
  rgb_distorted_ = false;
  for (int i = 0; i < 5; ++i) {
    distortion_[i] = static_cast<float>(rgb.distortion[i]);
    rgb_distorted_ |= (rgb.distortion[i] != 0.0);
  }
  fb_ = static_cast<float>(stereo.fx * stereo.baseline_m);
  R_S_rect_ = stereo.R_S_rect.cast<float>();
  R_RGB_rect_ = (T_RGB_S.linear() * stereo.R_S_rect).cast<float>();
  t_RGB_S_ = T_RGB_S.translation().cast<float>();
  ray_x_.resize(stereo.width);
  ray_y_.resize(stereo.height);
  for (int u = 0; u < stereo.width; ++u)
    ray_x_[u] = static_cast<float>((u - stereo.cx) / stereo.fx);
  for (int v = 0; v < stereo.height; ++v)
    ray_y_[v] = static_cast<float>((v - stereo.cy) / stereo.fy);
  configured_ = true;
  return Status::ok();
}

void StereoCloud::distort(float& xn, float& yn) const {
  const auto& k = distortion_;  // k1 k2 p1 p2 k3
  const float r2 = xn * xn + yn * yn;
  const float radial = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  const float xd = xn * radial + 2 * k[2] * xn * yn + k[3] * (r2 + 2 * xn * xn);
  const float yd = yn * radial + k[2] * (r2 + 2 * yn * yn) + 2 * k[3] * xn * yn;
  xn = xd;
  yn = yd;
}

bool StereoCloud::project_to_rgb(const Eigen::Vector3d& p_S, double& u, double& v) const {
  const Eigen::Vector3f p = R_RGB_rect_ * (R_S_rect_.transpose() * p_S.cast<float>()) + t_RGB_S_;
  if (!(p.z() > 0)) return false;
  float xn = p.x() / p.z(), yn = p.y() / p.z();
  if (rgb_distorted_) distort(xn, yn);
  u = rgb_.fx * xn + rgb_.cx;
  v = rgb_.fy * yn + rgb_.cy;
  return true;
}

template <typename T>
Status StereoCloud::process_impl(const ImageView<T>& disparity, float scale,
                                 const ImageView<std::uint8_t>& labels, LabelledPoints& safe_S,
                                 LabelledPoints& unsafe_S, StereoCloudStats& stats) const {
  if (!configured_)
    return Status(StatusCode::kFailedPrecondition, "stereo_cloud: process before configure");
  if (disparity.empty() || disparity.width != stereo_.width || disparity.height != stereo_.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: disparity is %dx%d, rectified camera is %dx%d",
                        disparity.width, disparity.height, stereo_.width, stereo_.height);
  if (labels.empty() || labels.width != rgb_.width || labels.height != rgb_.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "stereo_cloud: label image is %dx%d, rgb camera is %dx%d", labels.width,
                        labels.height, rgb_.width, rgb_.height);
  safe_S.clear();
  unsafe_S.clear();
  const float min_d = static_cast<float>(config_.min_disparity_px);
  const float max_r2 = static_cast<float>(config_.max_range_m * config_.max_range_m);
  const float fx = static_cast<float>(rgb_.fx), fy = static_cast<float>(rgb_.fy);
  const float cx = static_cast<float>(rgb_.cx), cy = static_cast<float>(rgb_.cy);
  const int w_rgb = rgb_.width, h_rgb = rgb_.height;
  const auto& R = R_RGB_rect_;
  const auto& Rs = R_S_rect_;
  const auto& safe_class = config_.safe_classes;
  const int step = config_.pixel_stride;
  const int border = config_.border_px;
  // σ_z = z²·σ_d / (fx·B) ≤ max  ⟺  z² ≤ max·fx·B / σ_d: one compare per point.
  const float sigma_per_z2 = static_cast<float>(config_.disparity_sigma_px) / fb_;
  const float max_z2 =
      static_cast<float>(std::min(1e30, config_.max_depth_sigma_m / double{sigma_per_z2}));
  const float rgb_u0 = static_cast<float>(border), rgb_v0 = static_cast<float>(border);
  const float rgb_u1 = static_cast<float>(w_rgb - border);
  const float rgb_v1 = static_cast<float>(h_rgb - border);
  std::size_t n_safe = 0, n_unsafe = 0;
  StereoCloudStats s;

  // Per pixel, the ray r = ((u−cx)/fx, (v−cy)/fy, 1) of the rectified camera is scaled by
  // z = fx·B/d. Rotations preserve length, so the range test needs only z²·|r|²; the rotated
  // rays R_S_rect·r and R_RGB_rect·r are affine in r.x, so each row precomputes its offsets.
  const Eigen::Vector3f rs0 = Rs.col(0), r0 = R.col(0);
  for (int v = 0; v < disparity.height; v += step) {
    const bool row_in_border = v < border || v >= disparity.height - border;
    const T* drow = disparity.row(v);
    const float ry = ray_y_[v];
    const Eigen::Vector3f rs_row = Rs.col(1) * ry + Rs.col(2);
    const Eigen::Vector3f r_row = R.col(1) * ry + R.col(2);
    const float ry2_1 = ry * ry + 1.0f;
    for (int u = 0; u < disparity.width; u += step) {
      if (row_in_border || u < border || u >= disparity.width - border) {
        ++s.border;
        continue;
      }
      const float d = static_cast<float>(drow[u]) * scale;
      if (!(d > min_d)) {  // also false for NaN
        if (std::isnan(d))
          ++s.non_finite;
        else
          ++s.invalid_disparity;
        continue;
      }
      const float z = fb_ / d;
      if (!(z <= std::numeric_limits<float>::max())) {  // +inf disparity gives z = 0 below
        ++s.non_finite;
        continue;
      }
      if (!(z > 0)) {  // d = +inf
        ++s.non_finite;
        continue;
      }
      const float rx = ray_x_[u];
      const float zs_ray = rs0.z() * rx + rs_row.z();
      if (!(zs_ray > 0)) {
        ++s.behind_camera;
        continue;
      }
      if (z * z * (rx * rx + ry2_1) > max_r2) {
        ++s.beyond_range;
        continue;
      }
      if (z * z > max_z2) {
        ++s.too_uncertain;
        continue;
      }
      // Into the RGB camera (eq. 3): p_RGB = z · R_RGB_rect · r + t_RGB_S.
      const float xc = z * (r0.x() * rx + r_row.x()) + t_RGB_S_.x();
      const float yc = z * (r0.y() * rx + r_row.y()) + t_RGB_S_.y();
      const float zc = z * (r0.z() * rx + r_row.z()) + t_RGB_S_.z();
      std::uint8_t label = static_cast<std::uint8_t>(SemanticClass::kUnknown);
      bool in_view = false;
      if (zc > 0) {
        const float inv_zc = 1.0f / zc;
        float xn = xc * inv_zc, yn = yc * inv_zc;
        if (rgb_distorted_) distort(xn, yn);
        // Nearest pixel: pixel centres are at integer coordinates.
        const float pu = fx * xn + cx + 0.5f, pv = fy * yn + cy + 0.5f;
        if (pu >= rgb_u0 && pv >= rgb_v0 && pu < rgb_u1 && pv < rgb_v1) {
          label = labels.row(static_cast<int>(pv))[static_cast<int>(pu)];
          in_view = true;
        }
      }
      s.outside_rgb += !in_view;
      const float xs = z * (rs0.x() * rx + rs_row.x());
      const float ys = z * (rs0.y() * rx + rs_row.y());
      const float zs = z * zs_ray;
      LabelledPoints& out = safe_class[label] ? safe_S : unsafe_S;
      std::size_t& n = safe_class[label] ? n_safe : n_unsafe;
      if (n == out.capacity()) {
        ++s.overflow;
        continue;
      }
      out.x[n] = xs;
      out.y[n] = ys;
      out.z[n] = zs;
      out.label[n] = label;
      out.sigma[n] = z * z * sigma_per_z2;
      ++n;
    }
  }
  s.pixels_visited = static_cast<std::uint64_t>((disparity.width + step - 1) / step) *
                     ((disparity.height + step - 1) / step);
  safe_S.size = n_safe;
  unsafe_S.size = n_unsafe;
  s.safe = n_safe;
  s.unsafe = n_unsafe;
  stats = s;
  return Status::ok();
}

Status StereoCloud::process(const ImageView<std::int16_t>& disparity_q4,
                            const ImageView<std::uint8_t>& labels, LabelledPoints& safe_S,
                            LabelledPoints& unsafe_S, StereoCloudStats& stats) const {
  return process_impl(disparity_q4, 1.0f / 16.0f, labels, safe_S, unsafe_S, stats);
}

Status StereoCloud::process(const ImageView<float>& disparity_px,
                            const ImageView<std::uint8_t>& labels, LabelledPoints& safe_S,
                            LabelledPoints& unsafe_S, StereoCloudStats& stats) const {
  return process_impl(disparity_px, 1.0f, labels, safe_S, unsafe_S, stats);
}

}  // namespace alight::kernels
