// `alight eval disparity` and `alight eval segmentation`: accuracy of the perception blocks.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "alight/drivers/dataset.hpp"
#include "alight/vision/disparity_metrics.hpp"
#include "alight/vision/segmentation_metrics.hpp"
#include "alight/vision/segmentation_model.hpp"
#include "alight/vision/stereo_disparity.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using alight::vision::DisparityErrors;
using alight::vision::DisparityScore;
using alight::vision::StereoDisparity;

bool parse_sgbm_mode(const std::string& mode, StereoDisparity::Mode* out) {
  using M = StereoDisparity::Mode;
  if (mode == "sgbm")
    *out = M::kSgbm;
  else if (mode == "sgbm_3way")
    *out = M::kSgbm3Way;
  else if (mode == "hh")
    *out = M::kHh;
  else if (mode == "hh4")
    *out = M::kHh4;
  else
    return false;
  return true;
}

// "0,8,16,32,64" into increasing edges; false if not numbers or not increasing.
bool parse_edges(const std::string& text, std::vector<double>* out) {
  out->clear();
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || (!out->empty() && !(v > out->back()))) return false;
    out->push_back(v);
  }
  return out->size() >= 2;
}

void print_score_json(const DisparityScore& s) {
  std::printf(
      "\"evaluated_px\": %lld, \"matched_px\": %lld, \"density\": %.4f, \"bad_rate\": %.4f, "
      "\"median_abs_error_px\": %.4f, \"median_error_px\": %.4f, \"sigma_px\": %.4f, "
      "\"std_px\": %.4f, "
      "\"inlier_px\": %lld",
      static_cast<long long>(s.evaluated), static_cast<long long>(s.matched), s.density(),
      s.bad_rate(), s.median_abs_error_px, s.median_error_px, s.sigma_px, s.std_px,
      static_cast<long long>(s.inliers()));
}

// Per-bin figures need enough inliers for a median to mean something.
constexpr std::int64_t kMinBinInliers = 100;

void print_score_row(const char* name, const DisparityScore& s) {
  if (s.inliers() < kMinBinInliers) {
    std::printf("  %-14s %10lld %7.1f %7s %9s %8s %8s %8s\n", name,
                static_cast<long long>(s.matched), 100.0 * s.density(), "-", "-", "-", "-", "-");
    return;
  }
  std::printf("  %-14s %10lld %7.1f %7.2f %9.3f %+8.3f %8.3f %8.3f\n", name,
              static_cast<long long>(s.matched), 100.0 * s.density(), 100.0 * s.bad_rate(),
              s.median_abs_error_px, s.median_error_px, s.sigma_px, s.std_px);
}

struct DatasetResult {
  std::string dir;
  int frames = 0;
  double baseline_m = 0, fx_px = 0, ms_per_frame = 0;
  DisparityErrors errors;
};

// One dataset (`alight sim --out DIR` layout): SGBM as the graph's disparity stage runs it
// (rectified from calib.yaml), truth from depth/ mapped into the rectified view, occluded
// pixels left out.
bool eval_dataset(const std::string& dir, const StereoDisparity::Config& config, int max_frames,
                  DatasetResult* out) {
  std::unique_ptr<alight::drivers::DatasetReader> reader;
  if (auto s = alight::drivers::DatasetReader::open(dir, &reader); !s.is_ok()) {
    std::fprintf(stderr, "eval disparity: %s\n", s.message());
    return false;
  }
  if (!reader->has_depth()) {
    std::fprintf(stderr, "eval disparity: %s/depth/data.csv: no depth stream (the truth)\n",
                 dir.c_str());
    return false;
  }
  const alight::RigCalibration& rig = reader->calibration();
  StereoDisparity disparity;
  if (auto s = disparity.configure(config, rig); !s.is_ok()) {
    std::fprintf(stderr, "eval disparity: %s/calib.yaml: %s\n", dir.c_str(), s.message());
    return false;
  }
  out->dir = dir;
  out->baseline_m = disparity.rectified().baseline_m;
  out->fx_px = disparity.rectified().fx;
  std::size_t n = reader->num_frames();
  if (max_frames > 0) n = std::min<std::size_t>(n, static_cast<std::size_t>(max_frames));
  alight::Frame frame;
  cv::Mat d, truth, visible;
  double total_ms = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (auto s = reader->read(i, frame); !s.is_ok()) {
      std::fprintf(stderr, "eval disparity: %s\n", s.message());
      return false;
    }
    if (frame.right.empty() || frame.depth.empty()) {
      std::fprintf(stderr, "eval disparity: %s: frame %zu (t = %lld ns) has no %s image\n",
                   dir.c_str(), i, static_cast<long long>(frame.stamp_ns),
                   frame.right.empty() ? "cam1" : "depth");
      return false;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (auto s = disparity.compute(frame.left, frame.right, d); !s.is_ok()) {
      std::fprintf(stderr, "eval disparity: %s: frame %zu: %s\n", dir.c_str(), i, s.message());
      return false;
    }
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    alight::Status s = alight::vision::truth_disparity_from_depth(frame.depth, rig.left,
                                                                  disparity.rectified(), truth);
    if (s.is_ok()) s = alight::vision::visible_in_right(truth, visible);
    if (s.is_ok()) s = out->errors.add(d, truth, visible);
    if (!s.is_ok()) {
      std::fprintf(stderr, "eval disparity: %s: frame %zu: %s\n", dir.c_str(), i, s.message());
      return false;
    }
    ++out->frames;
  }
  out->ms_per_frame = out->frames ? total_ms / out->frames : 0.0;
  return true;
}

int eval_disparity(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval disparity",
      "Runs StereoSGBM and scores it against ground truth, in one of two forms:\n"
      "  LEFT RIGHT --truth GT [--occlusion MASK]   a rectified pair (e.g. Middlebury), no\n"
      "      rectification; evaluated = non-occluded (mask != 0) pixels with truth > 0.\n"
      "  --dataset DIR [--dataset DIR2 ...] [--max-frames N]   datasets written by `alight sim\n"
      "      SCENARIO --out DIR` (or recorded with depth): cam0/cam1 rectified from calib.yaml\n"
      "      as the graph's disparity stage does, truth = fx'*B'/depth from depth/, mapped into\n"
      "      the rectified view; evaluated = pixels with truth > 0 that are visible in the\n"
      "      right view (by the truth's own occlusion test). Per dataset and over all of them,\n"
      "      and in bins of truth disparity (--bins), since the noise may depend on range.\n"
      "Figures: density = matched / evaluated pixels (SGBM never matches the left band of\n"
      "num-disparities columns); bad-N = matched pixels with |d - truth| > N, over matched\n"
      "pixels; median |err| over matched pixels; bias = median of the signed error d - truth,\n"
      "sigma = 1.4826 * MAD of it and std its standard deviation, all three over the matched\n"
      "pixels with |err| <= N (gross mismatches left out); SGBM's 1/16-px steps are dithered\n"
      "for the medians (alight/vision/disparity_metrics.hpp). sigma is what the cloud stage's\n"
      "disparity_sigma_px means.\n"
      "The SGBM options' defaults are StereoDisparity's; graphs/landing.yaml runs the stage with\n"
      "--num-disparities 64 --block-size 7 --p1 8 --p2 32 (mode sgbm_3way, the rest default).");
  std::string left_path, right_path, truth_path, occlusion_path, mode = "sgbm_3way";
  std::string bins_text = "0,8,16,32,64";
  std::vector<std::string> datasets;
  StereoDisparity::Config config;
  double bad_px = 2.0;
  int threads = 2, repeats = 5, max_frames = 0;
  bool json = false;
  a.positional("LEFT", "rectified left image (8-bit grey); pair form", &left_path, false);
  a.positional("RIGHT", "rectified right image (8-bit grey); pair form", &right_path, false);
  a.option("--truth", "GT",
           "pair form: ground-truth disparity of LEFT (float TIFF, px; 0 = unknown)", &truth_path);
  a.option("--occlusion", "MASK", "pair form: 255 = visible in both views, 0 = occluded",
           &occlusion_path);
  a.option("--dataset", "DIR", "dataset form: dataset directory (repeatable)", &datasets);
  a.option("--max-frames", "N", "dataset form: first N frames per dataset (0 = all)", &max_frames);
  a.option("--bins", "EDGES", "dataset form: truth-disparity bin edges in px, increasing",
           &bins_text);
  a.option("--mode", "M", "sgbm | sgbm_3way | hh | hh4", &mode);
  a.option("--num-disparities", "N", "disparity search range, multiple of 16",
           &config.num_disparities);
  a.option("--block-size", "N", "odd matching block size", &config.block_size);
  a.option("--p1", "N", "SGBM P1 (0 = 8*bs^2)", &config.p1);
  a.option("--p2", "N", "SGBM P2 (0 = 32*bs^2)", &config.p2);
  a.option("--uniqueness", "PCT", "uniqueness ratio", &config.uniqueness_ratio);
  a.option("--speckle-window", "N", "speckle window size (0 = off)", &config.speckle_window_size);
  a.option("--speckle-range", "N", "speckle range", &config.speckle_range);
  a.option("--disp12-max-diff", "N", "left-right check in px (-1 = off)", &config.disp12_max_diff);
  a.option("--bad-px", "PX", "error threshold for the bad rate and the inliers of sigma", &bad_px);
  a.option("--threads", "N", "cv::setNumThreads", &threads);
  a.option("--repeats", "N", "pair form: timed repetitions (median reported)", &repeats);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  const bool dataset_form = !datasets.empty();
  if (dataset_form && (!left_path.empty() || !truth_path.empty() || !occlusion_path.empty())) {
    std::fprintf(stderr, "eval disparity: give either --dataset or LEFT RIGHT --truth, not both\n");
    return 2;
  }
  if (!dataset_form && (right_path.empty() || truth_path.empty())) {
    std::fprintf(stderr, "eval disparity: need LEFT RIGHT --truth GT, or --dataset DIR\n");
    return 2;
  }
  if (!(bad_px > 0)) {
    std::fprintf(stderr, "eval disparity: --bad-px must be > 0\n");
    return 2;
  }
  std::vector<double> edges;
  if (!parse_edges(bins_text, &edges)) {
    std::fprintf(stderr, "eval disparity: --bins '%s' is not increasing numbers 'A,B[,C...]'\n",
                 bins_text.c_str());
    return 2;
  }
  if (!parse_sgbm_mode(mode, &config.mode)) {
    std::fprintf(stderr, "eval disparity: --mode '%s' is not sgbm, sgbm_3way, hh or hh4\n",
                 mode.c_str());
    return 2;
  }
  cv::setNumThreads(threads);
  if (dataset_form) {
    config.rectify = true;  // as the disparity stage
    std::vector<DatasetResult> results(datasets.size());
    DisparityErrors all;
    for (std::size_t k = 0; k < datasets.size(); ++k) {
      if (!eval_dataset(datasets[k], config, max_frames, &results[k])) return 1;
      all.add(results[k].errors);
    }
    const std::size_t nbins = edges.size() - 1;
    auto bin_name = [&](std::size_t b) {
      char name[32];
      std::snprintf(name, sizeof name, "d %g-%g px", edges[b], edges[b + 1]);
      return std::string(name);
    };
    auto print_bins_json = [&](const DisparityErrors& e) {
      std::printf(", \"bins\": [");
      for (std::size_t b = 0; b < nbins; ++b) {
        std::printf("%s{\"min_px\": %g, \"max_px\": %g, ", b ? ", " : "", edges[b], edges[b + 1]);
        print_score_json(e.score(bad_px, edges[b], edges[b + 1]));
        std::printf("}");
      }
      std::printf("]");
    };
    const DisparityScore total = all.score(bad_px);
    if (json) {
      std::printf(
          "{\"mode\": \"%s\", \"num_disparities\": %d, \"block_size\": %d, \"p1\": %d, "
          "\"p2\": %d, \"bad_threshold_px\": %.2f, \"datasets\": [",
          mode.c_str(), config.num_disparities, config.block_size, config.p1, config.p2, bad_px);
      for (std::size_t k = 0; k < results.size(); ++k) {
        const DatasetResult& r = results[k];
        std::printf(
            "%s{\"dir\": \"%s\", \"frames\": %d, \"baseline_m\": %.4f, \"fx_px\": %.2f, "
            "\"ms_per_frame\": %.2f, ",
            k ? ", " : "", r.dir.c_str(), r.frames, r.baseline_m, r.fx_px, r.ms_per_frame);
        print_score_json(r.errors.score(bad_px));
        print_bins_json(r.errors);
        std::printf("}");
      }
      std::printf("], \"overall\": {");
      print_score_json(total);
      print_bins_json(all);
      std::printf("}}\n");
      return 0;
    }
    std::printf(
        "SGBM %s, %d disparities, block %d, P1 %d, P2 %d, uniqueness %d, speckle %d/%d; "
        "bad = |err| > %.1f px\n",
        mode.c_str(), config.num_disparities, config.block_size, config.p1, config.p2,
        config.uniqueness_ratio, config.speckle_window_size, config.speckle_range, bad_px);
    std::printf("  %-14s %10s %7s %7s %9s %8s %8s %8s\n", "", "matched", "dens %", "bad %",
                "med|e| px", "bias px", "sigma px", "std px");
    std::vector<double> sigmas;
    for (const DatasetResult& r : results) {
      const DisparityScore s = r.errors.score(bad_px);
      sigmas.push_back(s.sigma_px);
      std::printf("%s: %d frames, B = %.3f m, fx = %.1f px, SGBM %.1f ms per frame\n",
                  r.dir.c_str(), r.frames, r.baseline_m, r.fx_px, r.ms_per_frame);
      print_score_row("all", s);
      for (std::size_t b = 0; b < nbins; ++b)
        print_score_row(bin_name(b).c_str(), r.errors.score(bad_px, edges[b], edges[b + 1]));
    }
    std::printf("overall: %zu datasets\n", results.size());
    print_score_row("all", total);
    for (std::size_t b = 0; b < nbins; ++b)
      print_score_row(bin_name(b).c_str(), all.score(bad_px, edges[b], edges[b + 1]));
    if (sigmas.size() > 1) {
      std::sort(sigmas.begin(), sigmas.end());
      std::printf("sigma over datasets: min %.3f, median %.3f, max %.3f px\n", sigmas.front(),
                  sigmas[sigmas.size() / 2], sigmas.back());
    }
    std::printf("(a bin with fewer than %lld inliers shows '-')\n",
                static_cast<long long>(kMinBinInliers));
    return 0;
  }

  config.rectify = false;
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
  if (truth.channels() != 1) {
    std::fprintf(stderr, "eval disparity: %s: truth must have one channel\n", truth_path.c_str());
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
      std::fprintf(stderr, "eval disparity: %s: %s\n", left_path.c_str(), s.message());
      return 1;
    }
    const auto t1 = std::chrono::steady_clock::now();
    if (i > 0) times_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(times_ms.begin(), times_ms.end());
  const double median_ms = times_ms[times_ms.size() / 2];
  DisparityScore score;
  if (auto s = alight::vision::score_disparity(d, truth, occlusion, bad_px, score); !s.is_ok()) {
    std::fprintf(stderr, "eval disparity: %s: %s\n", truth_path.c_str(), s.message());
    return 1;
  }
  if (json) {
    std::printf("{\"mode\": \"%s\", \"bad_threshold_px\": %.2f, ", mode.c_str(), bad_px);
    print_score_json(score);
    std::printf(", \"time_ms_median\": %.2f, \"threads\": %d}\n", median_ms, threads);
  } else {
    std::printf("mode            %s\n", mode.c_str());
    std::printf("evaluated px    %lld (non-occluded, known truth)\n",
                static_cast<long long>(score.evaluated));
    std::printf("density         %.1f %%\n", 100.0 * score.density());
    std::printf("bad-%.1f         %.2f %% of matched pixels\n", bad_px, 100.0 * score.bad_rate());
    std::printf("median |error|  %.3f px (matched pixels)\n", score.median_abs_error_px);
    std::printf(
        "sigma           %.3f px (1.4826 MAD, |error| <= %.1f), bias %+.3f px, std %.3f px\n",
        score.sigma_px, bad_px, score.median_error_px, score.std_px);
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
