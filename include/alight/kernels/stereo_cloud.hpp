// StereoCloud: disparity → labelled 3D points in the left stereo frame S (paper eq. 3).
//
// Datasheet
//   Inputs   a disparity image of the rectified left camera (int16 fixed point with 4 fractional
//            bits, as cv::StereoSGBM writes it, or float32 pixels), given as a raw pointer/stride
//            view; a label image of the RGB camera (uint8 SemanticClass values, 255 = unknown).
//   Outputs  safe points (class is safe in the class table) and unsafe points with their labels,
//            both in S, written into caller-owned LabelledPoints buffers; StereoCloudStats with
//            one counter per reason a pixel produced no point.
//   Method   Z = fx·B/d, X = (u−cx)·Z/fx, Y = (v−cy)·Z/fy in the rectified left camera, then
//            p_S = R_S_rect · p_rect (R_S_rect = R1ᵀ from cv::stereoRectify). Each p_S is mapped
//            by T_RGB_S, projected with K_rgb (plus the RGB camera's plumb-bob distortion when it
//            is non-zero) and labelled from the nearest label pixel. A point outside the RGB view,
//            or within border_px of its edge, is kUnknown (no class: no semantic evidence).
//   Noise    Each point carries its depth standard deviation σ_z = z²·σ_d / (fx·B), σ_d the
//            matcher's disparity noise (disparity_sigma_px). Points with σ_z above
//            max_depth_sigma_m are dropped: the usable range follows from the rig
//            (z_max = sqrt(max_depth_sigma_m·fx·B / σ_d)) rather than from a fixed distance.
//            Pixels within border_px of the disparity image's edge give no point: the matcher's
//            window and the rectification's fill make them the least trustworthy.
//   Params   StereoCloudConfig below (units in the names).
//   Memory   per-column and per-row ray tables sized at configure (width + height floats × 2);
//            process() never allocates. Points beyond a buffer's capacity are counted in
//            `overflow` and dropped.
//   Threads  configure() is not thread-safe; process() is const and may run concurrently on
//            distinct outputs.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::kernels {

// A non-owning view of a 2D image: `stride_bytes` between row starts.
template <typename T>
struct ImageView {
  const T* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride_bytes = 0;

  const T* row(int y) const {
    return reinterpret_cast<const T*>(reinterpret_cast<const std::uint8_t*>(data) +
                                      static_cast<std::ptrdiff_t>(y) * stride_bytes);
  }
  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
};

// Intrinsics of the rectified left camera plus the rotation back into S.
struct RectifiedStereo {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
  double baseline_m = 0;                  // distance between the rectified optical centres
  Eigen::Matrix3d R_S_rect = Eigen::Matrix3d::Identity();  // = R1ᵀ; rectified left → S
};

// Structure-of-arrays point buffer with a fixed capacity (reserve() once, outside the hot path).
struct LabelledPoints {
  std::vector<float> x, y, z;       // metres, in S
  std::vector<std::uint8_t> label;  // SemanticClass values
  std::vector<float> sigma;         // depth standard deviation σ_z, metres
  std::size_t size = 0;

  void reserve(std::size_t capacity) {
    sigma.resize(capacity);
    x.resize(capacity);
    y.resize(capacity);
    z.resize(capacity);
    label.resize(capacity);
    size = 0;
  }
  std::size_t capacity() const { return x.size(); }
  void clear() { size = 0; }
  Eigen::Vector3f point(std::size_t i) const { return {x[i], y[i], z[i]}; }
};

struct StereoCloudStats {
  std::uint64_t pixels_visited = 0;
  std::uint64_t invalid_disparity = 0;  // d ≤ min_disparity_px (SGBM's "no match" is −1)
  std::uint64_t non_finite = 0;         // NaN or ±inf disparity or coordinates
  std::uint64_t behind_camera = 0;      // z ≤ 0 in S (only possible after the rotation)
  std::uint64_t beyond_range = 0;       // ‖p_S‖ > max_range_m
  std::uint64_t too_uncertain = 0;      // σ_z > max_depth_sigma_m
  std::uint64_t border = 0;             // within border_px of the disparity image's edge
  std::uint64_t outside_rgb = 0;        // not dropped: labelled kUnknown (unsafe)
  std::uint64_t overflow = 0;           // dropped because an output buffer was full
  std::uint64_t safe = 0, unsafe = 0;   // points written

  void reset() { *this = StereoCloudStats{}; }
};

struct StereoCloudConfig {
  double min_disparity_px = 0.0;      // disparities at or below this are invalid
  double max_range_m = 20.0;          // points farther from the S origin are dropped
  int pixel_stride = 1;               // visit every n-th pixel in x and y (≥ 1)
  int border_px = 0;                  // image margin without evidence (disparity and RGB)
  double disparity_sigma_px = 0.175;  // σ_d of the matcher
  double max_depth_sigma_m = 1e9;     // points with a larger σ_z are dropped
  // Classes that count as safe, indexed by SemanticClass value (0..254); 255 is never safe.
  std::array<bool, 256> safe_classes = default_safe_classes();

  static std::array<bool, 256> default_safe_classes() {
    std::array<bool, 256> s{};
    s[static_cast<int>(SemanticClass::kSafeLanding)] = true;
    return s;
  }
};

class StereoCloud {
 public:
  // Checks the configuration and builds the ray tables. rgb: the camera the labels belong to.
  Status configure(const StereoCloudConfig& config, const RectifiedStereo& stereo,
                   const PinholeCamera& rgb, const Transform& T_RGB_S);

  // int16 fixed-point disparity (value / 16 = pixels), as cv::StereoSGBM outputs (CV_16S).
  Status process(const ImageView<std::int16_t>& disparity_q4, const ImageView<std::uint8_t>& labels,
                 LabelledPoints& safe_S, LabelledPoints& unsafe_S, StereoCloudStats& stats) const;
  // float32 disparity in pixels (CV_32F), e.g. from StereoDisparity's depth path.
  Status process(const ImageView<float>& disparity_px, const ImageView<std::uint8_t>& labels,
                 LabelledPoints& safe_S, LabelledPoints& unsafe_S, StereoCloudStats& stats) const;

  // Projects one point in S into the RGB image (exposed for tests). False if behind the camera.
  bool project_to_rgb(const Eigen::Vector3d& p_S, double& u, double& v) const;

  const StereoCloudConfig& config() const { return config_; }

 private:
  template <typename T>
  Status process_impl(const ImageView<T>& disparity, float scale,
                      const ImageView<std::uint8_t>& labels, LabelledPoints& safe_S,
                      LabelledPoints& unsafe_S, StereoCloudStats& stats) const;

  StereoCloudConfig config_;
  RectifiedStereo stereo_;
  PinholeCamera rgb_;
  void distort(float& xn, float& yn) const;  // plumb-bob, normalised coordinates

  bool rgb_distorted_ = false;
  std::array<float, 5> distortion_{};
  bool configured_ = false;
  float fb_ = 0;  // fx · baseline, pixel·metres
  Eigen::Matrix3f R_S_rect_ = Eigen::Matrix3f::Identity();
  Eigen::Matrix3f R_RGB_rect_ = Eigen::Matrix3f::Identity();  // R_RGB_S · R_S_rect
  Eigen::Vector3f t_RGB_S_ = Eigen::Vector3f::Zero();
  std::vector<float> ray_x_;  // (u − cx) / fx per column
  std::vector<float> ray_y_;  // (v − cy) / fy per row
};

}  // namespace alight::kernels
