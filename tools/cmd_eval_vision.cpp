// `alight eval disparity` and `alight eval segmentation`: accuracy of the perception blocks.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "alight/vision/disparity_metrics.hpp"
#include "alight/vision/segmentation_metrics.hpp"
#include "alight/vision/segmentation_model.hpp"
#include "alight/vision/stereo_disparity.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using alight::vision::StereoDisparity;

int eval_disparity(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval disparity LEFT RIGHT --truth GT [--occlusion MASK] [--json]",
      "Runs rectified StereoSGBM on a rectified pair and scores it against ground truth:\n"
      "density = matched / evaluated pixels and bad-N = matched pixels with |d - truth| > N,\n"
      "over matched pixels; evaluated = non-occluded (mask != 0) pixels with truth > 0.");
  std::string left_path, right_path, truth_path, occlusion_path, mode = "sgbm_3way";
  StereoDisparity::Config config;
  config.rectify = false;
  double bad_px = 2.0;
  int threads = 2, repeats = 5;
  bool json = false;
  a.positional("LEFT", "rectified left image (8-bit grey)", &left_path);
  a.positional("RIGHT", "rectified right image (8-bit grey)", &right_path);
  a.option("--truth", "GT", "ground-truth disparity of LEFT (float TIFF, px; 0 = unknown)",
           &truth_path);
  a.option("--occlusion", "MASK", "255 = visible in both views, 0 = occluded", &occlusion_path);
  a.option("--mode", "M", "sgbm | sgbm_3way | hh | hh4", &mode);
  a.option("--num-disparities", "N", "disparity search range, multiple of 16",
           &config.num_disparities);
  a.option("--block-size", "N", "odd matching block size", &config.block_size);
  a.option("--p1", "N", "SGBM P1 (0 = 8*bs^2)", &config.p1);
  a.option("--p2", "N", "SGBM P2 (0 = 32*bs^2)", &config.p2);
  a.option("--uniqueness", "PCT", "uniqueness ratio", &config.uniqueness_ratio);
  a.option("--speckle-window", "N", "speckle window size (0 = off)", &config.speckle_window_size);
  a.option("--speckle-range", "N", "speckle range", &config.speckle_range);
  a.option("--bad-px", "PX", "error threshold for the bad rate", &bad_px);
  a.option("--threads", "N", "cv::setNumThreads", &threads);
  a.option("--repeats", "N", "timed repetitions (median reported)", &repeats);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (truth_path.empty()) {
    std::fprintf(stderr, "eval disparity: --truth is required\n");
    return 2;
  }
  if (mode == "sgbm")
    config.mode = StereoDisparity::Mode::kSgbm;
  else if (mode == "sgbm_3way")
    config.mode = StereoDisparity::Mode::kSgbm3Way;
  else if (mode == "hh")
    config.mode = StereoDisparity::Mode::kHh;
  else if (mode == "hh4")
    config.mode = StereoDisparity::Mode::kHh4;
  else {
    std::fprintf(stderr, "eval disparity: --mode '%s' is not sgbm, sgbm_3way, hh or hh4\n",
                 mode.c_str());
    return 2;
  }
  cv::setNumThreads(threads);
  const cv::Mat left = cv::imread(left_path, cv::IMREAD_GRAYSCALE);
  const cv::Mat right = cv::imread(right_path, cv::IMREAD_GRAYSCALE);
  cv::Mat truth = cv::imread(truth_path, cv::IMREAD_UNCHANGED);
  cv::Mat occlusion;
  if (!occlusion_path.empty()) occlusion = cv::imread(occlusion_path, cv::IMREAD_GRAYSCALE);
  for (const auto& [m, p] : {std::pair{&left, &left_path},
                             {&right, &right_path},
                             {const_cast<const cv::Mat*>(&truth), &truth_path}})
    if (m->empty()) {
      std::fprintf(stderr, "eval disparity: %s: cannot read image\n", p->c_str());
      return 1;
    }
  if (!occlusion_path.empty() && occlusion.empty()) {
    std::fprintf(stderr, "eval disparity: %s: cannot read image\n", occlusion_path.c_str());
    return 1;
  }
  if (truth.type() != CV_32FC1) truth.convertTo(truth, CV_32FC1);

  alight::RigCalibration rig;
  rig.left.width = rig.right.width = left.cols;
  rig.left.height = rig.right.height = left.rows;
  StereoDisparity disparity;
  if (auto s = disparity.configure(config, rig); !s.is_ok()) {
    std::fprintf(stderr, "eval disparity: %s\n", s.message());
    return 1;
  }
  cv::Mat d;
  std::vector<double> times_ms;
  for (int i = 0; i < std::max(1, repeats) + 1; ++i) {  // first run warms up
    const auto t0 = std::chrono::steady_clock::now();
    if (auto s = disparity.compute(left, right, d); !s.is_ok()) {
      std::fprintf(stderr, "eval disparity: %s\n", s.message());
      return 1;
    }
    const auto t1 = std::chrono::steady_clock::now();
    if (i > 0) times_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(times_ms.begin(), times_ms.end());
  const double median_ms = times_ms[times_ms.size() / 2];
  alight::vision::DisparityScore score;
  if (auto s = alight::vision::score_disparity(d, truth, occlusion, bad_px, score); !s.is_ok()) {
    std::fprintf(stderr, "eval disparity: %s\n", s.message());
    return 1;
  }
  if (json) {
    std::printf(
        "{\"mode\": \"%s\", \"evaluated_px\": %lld, \"matched_px\": %lld, \"density\": %.4f, "
        "\"bad_threshold_px\": %.2f, \"bad_rate\": %.4f, \"time_ms_median\": %.2f, "
        "\"threads\": %d}\n",
        mode.c_str(), static_cast<long long>(score.evaluated),
        static_cast<long long>(score.matched), score.density(), bad_px, score.bad_rate(), median_ms,
        threads);
  } else {
    std::printf("mode            %s\n", mode.c_str());
    std::printf("evaluated px    %lld (non-occluded, known truth)\n",
                static_cast<long long>(score.evaluated));
    std::printf("density         %.1f %%\n", 100.0 * score.density());
    std::printf("bad-%.1f         %.2f %% of matched pixels\n", bad_px, 100.0 * score.bad_rate());
    std::printf("time            %.1f ms (median of %zu, %d threads)\n", median_ms, times_ms.size(),
                threads);
  }
  return 0;
}

// Reads DIR/rgb/data.csv ("t_ns,filename" lines, '#' comments) into (rgb, labels) paths. The
// images are in DIR/rgb/data/ and DIR/labels/data/ (EuRoC, as `alight sim` writes them) or,
// in older datasets, directly in DIR/rgb/ and DIR/labels/, as tools/segmentation/dataset.py
// also accepts.
bool list_dataset(const std::string& dir, std::vector<std::pair<std::string, std::string>>& out) {
  std::ifstream csv(dir + "/rgb/data.csv");
  if (!csv) {
    std::fprintf(stderr, "eval segmentation: %s/rgb/data.csv: cannot open\n", dir.c_str());
    return false;
  }
  const std::string sub = std::filesystem::is_directory(dir + "/rgb/data") ? "data/" : "";
  std::string line;
  int lineno = 0;
  while (std::getline(csv, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    if (comma == std::string::npos) {
      std::fprintf(stderr, "eval segmentation: %s/rgb/data.csv:%d: expected 't_ns,filename'\n",
                   dir.c_str(), lineno);
      return false;
    }
    std::string name = line.substr(comma + 1);
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    out.emplace_back(dir + "/rgb/" + sub + name, dir + "/labels/" + sub + name);
  }
  return true;
}

int eval_segmentation(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval segmentation --model M --dataset DIR [--json]",
      "Segments every RGB frame of a dataset (rgb/data.csv, rgb/, labels/) and prints IoU and\n"
      "accuracy (recall) per class against the ground-truth labels (255 = ignored), with their\n"
      "means over the classes present.");
  alight::vision::SegmentationModel::Config config;
  const std::string root = ALIGHT_SOURCE_DIR;
  config.model_path = root + "/models/alight11_bisenetv2.onnx";
  config.class_table_path = root + "/graphs/classes/alight11.yaml";
  std::vector<std::string> datasets;
  std::string input =
      std::to_string(config.input_width) + "x" + std::to_string(config.input_height);
  int threads = 2, max_frames = 0;
  bool json = false, swap_rb = false;
  a.option("--model", "M", "ONNX model", &config.model_path);
  a.option("--classes", "YAML", "class table of the model's output channels",
           &config.class_table_path);
  a.option("--dataset", "DIR", "dataset directory (repeatable)", &datasets);
  a.option("--input", "WxH", "network input size", &input);
  a.option("--max-frames", "N", "stop after N frames per dataset (0 = all)", &max_frames);
  a.option("--threads", "N", "cv::setNumThreads", &threads);
  a.flag("--swap-rb", "feed RGB instead of BGR (mmsegmentation models)", &swap_rb);
  a.option("--safe-logit-bias", "B",
           "added to the safe classes' scores before the argmax (the segment stage's "
           "safe_logit_bias; 0 = plain argmax)",
           &config.safe_logit_bias);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (datasets.empty()) {
    std::fprintf(stderr, "eval segmentation: --dataset is required\n");
    return 2;
  }
  if (std::sscanf(input.c_str(), "%dx%d", &config.input_width, &config.input_height) != 2) {
    std::fprintf(stderr, "eval segmentation: --input '%s' is not WxH\n", input.c_str());
    return 2;
  }
  config.swap_rb = swap_rb;
  cv::setNumThreads(threads);
  alight::vision::SegmentationModel model;
  if (auto s = model.configure(config); !s.is_ok()) {
    std::fprintf(stderr, "eval segmentation: %s\n", s.message());
    return 1;
  }
  alight::vision::SegmentationScore score;
  cv::Mat labels;
  int frames = 0;
  double total_ms = 0;
  for (const auto& dir : datasets) {
    std::vector<std::pair<std::string, std::string>> list;
    if (!list_dataset(dir, list)) return 1;
    if (max_frames > 0 && static_cast<int>(list.size()) > max_frames) list.resize(max_frames);
    for (const auto& [rgb_path, label_path] : list) {
      const cv::Mat rgb = cv::imread(rgb_path, cv::IMREAD_COLOR);
      const cv::Mat truth = cv::imread(label_path, cv::IMREAD_UNCHANGED);
      if (rgb.empty() || truth.empty() || truth.type() != CV_8UC1) {
        std::fprintf(stderr, "eval segmentation: %s / %s: unreadable or labels not 8-bit grey\n",
                     rgb_path.c_str(), label_path.c_str());
        return 1;
      }
      const auto t0 = std::chrono::steady_clock::now();
      if (auto s = model.segment(rgb, labels); !s.is_ok()) {
        std::fprintf(stderr, "eval segmentation: %s: %s\n", rgb_path.c_str(), s.message());
        return 1;
      }
      total_ms +=
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (labels.size() != truth.size()) {
        std::fprintf(stderr, "eval segmentation: %s: labels %dx%d but rgb %dx%d\n",
                     label_path.c_str(), truth.cols, truth.rows, rgb.cols, rgb.rows);
        return 1;
      }
      if (auto s = score.add(labels, truth); !s.is_ok()) {
        std::fprintf(stderr, "eval segmentation: %s\n", s.message());
        return 1;
      }
      ++frames;
    }
  }
  const double ms = frames ? total_ms / frames : 0.0;
  if (json) {
    std::printf(
        "{\"frames\": %d, \"pixels\": %lld, \"miou\": %.4f, \"macc\": %.4f, "
        "\"pixel_accuracy\": %.4f, \"ms_per_frame\": %.2f, \"classes\": {",
        frames, static_cast<long long>(score.pixels()), score.mean_iou(), score.mean_accuracy(),
        score.pixel_accuracy(), ms);
    bool first = true;
    for (int c = 0; c < alight::kNumSemanticClasses; ++c) {
      if (!score.present(c)) continue;
      std::printf("%s\"%s\": {\"iou\": %.4f, \"acc\": %.4f}", first ? "" : ", ",
                  alight::kSemanticClassNames[c].data(), score.iou(c), score.accuracy(c));
      first = false;
    }
    std::printf("}}\n");
  } else {
    std::printf("%d frames, %lld labelled pixels, %.1f ms per frame (%d threads, input %dx%d)\n",
                frames, static_cast<long long>(score.pixels()), ms, threads, config.input_width,
                config.input_height);
    std::printf("%-22s %8s %8s %12s\n", "class", "IoU %", "Acc %", "pixels");
    for (int c = 0; c < alight::kNumSemanticClasses; ++c)
      if (score.present(c))
        std::printf("%-22s %8.2f %8.2f %12lld\n", alight::kSemanticClassNames[c].data(),
                    100 * score.iou(c), 100 * score.accuracy(c),
                    static_cast<long long>(score.truth_count(c)));
    std::printf("%-22s %8.2f %8.2f   (pixel accuracy %.2f %%)\n", "mean", 100 * score.mean_iou(),
                100 * score.mean_accuracy(), 100 * score.pixel_accuracy());
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("eval disparity", "score StereoSGBM against ground-truth disparity", eval_disparity);
ALIGHT_COMMAND("eval segmentation", "score a segmentation model on a rendered dataset",
               eval_segmentation);
