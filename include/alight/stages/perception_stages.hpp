// Perception stages: segmentation, disparity and the semantic point cloud.
#pragma once

#include "alight/engine/stage.hpp"
#include "alight/kernels/stereo_cloud.hpp"
#include "alight/messages.hpp"
#include "alight/vision/segmentation_model.hpp"
#include "alight/vision/stereo_disparity.hpp"

namespace alight::stages {

// segment — BiSeNetV2 (OpenCV DNN) labels of the RGB image, or the dataset's own labels.
//   inputs:  frame (Frame)
//   outputs: labels (Labels, CV_8U SemanticClass at the RGB resolution)
//   params:  mode (model | ground_truth | none, default model; none labels every pixel a
//            landing candidate, so that geometry alone can be evaluated), model_path,
//            class_table_path, input_width / input_height (px, the network's input), threads
//            (OpenCV), safe_logit_bias (0: plain argmax; > 0 favours the safe classes, see
//            segmentation_model.hpp)
//   no RGB:  a frame without an RGB image (a stereo-only rig, whose rgb camera is its left
//            camera) is labelled from its left image, grey in three channels
//   memory:  the network's blobs, allocated in start(); one label image per pooled message
//   example: {name: segment, stage: segment, params: {mode: ground_truth}}
class SegmentStage final : public engine::Stage {
 public:
  struct Config {
    std::string mode = "model";
    std::string model_path = "models/alight11_bisenetv2.onnx";
    std::string class_table_path = "graphs/classes/alight11.yaml";
    int input_width = 256;
    int input_height = 192;
    int threads = 2;
    double safe_logit_bias = 0.0;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;

  engine::Input<Frame> frame{this, "frame"};
  engine::Output<Labels> labels{this, "labels"};

 private:
  Config config_;
  vision::SegmentationModel model_;
  cv::Mat grey_bgr_;  // the left image in three channels, when a frame has no RGB
};

// disparity — rectification (computed once in start()) and StereoSGBM, or disparity from a
// depth camera's metric depth.
//   inputs:  frame (Frame)
//   outputs: disparity (Disparity: CV_16S px·16 from SGBM, or CV_32F px from depth)
//   params:  mode (sgbm | depth), num_disparities, block_size, p1, p2 (0 = auto),
//            uniqueness_ratio, speckle_window_size, speckle_range, disp12_max_diff,
//            sgbm_mode (sgbm | sgbm_3way | hh | hh4), rectify
//   publishes on the board: "rectified" (kernels::RectifiedStereo) for the cloud stage
//   example: {name: disparity, stage: disparity, params: {num_disparities: 64}}
class DisparityStage final : public engine::Stage {
 public:
  struct Config {
    std::string mode = "sgbm";
    int num_disparities = 64;
    int block_size = 5;
    int p1 = 0;
    int p2 = 0;
    int uniqueness_ratio = 10;
    int speckle_window_size = 100;
    int speckle_range = 2;
    int disp12_max_diff = -1;
    std::string sgbm_mode = "sgbm_3way";
    bool rectify = true;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;

  engine::Input<Frame> frame{this, "frame"};
  engine::Output<Disparity> disparity{this, "disparity"};

 private:
  Config config_;
  vision::StereoDisparity stereo_;
};

// cloud — disparity to points in S, each projected into the RGB image through
// K_rgb · T_RGB_S (paper eq. 3) and labelled there, each with its depth uncertainty
// σ_z = z²·σ_d / (fx·B) from the rig's calibration. Safe-class points go on to the geometric
// filters; the others are unsafe evidence. Points outside the RGB view (or within border_px
// of its edge) have no class: by default they give no semantic evidence (unknown, not
// unsafe). Every point, whatever its class, also goes out on `raw` with its σ_z for the
// terrain veto, which must not depend on the network.
//   inputs:  disparity (Disparity), labels (Labels)
//   outputs: safe (Cloud in S), unsafe (Cloud in S), raw (Cloud in S with sigma_m)
//   params:  pixel_stride (2), border_px (8), disparity_sigma_px (0.175, the matcher's noise:
//            measure yours with `alight eval disparity --dataset`; docs/landing-map.md),
//            max_depth_sigma_m (0.25: the usable range follows from the rig, see
//            stereo_cloud.hpp), max_range_m (20, a hard cap), min_disparity_px (0),
//            unknown_is_unsafe (false)
//   dropped and counted: invalid disparities, NaN/inf, behind the camera, beyond range, too
//            uncertain, image border
//   memory:  width·height/stride² points per output message, reserved in start()
class CloudStage final : public engine::Stage {
 public:
  struct Config {
    double max_range_m = 20.0;
    int pixel_stride = 2;
    int border_px = 8;
    double disparity_sigma_px = 0.175;
    double max_depth_sigma_m = 0.25;
    double min_disparity_px = 0.0;
    bool unknown_is_unsafe = false;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;

  engine::Input<Disparity> disparity{this, "disparity"};
  engine::Input<Labels> labels{this, "labels"};
  engine::Output<Cloud> safe{this, "safe"};
  engine::Output<Cloud> unsafe{this, "unsafe"};
  engine::Output<Cloud> raw{this, "raw"};

  const kernels::StereoCloudStats& totals() const { return totals_; }

 private:
  Config config_;
  kernels::StereoCloud kernel_;
  kernels::LabelledPoints safe_pts_, unsafe_pts_;
  kernels::StereoCloudStats stats_, totals_;
  std::size_t capacity_ = 0;
};

}  // namespace alight::stages
