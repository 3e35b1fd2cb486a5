// Segmentation accuracy: a confusion matrix over SemanticClass values (255 = unknown truth,
// ignored). IoU_c = TP / (TP + FP + FN); accuracy_c = TP / (TP + FN) (per-class recall, as in
// mmsegmentation's "Acc"); means run over the classes present in the truth.
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::vision {

class SegmentationScore {
 public:
  static constexpr int kClasses = kNumSemanticClasses;

  // predicted, truth: CV_8UC1 of equal size. Predicted values outside 0..10 count as wrong.
  Status add(const cv::Mat& predicted, const cv::Mat& truth);

  bool present(int c) const { return truth_count(c) > 0; }
  std::int64_t truth_count(int c) const;
  double iou(int c) const;
  double accuracy(int c) const;
  double mean_iou() const;
  double mean_accuracy() const;
  double pixel_accuracy() const;
  std::int64_t pixels() const { return pixels_; }

 private:
  // confusion_[truth][predicted]; column kClasses collects predictions outside the classes.
  std::array<std::array<std::int64_t, kClasses + 1>, kClasses> confusion_{};
  std::int64_t pixels_ = 0;
};

}  // namespace alight::vision
