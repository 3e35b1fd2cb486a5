// SegmentationModel: runs a BiSeNetV2-style ONNX network with OpenCV DNN and returns a label
// image of SemanticClass values at the RGB image's resolution.
//
// Datasheet
//   Input    CV_8UC3 BGR image of any size (the RGB camera's).
//   Output   CV_8UC1 SemanticClass per pixel, same size as the input. The network sees the image
//            resized (bilinear) to Config input size; argmax runs at the network's output
//            resolution (for alight's model: the input size), each output channel is mapped
//            through the ClassTable, and the label image is resized to the RGB size with
//            nearest neighbour (classes must not be blended).
//   Network  one input (1, 3, H, W) float: (pixel − mean_bgr) · scale, BGR unless swap_rb;
//            one output (1, C, h, w) of logits or scores, C = class table size.
//   Params   Config below. Ground-truth mode (no network) is copy_ground_truth().
//            safe_logit_bias b moves the operating point: a safe class wins a pixel iff its
//            score + b beats every other score (b = 0: plain argmax, what mIoU measures;
//            b > 0 trades safe precision for safe recall, b < 0 the other way). Scores are
//            compared before any softmax, so the bias costs nothing.
//   Memory   resized image, input blob, output blob and the small label image are allocated at
//            configure(), when a dry run also checks the output's channel count. OpenCV DNN
//            reuses its internal buffers across forward() calls of the same input shape.
//   Threads  one instance per thread; OpenCV parallelises inside (cv::setNumThreads).
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

#include "alight/status.hpp"
#include "alight/vision/class_table.hpp"

namespace alight::vision {

class SegmentationModel {
 public:
  struct Config {
    std::string model_path = "models/alight11_bisenetv2.onnx";
    std::string class_table_path = "graphs/classes/alight11.yaml";
    int input_width = 256;   // pixels; the ONNX file's fixed input size
    int input_height = 192;  // pixels
    std::array<double, 3> mean_bgr{103.53, 116.28, 123.675};  // subtracted per channel
    double scale = 1.0 / 57.6;                                // multiplied after the mean
    bool swap_rb = false;          // true for networks trained on RGB (e.g. mmsegmentation's)
    double safe_logit_bias = 0.0;  // added to the safe classes' scores before the argmax
  };

  Status configure(const Config& config);
  // Same, with a table already in memory (tests, tools).
  Status configure(const Config& config, const ClassTable& table);

  // Segments one BGR image. labels is (re)allocated only if its size differs from bgr's.
  Status segment(const cv::Mat& bgr, cv::Mat& labels);

  // Ground-truth mode: the Frame's own label image (CV_8UC1) copied into labels.
  static Status copy_ground_truth(const cv::Mat& truth, cv::Mat& labels);

  const ClassTable& table() const { return table_; }
  const Config& config() const { return config_; }
  // The label image at the network's output resolution, from the last segment() call.
  const cv::Mat& network_labels() const { return net_labels_; }

 private:
  Status run_network(const cv::Mat& resized_bgr);

  Config config_;
  ClassTable table_;
  cv::dnn::Net net_;
  std::vector<cv::String> output_names_;
  std::vector<cv::Mat> outputs_;
  cv::Mat resized_, blob_, net_labels_;
  std::vector<float> best_score_;  // argmax scratch, one float per output pixel
  std::array<std::uint8_t, 256> channel_to_class_{};
  bool configured_ = false;
};

}  // namespace alight::vision
