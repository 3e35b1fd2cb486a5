// `alight sim`: renders a scenario into a dataset folder (format: docs/simulator.md).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/simulator.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using namespace alight;
using namespace alight::drivers;

int sim_main(int argc, char** argv) {
  tools::Args args("alight sim",
                   "Render a simulated scenario (graphs/scenarios/*.yaml, random:SEED or\n"
                   "hazard:SEED) into a dataset: stereo, RGB, depth, labels, 100 Hz odometry,\n"
                   "ground-truth map. random:SEED draws a varied world for segmentation\n"
                   "training, hazard:SEED one full of landing hazards (steps, low walls, poles,\n"
                   "pits, slopes, small objects, water, narrow gaps, people, vehicles) for\n"
                   "evaluation; both fly a path fitted to keep clear of their world.");
  std::string scenario_arg, out_dir, depth_format = "png16";
  int frames = -1, first = 0, every = 1, threads = 1;
  bool json = false, no_depth = false, no_labels = false;
  args.positional("SCENARIO", "scenario YAML file, random:SEED or hazard:SEED", &scenario_arg);
  args.option("--out", "DIR", "output folder (created; must not hold a dataset)", &out_dir);
  args.option("--frames", "N", "render at most N frames (-1: the whole flight)", &frames);
  args.option("--first", "K", "start at frame K", &first);
  args.option("--every", "K", "keep every K-th frame", &every);
  args.option("--threads", "T", "render T frames in parallel", &threads);
  args.option("--depth-format", "F", "png16 (mm) or tiff (float metres)", &depth_format);
  args.flag("--no-depth", "do not write depth images", &no_depth);
  args.flag("--no-labels", "do not write label images", &no_labels);
  args.flag("--json", "print the summary as JSON", &json);
  if (int rc = args.parse(argc, argv); rc >= 0) return rc;
  if (out_dir.empty()) {
    std::fprintf(stderr, "alight sim: --out DIR is required\n");
    return 2;
  }
  if (every < 1 || threads < 1 || threads > 64 || first < 0 ||
      (depth_format != "png16" && depth_format != "tiff")) {
    std::fprintf(stderr,
                 "alight sim: need --every >= 1, 1 <= --threads <= 64, --first >= 0, "
                 "--depth-format png16|tiff\n");
    return 2;
  }
  Scenario scenario;
  if (Status s = scenario_from_argument(scenario_arg, &scenario); !s) {
    std::fprintf(stderr, "alight sim: %s\n", s.message());
    return is_seed_argument(scenario_arg) ? 2 : 1;  // a bad seed is a usage error
  }
  const auto t_start = std::chrono::steady_clock::now();
  std::unique_ptr<Simulator> sim;
  if (Status s = Simulator::create(scenario, &sim); !s) {
    std::fprintf(stderr, "alight sim: %s\n", s.message());
    return 1;
  }
  DatasetWriter::Config wc;
  wc.write_depth = !no_depth;
  wc.write_labels = !no_labels;
  wc.depth_format = depth_format == "tiff" ? DepthFormat::kTiffFloat : DepthFormat::kPng16Mm;
  std::unique_ptr<DatasetWriter> writer;
  if (Status s = DatasetWriter::open(out_dir, sim->calibration(), wc, &writer); !s) {
    std::fprintf(stderr, "alight sim: %s\n", s.message());
    return 1;
  }
  std::vector<std::size_t> indices;
  for (std::size_t i = static_cast<std::size_t>(first); i < sim->num_frames(); i += every) {
    if (frames >= 0 && indices.size() >= static_cast<std::size_t>(frames)) break;
    indices.push_back(i);
  }
  if (indices.empty()) {
    std::fprintf(stderr, "alight sim: no frames to render (flight has %zu)\n", sim->num_frames());
    return 1;
  }
  // Poses up to the last rendered frame, at the pose rate.
  const TimeNs last_stamp = sim->frame_stamp_ns(indices.back());
  const TimeNs first_stamp = sim->frame_stamp_ns(indices.front());
  std::size_t poses = 0;
  for (const Pose& p : sim->odometry()) {
    if (p.stamp_ns < first_stamp || p.stamp_ns > last_stamp) continue;
    if (Status s = writer->write_pose(p); !s) {
      std::fprintf(stderr, "alight sim: %s\n", s.message());
      return 1;
    }
    ++poses;
  }
  const GroundTruthMap gt = sim->ground_truth();
  if (Status s = writer->write_ground_truth(gt); !s) {
    std::fprintf(stderr, "alight sim: %s\n", s.message());
    return 1;
  }
  {
    std::ofstream meta(out_dir + "/sim.yaml");
    meta << "# written by alight sim\nscenario: \"" << scenario_arg << "\"\nname: \""
         << scenario.name << "\"\nseed: " << scenario.seed << "\n";
  }
  const bool progress = !json && isatty(STDERR_FILENO);
  std::vector<Frame> batch(static_cast<std::size_t>(threads));
  const auto t_render = std::chrono::steady_clock::now();
  for (std::size_t k = 0; k < indices.size(); k += threads) {
    const std::size_t n = std::min<std::size_t>(threads, indices.size() - k);
    std::vector<std::thread> workers;
    for (std::size_t w = 1; w < n; ++w)
      workers.emplace_back([&, w] { (void)sim->render(indices[k + w], batch[w]); });
    (void)sim->render(indices[k], batch[0]);
    for (auto& t : workers) t.join();
    for (std::size_t w = 0; w < n; ++w) {
      batch[w].seq = k + w;
      if (Status s = writer->write_frame(batch[w]); !s) {
        std::fprintf(stderr, "\nalight sim: %s\n", s.message());
        return 1;
      }
    }
    if (progress) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t_render).count();
      std::fprintf(stderr, "\r[sim] %zu/%zu frames  %.1f frames/s  ", k + n, indices.size(),
                   (k + n) / std::max(el, 1e-9));
      std::fflush(stderr);
    }
  }
  if (Status s = writer->close(); !s) {
    std::fprintf(stderr, "alight sim: %s\n", s.message());
    return 1;
  }
  const auto t_end = std::chrono::steady_clock::now();
  const double total_s = std::chrono::duration<double>(t_end - t_start).count();
  const double render_s = std::chrono::duration<double>(t_end - t_render).count();
  const double fps = indices.size() / std::max(render_s, 1e-9);
  const double safe_fraction = gt.safe.empty() ? 0.0 : double(gt.count_safe()) / gt.safe.size();
  if (progress) std::fputc('\n', stderr);
  // Clearance of the whole flight, not only of the rendered frames.
  using drivers::Simulator;
  const Simulator::Clearance clear = sim->path_clearance(Simulator::kClearanceRadiusM);
  if (json) {
    std::printf(
        "{\"scenario\": \"%s\", \"out\": \"%s\", \"frames\": %zu, \"poses\": %zu, "
        "\"width\": %d, \"height\": %d, \"seconds\": %.3f, \"frames_per_s\": %.2f, "
        "\"threads\": %d, \"gt_cells\": %zu, \"gt_safe_fraction\": %.4f, "
        "\"min_clearance_m\": %.3f}\n",
        scenario.name.c_str(), out_dir.c_str(), indices.size(), poses,
        sim->calibration().left.width, sim->calibration().left.height, total_s, fps, threads,
        gt.safe.size(), safe_fraction, clear.min_m);
  } else {
    std::printf("alight sim: %s -> %s\n", scenario.name.c_str(), out_dir.c_str());
    std::printf("  frames        %zu (of %zu in the flight), %dx%d\n", indices.size(),
                sim->num_frames(), sim->calibration().left.width, sim->calibration().left.height);
    std::printf("  poses         %zu at %.0f Hz\n", poses, scenario.path.pose_rate_hz);
    std::printf("  ground truth  %d x %d cells of %.2f m, %.1f%% safe\n", gt.cols, gt.rows,
                gt.cell_m, 100.0 * safe_fraction);
    std::printf(
        "  clearance     %.2f m at least, within %.1f m of the flight (closest at %.1f, %.1f, "
        "%.1f m)%s\n",
        clear.min_m, Simulator::kClearanceRadiusM, clear.at_W.x(), clear.at_W.y(), clear.at_W.z(),
        clear.min_m < Simulator::kMinClearanceM ? "  WARNING: under the shipped flights' minimum"
                                                : "");
    std::printf("  time          %.1f s (%.1f frames/s incl. PNG writing, %d thread%s)\n", total_s,
                fps, threads, threads == 1 ? "" : "s");
  }
  return 0;
}

ALIGHT_COMMAND("sim", "render a simulated scenario into a dataset", sim_main);

}  // namespace
