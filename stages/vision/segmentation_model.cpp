#include "alight/vision/segmentation_model.hpp"

#include <algorithm>
#include <filesystem>
#include <opencv2/imgproc.hpp>

namespace alight::vision {

Status SegmentationModel::configure(const Config& config) {
  ClassTable table;
  ALIGHT_RETURN_IF_ERROR(ClassTable::load(config.class_table_path, table));
  return configure(config, table);
}

Status SegmentationModel::configure(const Config& config, const ClassTable& table) {
  configured_ = false;
  if (config.input_width <= 0 || config.input_height <= 0)
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation: input size %dx%d must be positive", config.input_width,
                        config.input_height);
  if (table.num_channels() == 0 || table.num_channels() > 255)
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation: class table '%s' has %d channels (need 1..255)",
                        table.name.c_str(), table.num_channels());
  if (!std::filesystem::is_regular_file(config.model_path))
    return Status::make(StatusCode::kNotFound, "segmentation: model file '%s' not found",
                        config.model_path.c_str());
  try {
    net_ = cv::dnn::readNetFromONNX(config.model_path);
  } catch (const cv::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "segmentation: %s: OpenCV cannot load it: %s",
                        config.model_path.c_str(), e.what());
  }
  if (net_.empty())
    return Status::make(StatusCode::kInvalidArgument, "segmentation: %s: empty network",
                        config.model_path.c_str());
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  output_names_ = net_.getUnconnectedOutLayersNames();
  if (output_names_.empty())
    return Status::make(StatusCode::kInvalidArgument, "segmentation: %s: network has no output",
                        config.model_path.c_str());
  output_names_.resize(1);
  config_ = config;
  table_ = table;
  channel_to_class_.fill(static_cast<std::uint8_t>(SemanticClass::kUnknown));
  for (int c = 0; c < table.num_channels(); ++c)
    channel_to_class_[c] = static_cast<std::uint8_t>(table.channel_classes[c]);

  // Dry run: allocates every buffer and checks the output shape against the class table.
  resized_.create(config.input_height, config.input_width, CV_8UC3);
  resized_.setTo(cv::Scalar::all(0));
  try {
    ALIGHT_RETURN_IF_ERROR(run_network(resized_));
  } catch (const cv::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation: %s: forward at %dx%d failed: %s", config.model_path.c_str(),
                        config.input_width, config.input_height, e.what());
  }
  const cv::Mat& out = outputs_[0];
  if (out.dims != 4 || out.size[0] != 1)
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation: %s: output must be (1, C, h, w), got %d dims",
                        config.model_path.c_str(), out.dims);
  if (out.size[1] != table.num_channels())
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation: %s has %d output channels but class table '%s' lists %d",
                        config.model_path.c_str(), out.size[1], table.name.c_str(),
                        table.num_channels());
  configured_ = true;
  return Status::ok();
}

Status SegmentationModel::run_network(const cv::Mat& resized_bgr) {
  const auto& m = config_.mean_bgr;
  cv::dnn::blobFromImage(resized_bgr, blob_, config_.scale, cv::Size(),
                         cv::Scalar(m[0], m[1], m[2]), config_.swap_rb, false, CV_32F);
  net_.setInput(blob_);
  net_.forward(outputs_, output_names_);
  const cv::Mat& out = outputs_[0];
  if (out.dims != 4 || out.size[1] < 1 || out.size[1] > 255)
    return Status(StatusCode::kInvalidArgument, "segmentation: output is not (1, C, h, w)");
  const int channels = out.size[1], h = out.size[2], w = out.size[3];
  net_labels_.create(h, w, CV_8UC1);
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  const float* scores = out.ptr<float>();
  // Channel-major scan: each plane is read contiguously; best holds the running maximum.
  std::uint8_t* best_channel = net_labels_.ptr<std::uint8_t>();
  if (best_score_.size() != plane) best_score_.resize(plane);  // only at configure/size change
  const auto bias_of = [&](int c) {
    return table_.safe[channel_to_class_[c]] ? static_cast<float>(config_.safe_logit_bias) : 0.f;
  };
  const float bias0 = bias_of(0);
  for (std::size_t i = 0; i < plane; ++i) best_score_[i] = scores[i] + bias0;
  std::fill(best_channel, best_channel + plane, 0);
  for (int c = 1; c < channels; ++c) {
    const float* p = scores + c * plane;
    const float bias = bias_of(c);
    for (std::size_t i = 0; i < plane; ++i)
      if (p[i] + bias > best_score_[i]) {
        best_score_[i] = p[i] + bias;
        best_channel[i] = static_cast<std::uint8_t>(c);
      }
  }
  for (std::size_t i = 0; i < plane; ++i) best_channel[i] = channel_to_class_[best_channel[i]];
  return Status::ok();
}

Status SegmentationModel::segment(const cv::Mat& bgr, cv::Mat& labels) {
  if (!configured_)
    return Status(StatusCode::kFailedPrecondition, "segmentation: segment() before configure()");
  if (bgr.empty() || bgr.type() != CV_8UC3)
    return Status(StatusCode::kInvalidArgument, "segmentation: input must be a CV_8UC3 BGR image");
  try {
    cv::resize(bgr, resized_, resized_.size(), 0, 0, cv::INTER_LINEAR);
    ALIGHT_RETURN_IF_ERROR(run_network(resized_));
  } catch (const cv::Exception& e) {
    return Status::make(StatusCode::kInternal, "segmentation: %s", e.what());
  }
  labels.create(bgr.rows, bgr.cols, CV_8UC1);
  cv::resize(net_labels_, labels, labels.size(), 0, 0, cv::INTER_NEAREST);
  return Status::ok();
}

Status SegmentationModel::copy_ground_truth(const cv::Mat& truth, cv::Mat& labels) {
  if (truth.empty() || truth.type() != CV_8UC1)
    return Status(StatusCode::kInvalidArgument,
                  "segmentation: ground-truth mode needs the Frame's CV_8UC1 label image");
  labels.create(truth.rows, truth.cols, CV_8UC1);
  truth.copyTo(labels);
  return Status::ok();
}

}  // namespace alight::vision
