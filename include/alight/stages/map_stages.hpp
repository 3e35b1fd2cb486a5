// The safe-landing map, the landing-site choice, the map report and the landing plan.
#pragma once

#include <string>
#include <vector>

#include "alight/engine/reporter.hpp"
#include "alight/engine/stage.hpp"
#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_eval.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/min_snap.hpp"
#include "alight/messages.hpp"

namespace alight::stages {

// grid — the growing 2D map of 0.1 m cells: OctoMap-style log-odds of "safe" from the
// semantic evidence, and a fused elevation with a terrain verdict from the raw heights.
//   inputs:  evidence (Evidence in W, from planes), heights (Heights in W, from veto)
//   outputs: update (GridUpdate: the frame's GridDelta and a pointer to the map)
//   combine: a cell is safe iff p(safe) >= p_safe_threshold AND its terrain is flat: the
//            footprint window of (2 footprint_radius_cells + 1)^2 cells lies within
//            max_roughness_m of a plane tilted <= max_slope_deg, with confidence_sigmas of
//            margin on every height. A certain step, object, hole or slope is a hazard (unsafe,
//            whatever the network said); anything in between is unknown (never safe).
//   params:  cell_size_m (0.1), max_tiles (4096 tiles of 64x64 cells = 0.17 km^2),
//            p_hit (0.7), p_miss (0.4), p_clamp_min (0.1192), p_clamp_max (0.971),
//            p_safe_threshold (0.95), height_blend (0.25, used only with terrain off),
//            terrain (true), footprint_radius_cells (1), slope_radius_cells (2: a flat
//            verdict certifies the slope over the 0.5 m patch), max_slope_deg (15),
//            max_roughness_m (0.05), confidence_sigmas (2, of a flat verdict),
//            hazard_sigmas (3, of a hazard verdict), gate_sigmas (3),
//            min_sigma_m (0.005)
//   full:    beyond max_tiles new cells are refused and counted (see grid_map.hpp)
//   memory:  max_tiles x 16 KiB, reserved in configure()
//   publishes on the board: "grid_map" (the map, for assess and map_report on this thread)
class GridStage final : public engine::Stage {
 public:
  struct Config {
    double cell_size_m = 0.1;
    int max_tiles = 4096;
    double p_hit = 0.7;
    double p_miss = 0.4;
    double p_clamp_min = 0.1192;
    double p_clamp_max = 0.971;
    double p_safe_threshold = 0.95;
    double height_blend = 0.25;
    bool terrain = true;
    int footprint_radius_cells = 1;
    int slope_radius_cells = 2;
    double max_slope_deg = 15.0;
    double max_roughness_m = 0.05;
    double confidence_sigmas = 2.0;
    double hazard_sigmas = 3.0;
    double gate_sigmas = 3.0;
    double min_sigma_m = 0.005;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  engine::Input<Evidence> evidence{this, "evidence"};
  engine::Input<Heights> heights{this, "heights"};
  engine::Output<GridUpdate> update{this, "update"};
  const kernels::GridMap& map() const { return *map_; }

 private:
  std::shared_ptr<kernels::GridMap> map_ = std::make_shared<kernels::GridMap>();
};

// assess — incremental landing-patch search with J = alpha*J_d + beta/J_un.
//   inputs:  update (GridUpdate; must run on the grid's thread)
//   outputs: site (Site, published whenever the best site changes)
//   params:  drone_diameter_m (0.27), patch_scale (1.85), alpha (0.65), beta (0.35),
//            gamma_energy (0, off), j_un_cap_m (2.0), min_clearance_m (0: every safe patch is a
//            candidate; > 0: its centre must be that clear of unsafe and unknown cells)
//   report:  the final site and its cost terms
class AssessStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    double drone_diameter_m = 0.27;
    double patch_scale = 1.85;
    double alpha = 0.65;
    double beta = 0.35;
    double gamma_energy = 0.0;
    double j_un_cap_m = 2.0;
    double min_clearance_m = 0.0;
  };
  AssessStage() { update.set_needs_producer_thread(); }
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  std::string report_text() const override;
  std::string report_json() const override;
  engine::Input<GridUpdate> update{this, "update"};
  engine::Output<Site> site{this, "site"};
  const kernels::LandingSite& best() const { return best_; }

 private:
  Config config_;
  kernels::Assessor assessor_;
  kernels::LandingSite best_;
  Eigen::Vector3d drone_W_ = Eigen::Vector3d::Zero();
  std::uint64_t changes_ = 0;
};

// map_report — a sink that keeps the drone's path and, at the end of the run, saves the
// map (map_server PGM + YAML), renders it as PNG with the site and path, and scores it
// against the simulator's ground truth (board key "ground_truth") when there is one.
//   inputs:  update (GridUpdate; on the grid's thread), site (Site, optional)
//   params:  out_dir (directory for map.yaml/map.pgm/map.png), scale (px per cell),
//            overflown_radius_m (1.5): accuracy is scored over the cells within this
//            distance of the drone's path (the overflown area); unknown counts as unsafe
//   also:    counts ground-truth-unsafe cells inside every patch assess ever chose, and
//            writes sites.csv: every site assess published (time, centre, cost terms, patch
//            cells, and its false-safe cells when there is a ground truth), ≤ 4096 kept;
//            when the truth can judge whole patches (TruthMap::patch_safe, the simulator),
//            also counts the distinct chosen patches that fail the slope/roughness limits
//            or hold an obstacle on the true surface; with the grid's terrain test, reports
//            how many cells with heights are flat, hazards or undecided, and the p50/p90 of
//            their height sigma (why a map stays unknown: too noisy to decide 5 cm)
class MapReportStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    std::string out_dir = "out/landing";
    int scale = 4;
    double overflown_radius_m = 1.5;
  };
  MapReportStage() { update.set_needs_producer_thread(); }
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;
  engine::Input<GridUpdate> update{this, "update"};
  engine::Input<Site> site{this, "site", engine::PortRequirement::kOptional};

  bool scored() const { return scored_; }
  // The map and the drone's path, for tools that redraw the picture after the run.
  const kernels::GridMap* map() const { return map_; }
  const std::vector<Eigen::Vector2d>& path() const { return path_; }
  int scale() const { return static_cast<int>(config_.scale); }
  const kernels::MapScore& score() const { return score_; }
  std::int64_t false_safe_in_patch() const { return false_safe_in_patch_; }
  std::int64_t unsafe_patches_judged_whole() const { return unsafe_patches_; }
  std::int64_t distinct_patches() const { return distinct_patches_; }

 private:
  // At stop: the accuracy and the false-safe cells of each chosen site (needs truth_).
  void score_against_truth(std::vector<std::int64_t>* false_safe_per_site);
  // At stop: how the terrain layer judged the cells it has heights for.
  void summarize_terrain();
  struct TerrainSummary {
    bool enabled = false;
    std::int64_t with_height = 0, flat = 0, hazard = 0, unknown = 0;
    double sigma_p50_m = 0, sigma_p90_m = 0;
  };
  TerrainSummary terrain_;
  Status write_sites_csv(const std::string& path,
                         const std::vector<std::int64_t>& false_safe_per_site) const;

  Config config_;
  const kernels::GridMap* map_ = nullptr;
  std::shared_ptr<const TruthMap> truth_;
  std::vector<Eigen::Vector2d> path_;
  struct ChosenSite {
    TimeNs stamp_ns = 0;
    kernels::LandingSite site;
  };
  std::vector<ChosenSite> chosen_sites_;
  kernels::LandingSite site_;
  Eigen::Vector3d drone_W_ = Eigen::Vector3d::Zero();
  kernels::MapScore score_;
  bool scored_ = false;
  std::string not_scored_;  // why a ground truth on the board was not scored
  std::int64_t false_safe_in_patch_ = -1;
  // Distinct chosen patches, and those that fail judged whole (TruthMap::patch_safe); -1 when
  // the truth cannot judge patches (recorded datasets).
  std::int64_t distinct_patches_ = -1, unsafe_patches_ = -1;
  std::string files_, error_;
};

// plan — when the mission ends (the stream stops), plans the paper's landing: a min-snap
// approach to a point above the latest site, then a vertical descent.
//   inputs:  site (Site)
//   params:  cruise_height_m (2.0), max_speed_mps (1.5), max_accel_mps2 (1.0),
//            descent_speed_mps (0.3)
//   report:  the plan's duration, hover point and whether the limits were met
class PlanStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    double cruise_height_m = 2.0;
    double max_speed_mps = 1.5;
    double max_accel_mps2 = 1.0;
    double descent_speed_mps = 0.3;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;
  engine::Input<Site> site{this, "site"};
  const kernels::LandingPlan& plan() const { return plan_; }
  bool planned() const { return planned_; }

 private:
  Config config_;
  Site latest_;
  bool have_site_ = false;
  kernels::LandingPlan plan_;
  bool planned_ = false;
  std::string error_;
};

}  // namespace alight::stages
