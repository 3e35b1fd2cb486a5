#include "alight/vision/segmentation_metrics.hpp"

namespace alight::vision {

Status SegmentationScore::add(const cv::Mat& predicted, const cv::Mat& truth) {
  if (predicted.type() != CV_8UC1 || truth.type() != CV_8UC1 || predicted.size() != truth.size())
    return Status::make(StatusCode::kInvalidArgument,
                        "segmentation score: need two CV_8UC1 images of one size (%dx%d, %dx%d)",
                        predicted.cols, predicted.rows, truth.cols, truth.rows);
  for (int v = 0; v < truth.rows; ++v) {
    const std::uint8_t* p = predicted.ptr<std::uint8_t>(v);
    const std::uint8_t* t = truth.ptr<std::uint8_t>(v);
    for (int u = 0; u < truth.cols; ++u) {
      if (t[u] >= kClasses) continue;  // unknown truth
      ++confusion_[t[u]][p[u] < kClasses ? p[u] : kClasses];
      ++pixels_;
    }
  }
  return Status::ok();
}

std::int64_t SegmentationScore::truth_count(int c) const {
  std::int64_t n = 0;
  for (auto v : confusion_[c]) n += v;
  return n;
}

double SegmentationScore::iou(int c) const {
  std::int64_t predicted = 0;
  for (int t = 0; t < kClasses; ++t) predicted += confusion_[t][c];
  const std::int64_t tp = confusion_[c][c];
  const std::int64_t uni = truth_count(c) + predicted - tp;
  return uni > 0 ? double(tp) / double(uni) : 0.0;
}

double SegmentationScore::accuracy(int c) const {
  const std::int64_t n = truth_count(c);
  return n > 0 ? double(confusion_[c][c]) / double(n) : 0.0;
}

double SegmentationScore::mean_iou() const {
  double sum = 0;
  int n = 0;
  for (int c = 0; c < kClasses; ++c)
    if (present(c)) {
      sum += iou(c);
      ++n;
    }
  return n ? sum / n : 0.0;
}

double SegmentationScore::mean_accuracy() const {
  double sum = 0;
  int n = 0;
  for (int c = 0; c < kClasses; ++c)
    if (present(c)) {
      sum += accuracy(c);
      ++n;
    }
  return n ? sum / n : 0.0;
}

double SegmentationScore::pixel_accuracy() const {
  std::int64_t tp = 0;
  for (int c = 0; c < kClasses; ++c) tp += confusion_[c][c];
  return pixels_ ? double(tp) / double(pixels_) : 0.0;
}

}  // namespace alight::vision
