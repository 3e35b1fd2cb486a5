// `alight eval map`: the paper's classification accuracy of a landing map against the
// simulator's ground truth (see grid_eval.hpp for the rule).
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "alight/drivers/simulator.hpp"
#include "alight/kernels/grid_eval.hpp"
#include "alight/kernels/grid_io.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6f", v);
  return buf;
}

int eval_map(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval map --map MAP.yaml --truth GT [--observed-only] [--json]",
      "Scores a landing map against ground truth: Acc = (TP + TN) / (TP + TN + FP + FN) with\n"
      "'safe' as the positive class, a map cell being safe iff known and p(safe) >= 0.95;\n"
      "unknown counts as unsafe. Evaluated: every ground-truth cell (or, with\n"
      "--observed-only, the truth cells the map has observed). GT is the simulator's\n"
      "ground-truth directory or its map.yaml.");
  std::string map_path, truth_path;
  double cell_size_m = 0.1;
  bool json = false, observed_only = false;
  a.option("--map", "MAP.yaml", "landing map (save_map)", &map_path);
  a.option("--truth", "GT", "ground-truth directory or its map.yaml", &truth_path);
  a.option("--cell-size-m", "M", "grid resolution of the map", &cell_size_m);
  a.flag("--observed-only", "evaluate only cells the map has observed", &observed_only);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (map_path.empty() || truth_path.empty()) {
    std::fprintf(stderr, "eval map: --map and --truth are required\n");
    return 2;
  }
  std::string truth_dir = truth_path;
  if (truth_dir.size() > 5 && truth_dir.substr(truth_dir.size() - 5) == ".yaml") {
    const auto slash = truth_dir.find_last_of('/');
    truth_dir = slash == std::string::npos ? "." : truth_dir.substr(0, slash);
  }
  alight::drivers::GroundTruthMap truth;
  if (auto s = alight::drivers::read_ground_truth(truth_dir, &truth); !s) {
    std::fprintf(stderr, "eval map: %s\n", s.message());
    return 1;
  }
  if (std::fabs(truth.cell_m - cell_size_m) > 1e-9) {
    std::fprintf(stderr, "eval map: %s: cell_m %g differs from the map's %g m\n", truth_dir.c_str(),
                 truth.cell_m, cell_size_m);
    return 1;
  }
  alight::kernels::GridMap grid;
  alight::kernels::GridMap::Config gc;
  gc.cell_size_m = cell_size_m;
  gc.max_tiles = 1 << 16;
  if (auto s = grid.configure(gc); !s) {
    std::fprintf(stderr, "eval map: %s\n", s.message());
    return 1;
  }
  if (auto s = alight::kernels::load_map(map_path, &grid); !s) {
    std::fprintf(stderr, "eval map: %s\n", s.message());
    return 1;
  }
  std::vector<std::uint8_t> mask;
  if (observed_only) {
    mask.resize(truth.safe.size());
    for (int r = 0; r < truth.rows; ++r)
      for (int c = 0; c < truth.cols; ++c)
        mask[static_cast<std::size_t>(r) * truth.cols + c] =
            grid.is_known(truth.ix0 + c, truth.iy0 + truth.rows - 1 - r) ? 1 : 0;
  }
  const alight::kernels::MapScore s =
      alight::kernels::score_map(grid, truth.safe.data(), truth.ix0, truth.iy0, truth.cols,
                                 truth.rows, observed_only ? mask.data() : nullptr);
  if (json) {
    std::printf(
        "{\"accuracy\": %s, \"precision_safe\": %s, \"recall_safe\": %s, \"tp\": %lld, "
        "\"tn\": %lld, \"fp\": %lld, \"fn\": %lld, \"evaluated\": %lld, \"unknown\": %lld, "
        "\"observed_only\": %s}\n",
        json_number(s.accuracy).c_str(), json_number(s.precision_safe).c_str(),
        json_number(s.recall_safe).c_str(), static_cast<long long>(s.tp),
        static_cast<long long>(s.tn), static_cast<long long>(s.fp), static_cast<long long>(s.fn),
        static_cast<long long>(s.evaluated), static_cast<long long>(s.unknown),
        observed_only ? "true" : "false");
  } else {
    std::printf(
        "Acc %.2f %%  precision(safe) %.2f %%  recall(safe) %.2f %%  over %lld cells "
        "(%lld unknown)\n",
        100 * s.accuracy, 100 * s.precision_safe, 100 * s.recall_safe,
        static_cast<long long>(s.evaluated), static_cast<long long>(s.unknown));
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("eval map", "score a landing map against the simulator's ground truth", eval_map);
