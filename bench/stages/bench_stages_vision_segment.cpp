// SegmentationModel::segment on a 640×480 BGR frame with the committed model, and
// StereoDisparity on Middlebury Cones (skipped without shared data).
//   build-vision/bench/stages/bench_stages_vision_segment --benchmark_min_time=2
// cv::setNumThreads(N) with N = the benchmark argument.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "alight/vision/segmentation_model.hpp"
#include "alight/vision/stereo_disparity.hpp"

namespace {

using namespace alight;

void BM_Segment640x480(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  vision::SegmentationModel model;
  vision::SegmentationModel::Config config;
  config.model_path = std::string(ALIGHT_SOURCE_DIR) + "/models/alight11_bisenetv2.onnx";
  config.class_table_path = std::string(ALIGHT_SOURCE_DIR) + "/graphs/classes/alight11.yaml";
  if (auto s = model.configure(config); !s.is_ok()) {
    state.SkipWithError(s.message());
    return;
  }
  cv::Mat bgr(480, 640, CV_8UC3), labels;
  cv::randu(bgr, 0, 255);
  const cv::Mat ref =
      cv::imread(std::string(ALIGHT_SOURCE_DIR) + "/test/data/segmentation/input.png");
  if (!ref.empty()) cv::resize(ref, bgr, bgr.size());
  for (auto _ : state) {
    if (!model.segment(bgr, labels).is_ok()) std::abort();
    benchmark::DoNotOptimize(labels.data);
  }
  state.SetLabel(std::to_string(config.input_width) + "x" + std::to_string(config.input_height) +
                 " input");
}
BENCHMARK(BM_Segment640x480)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DisparityCones(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  const std::filesystem::path dir =
      std::filesystem::path(ALIGHT_SHARED_DATA_DIR) / "middlebury-cones";
  const cv::Mat left = cv::imread((dir / "left.tif").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread((dir / "right.tif").string(), cv::IMREAD_GRAYSCALE);
  if (left.empty() || right.empty()) {
    state.SkipWithError("shared data missing: middlebury-cones");
    return;
  }
  RigCalibration rig;
  rig.left.width = rig.right.width = left.cols;
  rig.left.height = rig.right.height = left.rows;
  vision::StereoDisparity::Config config;
  config.rectify = state.range(1) != 0;  // remap on top of SGBM when 1
  vision::StereoDisparity disparity;
  if (!disparity.configure(config, rig).is_ok()) std::abort();
  cv::Mat d;
  for (auto _ : state) {
    if (!disparity.compute(left, right, d).is_ok()) std::abort();
    benchmark::DoNotOptimize(d.data);
  }
}
BENCHMARK(BM_DisparityCones)
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
