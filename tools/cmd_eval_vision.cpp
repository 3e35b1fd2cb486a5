// `alight eval disparity` and `alight eval segmentation`: accuracy of the perception blocks.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <utility>
#include <vector>

#include "alight/vision/disparity_metrics.hpp"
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

}  // namespace

ALIGHT_COMMAND("eval disparity", "score StereoSGBM against ground-truth disparity", eval_disparity);
