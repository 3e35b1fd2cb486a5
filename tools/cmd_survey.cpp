// `alight survey`: a scenario's true surface as a labelled world-frame point cloud, the kind of
// tile a lidar or photogrammetry survey gives, with the simulator's ground-truth map beside it.
// Input for `alight assess --cloud` and, with the truth, for `alight eval map`.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "alight/drivers/scenario.hpp"
#include "alight/drivers/simulator.hpp"
#include "alight/kernels/cloud_io.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using namespace alight;
using namespace alight::drivers;

int survey_main(int argc, char** argv) {
  tools::Args args(
      "alight survey",
      "Samples a scenario's true surface (terrain and obstacle tops, the 2.5D height map) on a\n"
      "square grid in W and writes it as a PCD with x y z and the class of each sample as\n"
      "'label', optionally with Gaussian height noise, as a survey tile would come. --truth\n"
      "writes the simulator's ground-truth landing map (as `alight sim` does) for\n"
      "`alight eval map`.");
  std::string scenario_arg, out_path, truth_dir;
  double spacing_m = 0.05, noise_m = 0.0;
  std::int64_t seed = 1;
  int truth_radius = 1;
  bool no_labels = false, json = false;
  args.positional("SCENARIO", "scenario YAML file, random:SEED or hazard:SEED", &scenario_arg);
  args.option("--out", "CLOUD.pcd", "output cloud (binary_compressed PCD)", &out_path);
  args.option("--spacing-m", "M", "sample spacing", &spacing_m);
  args.option("--noise-m", "M", "standard deviation of the height noise", &noise_m);
  args.option("--seed", "N", "noise seed", &seed);
  args.flag("--no-labels", "write x y z only", &no_labels);
  args.option("--truth", "DIR", "also write the ground-truth map (map.png + map.yaml) here",
              &truth_dir);
  args.option("--truth-plane-radius-cells", "N",
              "ground truth's plane: (2N+1)^2 cells around each cell (1: the drone's footprint)",
              &truth_radius);
  args.flag("--json", "print the summary as JSON", &json);
  if (int rc = args.parse(argc, argv); rc >= 0) return rc;
  if (out_path.empty()) {
    std::fprintf(stderr, "alight survey: --out CLOUD.pcd is required\n");
    return 2;
  }
  if (!(spacing_m >= 0.005 && spacing_m <= 10.0) || !(noise_m >= 0.0 && noise_m <= 10.0) ||
      truth_radius < 0 || truth_radius > 10) {
    std::fprintf(stderr,
                 "alight survey: need 0.005 <= --spacing-m <= 10, 0 <= --noise-m <= 10, "
                 "0 <= --truth-plane-radius-cells <= 10\n");
    return 2;
  }
  Scenario scenario;
  if (Status s = scenario_from_argument(scenario_arg, &scenario); !s) {
    std::fprintf(stderr, "alight survey: %s\n", s.message());
    return is_seed_argument(scenario_arg) ? 2 : 1;  // a bad seed is a usage error
  }
  std::unique_ptr<Simulator> sim;
  if (Status s = Simulator::create(scenario, &sim); !s) {
    std::fprintf(stderr, "alight survey: %s\n", s.message());
    return 1;
  }
  const double x0 = scenario.world.origin_m[0], y0 = scenario.world.origin_m[1];
  const long nx = std::lround(std::floor(scenario.world.size_m[0] / spacing_m));
  const long ny = std::lround(std::floor(scenario.world.size_m[1] / spacing_m));
  if (nx * ny > (1L << 28)) {
    std::fprintf(stderr, "alight survey: %ld x %ld samples is too many; raise --spacing-m\n", nx,
                 ny);
    return 2;
  }
  kernels::PointCloud cloud;
  cloud.has_label = !no_labels;
  cloud.reserve(static_cast<std::size_t>(nx * ny));
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (long j = 0; j < ny; ++j) {
    for (long i = 0; i < nx; ++i) {
      // Sample centres, so that no sample sits on a cell boundary of the 0.1 m landing grid.
      const double x = x0 + (i + 0.5) * spacing_m, y = y0 + (j + 0.5) * spacing_m;
      const double z = sim->height_at(x, y) + (noise_m > 0.0 ? noise_m * gauss(rng) : 0.0);
      cloud.push_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
      if (cloud.has_label) cloud.label.back() = static_cast<std::uint32_t>(sim->class_at(x, y));
    }
  }
  if (Status s = kernels::write_pcd(out_path, cloud, kernels::PcdEncoding::kBinaryCompressed); !s) {
    std::fprintf(stderr, "alight survey: %s\n", s.message());
    return 1;
  }
  std::size_t truth_cells = 0, truth_safe = 0;
  if (!truth_dir.empty()) {
    const GroundTruthMap gt = sim->ground_truth(0.1, 15.0, 0.05, truth_radius);
    std::error_code ec;
    std::filesystem::create_directories(truth_dir, ec);
    if (Status s = write_ground_truth(gt, truth_dir); !s) {
      std::fprintf(stderr, "alight survey: %s\n", s.message());
      return 1;
    }
    truth_cells = gt.safe.size();
    truth_safe = gt.count_safe();
  }
  if (json) {
    std::printf(
        "{\"scenario\": \"%s\", \"out\": \"%s\", \"points\": %zu, \"spacing_m\": %.4f, "
        "\"noise_m\": %.4f, \"truth\": \"%s\", \"truth_cells\": %zu, \"truth_safe\": %zu}\n",
        scenario.name.c_str(), out_path.c_str(), cloud.size(), spacing_m, noise_m,
        truth_dir.c_str(), truth_cells, truth_safe);
  } else {
    std::printf("alight survey: %s -> %s\n", scenario.name.c_str(), out_path.c_str());
    std::printf("  points  %zu (%ld x %ld at %.3f m, height noise %.3f m)\n", cloud.size(), nx, ny,
                spacing_m, noise_m);
    if (!truth_dir.empty())
      std::printf("  truth   %s: %zu cells of 0.10 m, %.1f %% safe\n", truth_dir.c_str(),
                  truth_cells, truth_cells ? 100.0 * truth_safe / truth_cells : 0.0);
  }
  return 0;
}

ALIGHT_COMMAND("survey", "a scenario's true surface as a labelled survey point cloud", survey_main);

}  // namespace
