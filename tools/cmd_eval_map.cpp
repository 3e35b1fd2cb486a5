// `alight eval map`: the paper's classification accuracy of a landing map against the
// simulator's ground truth (see grid_eval.hpp for the rule).
#include <algorithm>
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
//
// Each failing patch is put in one bin by why it fails: `geometric` (its plane tilts past the
// slope limit or a sample lies past the roughness limit: what a geometry-only map should
// see) or `semantic_only` (the surface is within both limits but a sample is of an unsafe
// class or on an obstacle). Simulator::PatchVerdict folds the obstacle flag into classes_ok,
// so an obstacle counts as geometric through the roughness it adds to the patch's plane
// (judge_patch fits the plane through the obstacle's samples too); an obstacle too low to
// push a residual past the limit counts as semantic_only, and its class is listed.
struct SiteFailure {
  bool outside_world = false;  // the patch has no height-map sample: nothing to land on
  bool slope = false, roughness = false, unsafe_class = false;  // the tests it fails
  bool geometric() const { return slope || roughness; }
  bool semantic_only() const { return !outside_world && !geometric() && unsafe_class; }
};

SiteFailure classify(const alight::drivers::Simulator::PatchVerdict& v, bool outside_world,
                     double max_slope_deg, double max_roughness_m) {
  SiteFailure f;
  f.outside_world = outside_world;
  if (outside_world) return f;
  f.slope = v.slope_deg > max_slope_deg;
  f.roughness = v.roughness_m > max_roughness_m;
  f.unsafe_class = !v.classes_ok;
  // judge_patch compares the plane's tilt with tan(limit); a tilt at the limit can fail there
  // and round to the limit in degrees.
  if (!v.safe && v.classes_ok && !f.roughness) f.slope = true;
  return f;
}

// The unsafe classes of the height-map samples in [x0, x1) × [y0, y1), by name, comma-separated:
// the vertices judge_patch tests (vertex k at origin + k·cell_m, the range taken as
// ground_truth.cpp's vertex_range takes it; Simulator::class_at rounds to the nearest vertex).
// Empty when every sample is of a safe class (an obstacle of a safe class, or outside the world).
// Sets *any_sample to whether the box holds a vertex.
std::string unsafe_classes_in(const alight::drivers::Simulator& sim, double x0, double y0,
                              double x1, double y1, bool* any_sample) {
  const alight::drivers::WorldSpec& w = sim.scenario().world;
  const int nx = static_cast<int>(std::ceil(w.size_m[0] / w.cell_m)) + 1;
  const int ny = static_cast<int>(std::ceil(w.size_m[1] / w.cell_m)) + 1;
  // The world keeps its vertex spacing as a float, and judge_patch takes its vertex range
  // with that spacing: so must this, to list the very samples the verdict tested.
  const double c = static_cast<float>(w.cell_m);
  auto range = [c](double lo, double hi, double origin, int n, int* k0, int* k1) {
    *k0 = std::max(0, static_cast<int>(std::ceil((lo - origin) / c - 1e-6)));
    *k1 = std::min(n - 1, static_cast<int>(std::ceil((hi - origin) / c - 1e-6)) - 1);
  };
  int i0, i1, j0, j1;
  range(x0, x1, w.origin_m[0], nx, &i0, &i1);
  range(y0, y1, w.origin_m[1], ny, &j0, &j1);
  *any_sample = i1 >= i0 && j1 >= j0;
  bool seen[alight::kNumSemanticClasses + 1] = {};  // the last: any other value (unknown)
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const alight::SemanticClass k = sim.class_at(w.origin_m[0] + i * c, w.origin_m[1] + j * c);
      if (!alight::is_safe_class(k))
        seen[std::min(static_cast<int>(k), alight::kNumSemanticClasses)] = true;
    }
  std::string names;
  for (int k = 0; k <= alight::kNumSemanticClasses; ++k)
    if (seen[k]) {
      if (!names.empty()) names += ",";
      names += alight::class_name(static_cast<alight::SemanticClass>(
          k < alight::kNumSemanticClasses ? k : static_cast<int>(alight::SemanticClass::kUnknown)));
    }
  return names;
}

int eval_sites(int argc, char** argv) {
  alight::tools::Args a(
      "alight eval sites",
      "Judges each distinct landing patch in SITES.csv (the map_report stage's sites.csv)\n"
      "on SCENARIO's true surface: safe iff every 2 cm height sample is of a safe class and\n"
      "on no obstacle, and the least-squares plane through all of the patch's samples tilts\n"
      "at most --max-slope-deg and leaves no sample more than --max-roughness-m away.\n"
      "Prints how many patches pass, and each one that does not, with why:\n"
      "  geometric      the plane tilts past the slope limit or a sample lies past the\n"
      "                 roughness limit (an obstacle or a height step inside the patch shows\n"
      "                 here): what a geometry-only map should see;\n"
      "  semantic_only  the surface is within both limits, but a sample is of an unsafe class\n"
      "                 (e.g. water) or on an obstacle: only the segmentation can tell.\n"
      "The simulator's verdict does not tell an obstacle from an unsafe class on flat ground,\n"
      "so an obstacle counts as geometric through the roughness it adds to the patch's plane\n"
      "(the plane is fitted through the obstacle's samples too); an obstacle too low to raise a\n"
      "residual past the limit counts as semantic_only. Each failing patch lists the unsafe\n"
      "classes of its samples. A patch with no sample in the world counts as outside_world.\n"
      "JSON: patches, patches_unsafe = patches_geometric_hazard + patches_semantic_only +\n"
      "patches_outside_world, unsafe_reasons {slope, roughness, class_or_obstacle} (a patch\n"
      "can fail several tests) and unsafe_patches (each failing patch).\n"
      "With --cells, also judges every distinct cell inside the patches with the per-cell\n"
      "truth, at plane radius 1 (the scored truth: one plane per cell's 0.3 m neighbourhood)\n"
      "and 0 (one plane per cell), and says which test each failing cell fails.");
  std::string scenario_path, sites_path;
  double cell_size_m = 0.1, max_slope_deg = 15.0, max_roughness_m = 0.05;
  bool json = false, cells = false;
  a.positional("SCENARIO",
               "scenario YAML the run flew (graphs/scenarios/*.yaml), or a generated world: "
               "random:SEED or hazard:SEED",
               &scenario_path);
  a.positional("SITES", "sites.csv written by the run's map_report stage", &sites_path);
  a.option("--cell-size-m", "M", "grid resolution of the run's map", &cell_size_m);
  a.option("--max-slope-deg", "DEG", "slope limit of the landing plane", &max_slope_deg);
  a.option("--max-roughness-m", "M", "roughness limit (largest residual)", &max_roughness_m);
  a.flag("--cells", "also judge every cell inside the patches with the per-cell truth", &cells);
  a.flag("--json", "print figures as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  alight::drivers::Scenario scenario;
  if (auto s = alight::drivers::scenario_from_argument(scenario_path, &scenario); !s) {
    std::fprintf(stderr, "eval sites: %s\n", s.message());
    return s.code() == alight::StatusCode::kInvalidArgument &&
                   scenario_path.find(':') != std::string::npos
               ? 2  // a malformed generator seed is a usage error
               : 1;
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
  struct Totals {
    int geometric = 0, semantic_only = 0, outside_world = 0;
    int slope = 0, roughness = 0, unsafe_class = 0;
  } tot;
  std::string unsafe_list, unsafe_json;
  for (const auto& [box, p] : patches) {
    const auto [x0, y0, x1, y1] = box;
    const double bx0 = x0 * cell_size_m, by0 = y0 * cell_size_m;
    const double bx1 = (x1 + 1) * cell_size_m, by1 = (y1 + 1) * cell_size_m;
    const alight::drivers::Simulator::PatchVerdict v =
        sim->judge_patch(bx0, by0, bx1, by1, max_slope_deg, max_roughness_m);
    if (p.false_safe_cells > 0) ++with_false_safe_cells;
    if (v.safe) continue;
    ++unsafe;
    unsafe_messages += p.messages;
    bool any_sample = false;
    const std::string classes = unsafe_classes_in(*sim, bx0, by0, bx1, by1, &any_sample);
    const SiteFailure f = classify(v, !any_sample, max_slope_deg, max_roughness_m);
    tot.geometric += f.geometric();
    tot.semantic_only += f.semantic_only();
    tot.outside_world += f.outside_world;
    tot.slope += f.slope;
    tot.roughness += f.roughness;
    tot.unsafe_class += f.unsafe_class;
    const char* kind = f.outside_world ? "outside_world"
                       : f.geometric() ? "geometric"
                                       : "semantic_only";
    std::string why;
    if (f.slope) why += "slope";
    if (f.roughness) why += why.empty() ? "roughness" : ", roughness";
    if (f.unsafe_class) why += why.empty() ? "class or obstacle" : ", class or obstacle";
    char buf[400];
    std::snprintf(buf, sizeof(buf),
                  "  patch cells [%d, %d] x [%d, %d]: %s (%s), slope %.1f deg, roughness "
                  "%.2f cm, unsafe classes: %s; %d site message%s\n",
                  x0, x1, y0, y1, kind, why.empty() ? "no sample" : why.c_str(), v.slope_deg,
                  100 * v.roughness_m, classes.empty() ? "none" : classes.c_str(), p.messages,
                  p.messages == 1 ? "" : "s");
    unsafe_list += buf;
    std::string class_array;
    for (std::size_t b = 0; b < classes.size();) {
      std::size_t e = classes.find(',', b);
      if (e == std::string::npos) e = classes.size();
      class_array += (class_array.empty() ? "\"" : ", \"") + classes.substr(b, e - b) + "\"";
      b = e + 1;
    }
    std::snprintf(buf, sizeof(buf),
                  "%s{\"cells\": [%d, %d, %d, %d], \"kind\": \"%s\", \"slope\": %s, "
                  "\"roughness\": %s, \"class_or_obstacle\": %s, \"slope_deg\": %.3f, "
                  "\"roughness_m\": %.4f, \"unsafe_classes\": [",
                  unsafe_json.empty() ? "" : ", ", x0, y0, x1, y1, kind, f.slope ? "true" : "false",
                  f.roughness ? "true" : "false", f.unsafe_class ? "true" : "false", v.slope_deg,
                  v.roughness_m);
    unsafe_json += buf;
    unsafe_json += class_array + "], \"site_messages\": " + std::to_string(p.messages) + "}";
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
        "\"patches_geometric_hazard\": %d, \"patches_semantic_only\": %d, "
        "\"patches_outside_world\": %d, \"unsafe_reasons\": {\"slope\": %d, "
        "\"roughness\": %d, \"class_or_obstacle\": %d}, \"site_messages_unsafe\": %d, "
        "\"patches_with_false_safe_cells\": %d, \"max_slope_deg\": %s, "
        "\"max_roughness_m\": %s, \"unsafe_patches\": [%s]",
        messages, patches.size(), unsafe, tot.geometric, tot.semantic_only, tot.outside_world,
        tot.slope, tot.roughness, tot.unsafe_class, unsafe_messages, with_false_safe_cells,
        json_number(max_slope_deg).c_str(), json_number(max_roughness_m).c_str(),
        unsafe_json.c_str());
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
    if (unsafe > 0)
      std::printf(
          "unsafe patches: %d geometric hazard (%d over the %.3g deg slope limit, %d over the "
          "%.3g cm roughness limit), %d semantic only (flat, of an unsafe class or on an "
          "obstacle)%s\n",
          tot.geometric, tot.slope, max_slope_deg, tot.roughness, 100 * max_roughness_m,
          tot.semantic_only,
          tot.outside_world > 0
              ? (", " + std::to_string(tot.outside_world) + " outside the world").c_str()
              : "");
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
