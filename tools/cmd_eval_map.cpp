// `alight eval map`: the paper's classification accuracy of a landing map against the
// simulator's ground truth (see grid_eval.hpp for the rule).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "alight/drivers/scenario.hpp"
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

// `alight eval sites`: judges every patch of a run's sites.csv on the scenario's true surface,
// as a whole: one plane through the patch's 2 cm height samples, the paper's slope and
// roughness limits, no obstacle and no unsafe class. The per-cell truth behind the run's
// false_safe_cells column fits a plane per cell, over the cell's 0.3 m neighbourhood, which
// on bumpy ground can call cells unsafe inside a patch that a drone can land on (or pass
// cells of a patch that fails as a whole); this command tells the two apart.
int eval_sites(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval sites",
      "Judges each distinct landing patch in SITES.csv (the map_report stage's sites.csv)\n"
      "on SCENARIO's true surface: safe iff every 2 cm height sample is of a safe class and\n"
      "on no obstacle, and the least-squares plane through all of the patch's samples tilts\n"
      "at most --max-slope-deg and leaves no sample more than --max-roughness-m away.\n"
      "Prints how many patches pass, and each one that does not. With --cells, also judges\n"
      "every distinct cell inside the patches with the per-cell truth, at plane radius 1\n"
      "(the scored truth: one plane per cell's 0.3 m neighbourhood) and 0 (one plane per\n"
      "cell), and says which test each failing cell fails.");
  std::string scenario_path, sites_path;
  double cell_size_m = 0.1, max_slope_deg = 15.0, max_roughness_m = 0.05;
  bool json = false, cells = false;
  a.positional("SCENARIO", "scenario YAML the run flew (graphs/scenarios/*.yaml)", &scenario_path);
  a.positional("SITES", "sites.csv written by the run's map_report stage", &sites_path);
  a.option("--cell-size-m", "M", "grid resolution of the run's map", &cell_size_m);
  a.option("--max-slope-deg", "DEG", "slope limit of the landing plane", &max_slope_deg);
  a.option("--max-roughness-m", "M", "roughness limit (largest residual)", &max_roughness_m);
  a.flag("--cells", "also judge every cell inside the patches with the per-cell truth", &cells);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  alight::drivers::Scenario scenario;
  if (auto s = alight::drivers::load_scenario(scenario_path, &scenario); !s) {
    std::fprintf(stderr, "eval sites: %s\n", s.message());
    return 1;
  }
  std::unique_ptr<alight::drivers::Simulator> sim;
  if (auto s = alight::drivers::Simulator::create(scenario, &sim); !s) {
    std::fprintf(stderr, "eval sites: %s\n", s.message());
    return 1;
  }
  std::ifstream in(sites_path);
  if (!in) {
    std::fprintf(stderr, "eval sites: %s: cannot open\n", sites_path.c_str());
    return 1;
  }
  // Columns of sites.csv (map_stages.cpp): stamp_ns, x_m, y_m, z_m, cost, j_d_m, j_un_m,
  // patch_min_x, patch_min_y, patch_max_x, patch_max_y, false_safe_cells.
  std::string line;
  if (!std::getline(in, line) || line.rfind("stamp_ns,", 0) != 0) {
    std::fprintf(stderr, "eval sites: %s:1: expected the sites.csv header\n", sites_path.c_str());
    return 1;
  }
  struct Patch {
    int messages = 0;
    long long false_safe_cells = -1;  // per-cell truth, as the run counted it
  };
  std::map<std::tuple<int, int, int, int>, Patch> patches;
  int messages = 0;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::vector<std::string> f;
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    int box[4];
    long long fs = -1;
    try {
      if (f.size() < 11) throw std::invalid_argument("columns");
      for (int k = 0; k < 4; ++k) box[k] = std::stoi(f[7 + k]);
      if (f.size() > 11 && !f[11].empty()) fs = std::stoll(f[11]);
    } catch (const std::exception&) {
      std::fprintf(stderr, "eval sites: %s:%d: expected 12 comma-separated fields\n",
                   sites_path.c_str(), line_no);
      return 1;
    }
    Patch& p = patches[{box[0], box[1], box[2], box[3]}];
    ++p.messages;
    p.false_safe_cells = fs;
    ++messages;
  }
  int unsafe = 0, with_false_safe_cells = 0, unsafe_messages = 0;
  std::string unsafe_list;
  for (const auto& [box, p] : patches) {
    const auto [x0, y0, x1, y1] = box;
    const alight::drivers::Simulator::PatchVerdict v =
        sim->judge_patch(x0 * cell_size_m, y0 * cell_size_m, (x1 + 1) * cell_size_m,
                         (y1 + 1) * cell_size_m, max_slope_deg, max_roughness_m);
    if (p.false_safe_cells > 0) ++with_false_safe_cells;
    if (v.safe) continue;
    ++unsafe;
    unsafe_messages += p.messages;
    char buf[256];
    std::snprintf(buf, sizeof(buf),
                  "  patch cells [%d, %d] x [%d, %d]: %s, slope %.1f deg, roughness %.2f cm, "
                  "%d site message%s\n",
                  x0, x1, y0, y1, v.classes_ok ? "terrain" : "obstacle or unsafe class",
                  v.slope_deg, 100 * v.roughness_m, p.messages, p.messages == 1 ? "" : "s");
    unsafe_list += buf;
  }
  // --cells: every distinct cell of the patches, judged by the per-cell truth at both plane
  // radii; a cell unsafe at radius 0 is put in one bin by the tests it fails.
  struct CellCounts {
    int unsafe_r1 = 0, unsafe_r0 = 0;
    int r0_class = 0, r0_slope_only = 0, r0_roughness_only = 0, r0_slope_and_roughness = 0;
    double r0_max_slope_deg = 0, r0_max_roughness_m = 0;  // over the r0-unsafe terrain cells
  } cc;
  std::string cell_list;
  std::size_t distinct_cells = 0;
  if (cells) {
    std::set<std::pair<int, int>> seen;
    for (const auto& [box, p] : patches) {
      const auto [x0, y0, x1, y1] = box;
      for (int iy = y0; iy <= y1; ++iy)
        for (int ix = x0; ix <= x1; ++ix) seen.insert({ix, iy});
    }
    distinct_cells = seen.size();
    for (const auto& [ix, iy] : seen) {
      const auto r1 = sim->judge_cell(ix, iy, cell_size_m, max_slope_deg, max_roughness_m, 1);
      const auto r0 = sim->judge_cell(ix, iy, cell_size_m, max_slope_deg, max_roughness_m, 0);
      if (!r1.safe) {
        ++cc.unsafe_r1;
        char buf[200];
        std::snprintf(buf, sizeof(buf),
                      "  cell (%d, %d): %s, %.1f m plane slope %.2f deg, residual %.2f cm; own "
                      "plane slope %.2f deg\n",
                      ix, iy, r1.classes_ok ? "terrain" : "obstacle or unsafe class",
                      3 * cell_size_m, r1.slope_deg, 100 * r1.roughness_m, r0.slope_deg);
        cell_list += buf;
      }
      if (r0.safe) continue;
      ++cc.unsafe_r0;
      if (!r0.classes_ok) {
        ++cc.r0_class;
        continue;
      }
      const bool steep = r0.slope_deg > max_slope_deg, rough = r0.roughness_m > max_roughness_m;
      cc.r0_slope_only += steep && !rough;
      cc.r0_roughness_only += rough && !steep;
      cc.r0_slope_and_roughness += steep && rough;
      cc.r0_max_slope_deg = std::max(cc.r0_max_slope_deg, r0.slope_deg);
      cc.r0_max_roughness_m = std::max(cc.r0_max_roughness_m, r0.roughness_m);
    }
  }
  if (json) {
    std::printf(
        "{\"site_messages\": %d, \"patches\": %zu, \"patches_unsafe\": %d, "
        "\"site_messages_unsafe\": %d, \"patches_with_false_safe_cells\": %d",
        messages, patches.size(), unsafe, unsafe_messages, with_false_safe_cells);
    if (cells)
      std::printf(
          ", \"cells\": {\"distinct\": %zu, \"unsafe_radius1\": %d, \"unsafe_radius0\": %d, "
          "\"radius0_class_or_obstacle\": %d, \"radius0_slope_only\": %d, "
          "\"radius0_roughness_only\": %d, \"radius0_slope_and_roughness\": %d, "
          "\"radius0_max_slope_deg\": %.3f, \"radius0_max_roughness_m\": %.4f}",
          distinct_cells, cc.unsafe_r1, cc.unsafe_r0, cc.r0_class, cc.r0_slope_only,
          cc.r0_roughness_only, cc.r0_slope_and_roughness, cc.r0_max_slope_deg,
          cc.r0_max_roughness_m);
    std::printf("}\n");
  } else {
    std::printf(
        "%d site messages, %zu distinct patches: %d unsafe on the true surface (in %d "
        "messages); %d hold cells the per-cell truth calls unsafe\n",
        messages, patches.size(), unsafe, unsafe_messages, with_false_safe_cells);
    std::fputs(unsafe_list.c_str(), stdout);
    if (cells) {
      std::printf(
          "%zu distinct cells in the patches: %d unsafe by the per-cell truth (radius 1), %d by "
          "the radius-0 truth\n",
          distinct_cells, cc.unsafe_r1, cc.unsafe_r0);
      std::printf(
          "  radius 0: %d obstacle or unsafe class, %d slope only, %d roughness only, %d both; "
          "terrain: slope up to %.1f deg, residual up to %.2f cm\n",
          cc.r0_class, cc.r0_slope_only, cc.r0_roughness_only, cc.r0_slope_and_roughness,
          cc.r0_max_slope_deg, 100 * cc.r0_max_roughness_m);
      std::fputs(cell_list.c_str(), stdout);
    }
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("eval sites", "judge a run's landing patches on the simulator's true surface",
               eval_sites);
ALIGHT_COMMAND("eval map", "score a landing map against the simulator's ground truth", eval_map);
