#include "alight/stages/perception_stages.hpp"

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace alight::stages {

using engine::ParamTable;

namespace {
template <class T>
kernels::ImageView<T> view_of(const cv::Mat& m) {
  return {m.ptr<T>(), m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step)};
}

// Copies the points, leaving out those without a class unless keep_unknown.
void copy_points(const kernels::LabelledPoints& src, bool keep_unknown, kernels::PointCloud& dst) {
  constexpr auto kUnknown = static_cast<std::uint8_t>(SemanticClass::kUnknown);
  dst.resize(src.size);
  std::size_t n = 0;
  for (std::size_t i = 0; i < src.size; ++i) {
    if (!keep_unknown && src.label[i] == kUnknown) continue;
    dst.x[n] = src.x[i];
    dst.y[n] = src.y[i];
    dst.z[n] = src.z[i];
    if (dst.has_label) dst.label[n] = src.label[i];
    ++n;
  }
  dst.resize(n);
  dst.width = static_cast<std::uint32_t>(n);
  dst.height = 1;
}

// Appends every point of src, with its σ_z, to dst (raw: all classes, for the terrain veto).
void append_raw(const kernels::LabelledPoints& src, Cloud& dst) {
  const std::size_t n0 = dst.points.size();
  dst.points.resize(n0 + src.size);
  dst.sigma_m.resize(n0 + src.size);
  std::copy_n(src.x.begin(), src.size, dst.points.x.begin() + n0);
  std::copy_n(src.y.begin(), src.size, dst.points.y.begin() + n0);
  std::copy_n(src.z.begin(), src.size, dst.points.z.begin() + n0);
  std::copy_n(src.sigma.begin(), src.size, dst.sigma_m.begin() + n0);
}
}  // namespace

// --- segment ---------------------------------------------------------------------------

void SegmentStage::declare(ParamTable<Config>& t) {
  t.add("mode", &Config::mode,
        "model: run the network; ground_truth: the frame's labels; none: every pixel a "
        "landing candidate (no semantic evidence: geometry alone decides)",
        {"model", "ground_truth", "none"});
  t.add("model_path", &Config::model_path, "ONNX model file");
  t.add("class_table_path", &Config::class_table_path, "class table YAML");
  t.add("input_width", &Config::input_width, "px", "network input width", 16, 4096);
  t.add("input_height", &Config::input_height, "px", "network input height", 16, 4096);
  t.add("threads", &Config::threads, "threads", "OpenCV threads for inference", 1, 64);
  t.add("safe_logit_bias", &Config::safe_logit_bias, "",
        "added to the safe classes' scores before the argmax (0: plain argmax)", -100, 100);
}

Status SegmentStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}

Status SegmentStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  if (config_.mode == "model") {
    cv::setNumThreads(config_.threads);
    vision::SegmentationModel::Config mc;
    mc.model_path = config_.model_path;
    mc.class_table_path = config_.class_table_path;
    mc.input_width = config_.input_width;
    mc.input_height = config_.input_height;
    mc.safe_logit_bias = config_.safe_logit_bias;
    ALIGHT_RETURN_IF_ERROR(model_.configure(mc));
  }
  const int w = rig->rgb.width, h = rig->rgb.height;
  grey_bgr_.create(h, w, CV_8UC3);
  labels.set_slot_init([w, h](Labels& l) { l.labels.create(h, w, CV_8UC1); });
  return Status::ok();
}

Status SegmentStage::process(engine::Context&) {
  auto out = labels.acquire();
  if (!out) return Status(StatusCode::kResourceExhausted, "segment: label pool exhausted");
  const Frame& f = frame.get();
  if (config_.mode == "none") {
    out->labels.setTo(static_cast<int>(SemanticClass::kSafeLanding));
    labels.publish(std::move(out));
    return Status::ok();
  }
  // A rig without a colour camera names its left camera as the rgb one (dataset.hpp): the
  // network then sees the left image, grey in three channels, in a buffer sized in start().
  const cv::Mat* bgr = &f.rgb;
  if (f.rgb.empty() && config_.mode == "model") {
    if (f.left.size() != grey_bgr_.size())
      return Status(StatusCode::kInvalidArgument,
                    "segment: the frame has no RGB image and its left image is not the rig's "
                    "rgb camera size");
    cv::cvtColor(f.left, grey_bgr_, cv::COLOR_GRAY2BGR);
    bgr = &grey_bgr_;
  }
  Status s = config_.mode == "model"
                 ? model_.segment(*bgr, out->labels)
                 : vision::SegmentationModel::copy_ground_truth(f.labels, out->labels);
  if (!s.is_ok()) return s;
  labels.publish(std::move(out));
  return Status::ok();
}

// --- disparity -------------------------------------------------------------------------

void DisparityStage::declare(ParamTable<Config>& t) {
  t.add("mode", &Config::mode, "sgbm: stereo matching; depth: from the frame's depth image",
        {"sgbm", "depth"});
  t.add("num_disparities", &Config::num_disparities, "px", "disparity search range (x16)", 16, 512);
  t.add("block_size", &Config::block_size, "px", "matching block size (odd)", 1, 31);
  t.add("p1", &Config::p1, "", "smoothness penalty, small changes; 0 = 8*bs^2", 0, 1e6);
  t.add("p2", &Config::p2, "", "smoothness penalty, large changes; 0 = 32*bs^2", 0, 1e6);
  t.add("uniqueness_ratio", &Config::uniqueness_ratio, "%", "uniqueness margin", 0, 100);
  t.add("speckle_window_size", &Config::speckle_window_size, "px", "speckle filter window", 0, 1e5);
  t.add("speckle_range", &Config::speckle_range, "px", "speckle disparity range", 0, 64);
  t.add("disp12_max_diff", &Config::disp12_max_diff, "px", "left-right check; -1 = off", -1, 512);
  t.add("sgbm_mode", &Config::sgbm_mode, "OpenCV SGBM variant", {"sgbm", "sgbm_3way", "hh", "hh4"});
  t.add("rectify", &Config::rectify, "rectify the pair (false: already rectified)");
}

Status DisparityStage::configure(const Config& c) {
  config_ = c;
  if (c.num_disparities % 16 != 0)
    return Status::make(StatusCode::kOutOfRange, "num_disparities %d must be a multiple of 16",
                        c.num_disparities);
  if (c.block_size % 2 == 0)
    return Status::make(StatusCode::kOutOfRange, "block_size %d must be odd", c.block_size);
  return Status::ok();
}

Status DisparityStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  if (config_.mode == "depth") {
    ALIGHT_RETURN_IF_ERROR(stereo_.configure_depth(*rig));
  } else {
    vision::StereoDisparity::Config c;
    c.num_disparities = config_.num_disparities;
    c.block_size = config_.block_size;
    c.p1 = config_.p1;
    c.p2 = config_.p2;
    c.uniqueness_ratio = config_.uniqueness_ratio;
    c.speckle_window_size = config_.speckle_window_size;
    c.speckle_range = config_.speckle_range;
    c.disp12_max_diff = config_.disp12_max_diff;
    c.rectify = config_.rectify;
    using M = vision::StereoDisparity::Mode;
    c.mode = config_.sgbm_mode == "sgbm"  ? M::kSgbm
             : config_.sgbm_mode == "hh"  ? M::kHh
             : config_.sgbm_mode == "hh4" ? M::kHh4
                                          : M::kSgbm3Way;
    ALIGHT_RETURN_IF_ERROR(stereo_.configure(c, *rig));
  }
  sc.board().put<kernels::RectifiedStereo>(
      "rectified", std::make_shared<const kernels::RectifiedStereo>(stereo_.rectified()));
  const int w = rig->left.width, h = rig->left.height;
  const int type = config_.mode == "depth" ? CV_32FC1 : CV_16SC1;
  disparity.set_slot_init([w, h, type](Disparity& d) { d.disparity.create(h, w, type); });
  return Status::ok();
}

Status DisparityStage::process(engine::Context&) {
  auto out = disparity.acquire();
  if (!out) return Status(StatusCode::kResourceExhausted, "disparity: pool exhausted");
  const Frame& f = frame.get();
  Status s = config_.mode == "depth" ? stereo_.from_depth(f.depth, out->disparity)
                                     : stereo_.compute(f.left, f.right, out->disparity);
  if (!s.is_ok()) return s;
  out->pose = f.pose;
  disparity.publish(std::move(out));
  return Status::ok();
}

// --- cloud -----------------------------------------------------------------------------

void CloudStage::declare(ParamTable<Config>& t) {
  t.add("max_range_m", &Config::max_range_m, "m", "points farther than this are dropped", 0.1, 1e4);
  t.add("pixel_stride", &Config::pixel_stride, "px", "use every n-th pixel in x and y", 1, 16);
  t.add("min_disparity_px", &Config::min_disparity_px, "px", "disparities at or below are invalid",
        0, 1e3);
  t.add("border_px", &Config::border_px, "px",
        "image margin (disparity and RGB) that gives no evidence", 0, 512);
  t.add("disparity_sigma_px", &Config::disparity_sigma_px, "px",
        "the matcher's disparity noise: sigma_z = z^2 sigma_d / (f B)", 1e-3, 10);
  t.add("max_depth_sigma_m", &Config::max_depth_sigma_m, "m",
        "points with a larger depth sigma are dropped (sets the usable range)", 1e-3, 1e3);
  t.add("unknown_is_unsafe", &Config::unknown_is_unsafe,
        "points outside the RGB view count as unsafe evidence (default: no evidence)");
}

Status CloudStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}

Status CloudStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  std::shared_ptr<const kernels::RectifiedStereo> rect;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  ALIGHT_RETURN_IF_ERROR(sc.board().require("rectified", "the disparity stage", &rect));
  kernels::StereoCloudConfig kc;
  kc.max_range_m = config_.max_range_m;
  kc.pixel_stride = config_.pixel_stride;
  kc.min_disparity_px = config_.min_disparity_px;
  kc.border_px = config_.border_px;
  kc.disparity_sigma_px = config_.disparity_sigma_px;
  kc.max_depth_sigma_m = config_.max_depth_sigma_m;
  ALIGHT_RETURN_IF_ERROR(kernel_.configure(kc, *rect, rig->rgb, rig->T_RGB_S));
  const std::size_t s = static_cast<std::size_t>(config_.pixel_stride);
  capacity_ = (static_cast<std::size_t>(rect->width) / s + 1) * (rect->height / s + 1);
  safe_pts_.reserve(capacity_);
  unsafe_pts_.reserve(capacity_);
  const std::size_t cap = capacity_;
  auto init = [cap](Cloud& c) {
    c.points.has_label = true;
    c.points.reserve(cap);
  };
  safe.set_slot_init(init);
  unsafe.set_slot_init(init);
  raw.set_slot_init([cap](Cloud& c) {
    c.points.reserve(2 * cap);
    c.sigma_m.reserve(2 * cap);
  });
  return Status::ok();
}

Status CloudStage::process(engine::Context&) {
  auto s = safe.acquire();
  auto u = unsafe.acquire();
  auto r = raw.acquire();
  if (!s || !u || !r) return Status(StatusCode::kResourceExhausted, "cloud: pool exhausted");
  const Disparity& d = disparity.get();
  const cv::Mat& lab = labels.get().labels;
  stats_.reset();
  const Status st =
      d.disparity.type() == CV_16SC1
          ? kernel_.process(view_of<std::int16_t>(d.disparity), view_of<std::uint8_t>(lab),
                            safe_pts_, unsafe_pts_, stats_)
          : kernel_.process(view_of<float>(d.disparity), view_of<std::uint8_t>(lab), safe_pts_,
                            unsafe_pts_, stats_);
  if (!st.is_ok()) return st;
  totals_.invalid_disparity += stats_.invalid_disparity;
  totals_.non_finite += stats_.non_finite;
  totals_.behind_camera += stats_.behind_camera;
  totals_.beyond_range += stats_.beyond_range;
  totals_.too_uncertain += stats_.too_uncertain;
  totals_.border += stats_.border;
  totals_.outside_rgb += stats_.outside_rgb;
  totals_.safe += stats_.safe;
  totals_.unsafe += stats_.unsafe;
  copy_points(safe_pts_, true, s->points);
  copy_points(unsafe_pts_, config_.unknown_is_unsafe, u->points);
  r->points.clear();
  r->sigma_m.clear();
  append_raw(safe_pts_, *r);
  append_raw(unsafe_pts_, *r);
  s->pose = d.pose;
  u->pose = d.pose;
  r->pose = d.pose;
  safe.publish(std::move(s));
  unsafe.publish(std::move(u));
  raw.publish(std::move(r));
  return Status::ok();
}

}  // namespace alight::stages
