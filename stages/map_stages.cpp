#include "alight/stages/map_stages.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "alight/kernels/grid_io.hpp"
#include "alight/stages/geometry_stages.hpp"
#include "alight/vision/map_image.hpp"

namespace alight::stages {

using engine::ParamTable;

namespace {
constexpr std::size_t kMaxPathPoints = 1 << 16;
constexpr std::size_t kMaxChosenSites = 1 << 12;

std::string site_json(const kernels::LandingSite& s) {
  if (!s.found) return "null";
  char buf[400];
  std::snprintf(buf, sizeof(buf),
                "{\"x_m\": %.3f, \"y_m\": %.3f, \"z_m\": %.3f, \"cost\": %.5f, \"j_d_m\": %.3f, "
                "\"j_un_m\": %.3f, \"centre_cell\": [%d, %d]}",
                s.position_W.x(), s.position_W.y(), s.position_W.z(), s.cost, s.j_d_m, s.j_un_m,
                s.centre.x, s.centre.y);
  return buf;
}
}  // namespace

// --- grid ------------------------------------------------------------------------------

void GridStage::declare(ParamTable<Config>& t) {
  t.add("cell_size_m", &Config::cell_size_m, "m", "cell edge", 0.01, 10);
  t.add("max_tiles", &Config::max_tiles, "tiles", "64x64-cell tiles reserved at start", 1, 1 << 22);
  t.add("p_hit", &Config::p_hit, "", "p(safe) after one safe observation", 0.5, 1);
  t.add("p_miss", &Config::p_miss, "", "p(safe) after one unsafe observation", 0, 0.5);
  t.add("p_clamp_min", &Config::p_clamp_min, "", "lower clamp of p(safe)", 0, 0.5);
  t.add("p_clamp_max", &Config::p_clamp_max, "", "upper clamp of p(safe)", 0.5, 1);
  t.add("p_safe_threshold", &Config::p_safe_threshold, "", "a cell is safe from this p", 0.5, 1);
  t.add("height_blend", &Config::height_blend, "",
        "weight of a frame's mean height in a cell's height (terrain off)", 0.001, 1);
  t.add("terrain", &Config::terrain,
        "judge slope, roughness and steps on the fused heights (off: log-odds alone)");
  t.add("footprint_radius_cells", &Config::footprint_radius_cells, "cells",
        "terrain window half-width: (2r+1)^2 cells around each cell", 0, 8);
  t.add("slope_radius_cells", &Config::slope_radius_cells, "cells",
        "half-width of the window on which a flat verdict certifies the slope", 0, 8);
  t.add("max_slope_deg", &Config::max_slope_deg, "deg", "steepest landable surface", 0.1, 89);
  t.add("max_roughness_m", &Config::max_roughness_m, "m",
        "farthest a landable surface may lie from its footprint plane", 1e-3, 10);
  t.add("confidence_sigmas", &Config::confidence_sigmas, "sigma",
        "margin of a flat terrain verdict, in standard deviations", 0, 10);
  t.add("hazard_sigmas", &Config::hazard_sigmas, "sigma",
        "margin of a hazard terrain verdict, in standard deviations", 0, 10);
  t.add("gate_sigmas", &Config::gate_sigmas, "sigma",
        "a height this far from the fused one replaces it (the scene changed)", 0.1, 100);
  t.add("min_sigma_m", &Config::min_sigma_m, "m", "floor of a fused height's sigma", 1e-4, 1);
}
Status GridStage::configure(const Config& c) {
  kernels::GridMap::Config g;
  g.cell_size_m = c.cell_size_m;
  g.max_tiles = c.max_tiles;
  g.p_hit = c.p_hit;
  g.p_miss = c.p_miss;
  g.p_clamp_min = c.p_clamp_min;
  g.p_clamp_max = c.p_clamp_max;
  g.p_safe_threshold = c.p_safe_threshold;
  g.height_blend = c.height_blend;
  g.max_points_per_frame = static_cast<std::int32_t>(2 * (1 << 18));
  g.terrain.enabled = c.terrain;
  g.terrain.footprint_radius_cells = c.footprint_radius_cells;
  g.terrain.slope_radius_cells = c.slope_radius_cells;
  g.terrain.max_slope_deg = c.max_slope_deg;
  g.terrain.max_roughness_m = c.max_roughness_m;
  g.terrain.confidence_sigmas = c.confidence_sigmas;
  g.terrain.hazard_sigmas = c.hazard_sigmas;
  g.terrain.gate_sigmas = c.gate_sigmas;
  g.terrain.min_sigma_m = c.min_sigma_m;
  return map_->configure(g);
}
Status GridStage::start(engine::StartContext& sc) {
  // The veto stage bins heights into cells of its own cell_size_m: they must be the grid's.
  const auto veto_cell = sc.board().get<double>(kBoardHeightsCell);
  if (veto_cell && std::fabs(*veto_cell - map_->config().cell_size_m) > 1e-9)
    return Status::make(StatusCode::kInvalidArgument,
                        "grid: cell_size_m = %g but the veto stage bins heights into %g m cells "
                        "(set veto.cell_size_m to the grid's)",
                        map_->config().cell_size_m, *veto_cell);
  sc.board().put<kernels::GridMap>("grid_map", map_);
  return Status::ok();
}
Status GridStage::process(engine::Context&) {
  auto u = update.acquire();
  if (!u) return Status(StatusCode::kResourceExhausted, "grid: pool exhausted");
  const Evidence& e = evidence.get();
  ALIGHT_RETURN_IF_ERROR(map_->update(e.xy_safe.data(), e.n_safe, e.xy_unsafe.data(), e.n_unsafe,
                                      &u->delta, e.z_safe.data()));
  const Heights& h = heights.get();
  if (std::fabs(h.cell_size_m - map_->config().cell_size_m) > 1e-9)
    return Status::make(StatusCode::kInvalidArgument,
                        "grid: heights binned into %g m cells, the grid's are %g m", h.cell_size_m,
                        map_->config().cell_size_m);
  ALIGHT_RETURN_IF_ERROR(map_->fuse_heights(h.cells.data(), h.n, &u->delta));
  u->map = map_.get();
  u->pose = e.pose;
  update.publish(std::move(u));
  return Status::ok();
}

// --- assess ----------------------------------------------------------------------------

void AssessStage::declare(ParamTable<Config>& t) {
  t.add("drone_diameter_m", &Config::drone_diameter_m, "m", "vehicle diameter", 0.01, 100);
  t.add("patch_scale", &Config::patch_scale, "", "patch side / drone diameter", 1, 100);
  t.add("alpha", &Config::alpha, "", "weight of the distance to the drone", 0, 1);
  t.add("beta", &Config::beta, "", "weight of 1 / distance to the nearest unsafe cell", 0, 1);
  t.add("gamma_energy", &Config::gamma_energy, "", "weight of the 3D distance (battery)", 0, 1);
  t.add("j_un_cap_m", &Config::j_un_cap_m, "m", "J_un saturates here", 0.1, 100);
  t.add("min_clearance_m", &Config::min_clearance_m, "m",
        "a site's least distance to an unsafe or unknown cell (0 = the patch alone)", 0, 100);
}
Status AssessStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}
Status AssessStage::start(engine::StartContext& sc) {
  std::shared_ptr<const kernels::GridMap> map;
  ALIGHT_RETURN_IF_ERROR(sc.board().require("grid_map", "the grid stage", &map));
  kernels::Assessor::Config a;
  a.drone_diameter_m = config_.drone_diameter_m;
  a.patch_scale = config_.patch_scale;
  a.alpha = config_.alpha;
  a.beta = config_.beta;
  a.gamma_energy = config_.gamma_energy;
  a.j_un_cap_m = config_.j_un_cap_m;
  a.min_clearance_m = config_.min_clearance_m;
  return assessor_.configure(map.get(), a);
}
Status AssessStage::process(engine::Context&) {
  const GridUpdate& g = update.get();
  assessor_.apply(g.delta);
  drone_W_ = g.pose.T_W_B.translation();
  const kernels::LandingSite s = assessor_.best(drone_W_);
  const bool changed =
      s.found != best_.found || (s.found && (s.centre.x != best_.centre.x ||
                                             s.centre.y != best_.centre.y || s.cost != best_.cost));
  best_ = s;
  if (!changed) return Status::ok();
  ++changes_;
  auto m = site.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "assess: pool exhausted");
  m->site = s;
  m->drone_W = drone_W_;
  site.publish(std::move(m));
  return Status::ok();
}
std::string AssessStage::report_text() const {
  char buf[400];
  if (!best_.found)
    std::snprintf(buf, sizeof(buf), "landing site: none yet (no %d x %d patch of safe cells)\n",
                  assessor_.patch_cells(), assessor_.patch_cells());
  else
    std::snprintf(buf, sizeof(buf),
                  "landing site: (%.2f, %.2f, %.2f) m, J = %.4f = %.2f x J_d %.2f m + %.2f / J_un "
                  "%.2f m; drone at (%.2f, %.2f, %.2f); %llu site changes\n",
                  best_.position_W.x(), best_.position_W.y(), best_.position_W.z(), best_.cost,
                  config_.alpha, best_.j_d_m, config_.beta, best_.j_un_m, drone_W_.x(),
                  drone_W_.y(), drone_W_.z(), static_cast<unsigned long long>(changes_));
  return buf;
}
std::string AssessStage::report_json() const {
  std::ostringstream os;
  os << "{\"site\": " << site_json(best_) << ", \"changes\": " << changes_
     << ", \"alpha\": " << config_.alpha << ", \"beta\": " << config_.beta
     << ", \"patch_cells\": " << assessor_.patch_cells() << "}";
  return os.str();
}

// --- map_report ------------------------------------------------------------------------

void MapReportStage::declare(ParamTable<Config>& t) {
  t.add("out_dir", &Config::out_dir, "where map.yaml, map.pgm and map.png are written");
  t.add("scale", &Config::scale, "px", "image pixels per cell", 1, 64);
  t.add("overflown_radius_m", &Config::overflown_radius_m, "m",
        "cells this close to the path are scored", 0.05, 100);
}
Status MapReportStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}
Status MapReportStage::start(engine::StartContext& sc) {
  std::shared_ptr<const kernels::GridMap> map;
  ALIGHT_RETURN_IF_ERROR(sc.board().require("grid_map", "the grid stage", &map));
  map_ = map.get();
  truth_ = sc.board().get<TruthMap>(kBoardGroundTruth);
  if (truth_) {
    // Score the grid against the truth of its own cells and its own definition of safe.
    const kernels::GridMap::Config& g = map_->config();
    const bool same_cells = std::fabs(truth_->cell_m - g.cell_size_m) < 1e-9;
    const bool same_limits = std::fabs(truth_->max_slope_deg - g.terrain.max_slope_deg) < 1e-9 &&
                             std::fabs(truth_->max_roughness_m - g.terrain.max_roughness_m) < 1e-9;
    if ((!same_cells || !same_limits) && truth_->remake) {
      truth_ = truth_->remake(g.cell_size_m, g.terrain.max_slope_deg, g.terrain.max_roughness_m);
    } else if (!same_cells) {
      // A recorded truth cannot be re-judged; scoring it cell by cell would mean nothing.
      std::fprintf(stderr,
                   "map_report: the ground truth is in %g m cells, the grid's are %g m: the map "
                   "is not scored (set grid.cell_size_m to %g to score it)\n",
                   truth_->cell_m, g.cell_size_m, truth_->cell_m);
      not_scored_ = "the ground truth's cells differ from the grid's";
      truth_.reset();
    }
  }
  std::error_code ec;
  std::filesystem::create_directories(config_.out_dir, ec);
  if (ec)
    return Status::make(StatusCode::kInvalidArgument, "out_dir %s: %s", config_.out_dir.c_str(),
                        ec.message().c_str());
  path_.reserve(kMaxPathPoints);
  chosen_sites_.reserve(kMaxChosenSites);
  return Status::ok();
}
Status MapReportStage::process(engine::Context&) {
  const Eigen::Vector3d p = update.get().pose.T_W_B.translation();
  drone_W_ = p;
  if (path_.size() < path_.capacity()) path_.emplace_back(p.x(), p.y());
  if (site.has()) {
    site_ = site.get().site;
    if (site_.found && chosen_sites_.size() < chosen_sites_.capacity())
      chosen_sites_.push_back({update.get().pose.stamp_ns, site_});
  }
  return Status::ok();
}
void MapReportStage::stop() {
  summarize_terrain();
  // Off the hot path: the run is over.
  namespace fs = std::filesystem;
  const std::string yaml = (fs::path(config_.out_dir) / "map.yaml").string();
  const std::string png = (fs::path(config_.out_dir) / "map.png").string();
  Status s = kernels::save_map(*map_, yaml);
  if (!s.is_ok()) error_ = s.message();
  vision::MapImageOptions o;
  o.scale = config_.scale;
  o.site = &site_;
  o.path_W = &path_;
  o.drone_W = &drone_W_;
  const cv::Mat img = vision::render_map_image(*map_, o);
  if (!img.empty() && !cv::imwrite(png, img)) error_ = png + ": cannot write";
  files_ = yaml + ", " + png;
  std::vector<std::int64_t> false_safe(chosen_sites_.size(), -1);  // -1: no ground truth
  if (truth_) score_against_truth(&false_safe);
  const std::string sites = (fs::path(config_.out_dir) / "sites.csv").string();
  s = write_sites_csv(sites, false_safe);
  if (!s.is_ok()) error_ = s.message();
  files_ += ", " + sites;
}
void MapReportStage::score_against_truth(std::vector<std::int64_t>* false_safe) {
  // The overflown area: truth cells within overflown_radius_m of the path.
  const TruthMap& t = *truth_;
  std::vector<std::uint8_t> mask(t.safe.size(), 0);
  const double r = config_.overflown_radius_m;
  const int rc = static_cast<int>(std::ceil(r / t.cell_m));
  for (const auto& q : path_) {
    const int cx = static_cast<int>(std::floor(q.x() / t.cell_m));
    const int cy = static_cast<int>(std::floor(q.y() / t.cell_m));
    for (int y = cy - rc; y <= cy + rc; ++y)
      for (int x = cx - rc; x <= cx + rc; ++x) {
        const double dx = (x + 0.5) * t.cell_m - q.x(), dy = (y + 0.5) * t.cell_m - q.y();
        if (dx * dx + dy * dy > r * r) continue;
        const int c = x - t.ix0, row = t.iy0 + t.rows - 1 - y;
        if (c >= 0 && row >= 0 && c < t.cols && row < t.rows) mask[row * t.cols + c] = 1;
      }
  }
  score_ = kernels::score_map(*map_, t.safe.data(), t.ix0, t.iy0, t.cols, t.rows, mask.data());
  scored_ = true;
  false_safe_in_patch_ = 0;
  for (std::size_t i = 0; i < chosen_sites_.size(); ++i) {
    const kernels::CellBox& b = chosen_sites_[i].site.patch;
    std::int64_t& n = (*false_safe)[i];
    n = 0;
    for (int y = b.min_y; y <= b.max_y; ++y)
      for (int x = b.min_x; x <= b.max_x; ++x) n += t.safe_at_cell(x, y) ? 0 : 1;
    false_safe_in_patch_ += n;
  }
  // The same patches judged whole on the true surface, each distinct patch once.
  unsafe_patches_ = distinct_patches_ = -1;
  if (t.patch_safe) {
    const double cell = map_->config().cell_size_m;  // the patches are grid cells
    std::vector<kernels::CellBox> seen;
    for (const auto& c : chosen_sites_) {
      const kernels::CellBox& b = c.site.patch;
      if (std::find(seen.begin(), seen.end(), b) != seen.end()) continue;
      seen.push_back(b);
    }
    distinct_patches_ = static_cast<std::int64_t>(seen.size());
    unsafe_patches_ = 0;
    for (const kernels::CellBox& b : seen)
      unsafe_patches_ +=
          t.patch_safe(b.min_x * cell, b.min_y * cell, (b.max_x + 1) * cell, (b.max_y + 1) * cell)
              ? 0
              : 1;
  }
}
void MapReportStage::summarize_terrain() {
  terrain_ = TerrainSummary{};
  if (!map_->terrain_enabled()) return;
  terrain_.enabled = true;
  std::vector<float> sigma;
  for (std::int32_t slot = 0; slot < map_->num_tiles(); ++slot) {
    const std::int32_t x0 = map_->tile_x(slot) * kernels::GridMap::kTileSide;
    const std::int32_t y0 = map_->tile_y(slot) * kernels::GridMap::kTileSide;
    for (int ly = 0; ly < kernels::GridMap::kTileSide; ++ly)
      for (int lx = 0; lx < kernels::GridMap::kTileSide; ++lx) {
        kernels::GridMap::Elevation e;
        if (!map_->elevation(x0 + lx, y0 + ly, &e)) continue;
        ++terrain_.with_height;
        switch (map_->terrain(x0 + lx, y0 + ly)) {
          case kernels::Terrain::kFlat:
            ++terrain_.flat;
            break;
          case kernels::Terrain::kHazard:
            ++terrain_.hazard;
            break;
          case kernels::Terrain::kUnknown:
            ++terrain_.unknown;
            break;
        }
        sigma.push_back(std::sqrt(e.var_m2));
      }
  }
  if (sigma.empty()) return;
  std::sort(sigma.begin(), sigma.end());
  terrain_.sigma_p50_m = sigma[sigma.size() / 2];
  terrain_.sigma_p90_m = sigma[(sigma.size() - 1) * 9 / 10];
}

Status MapReportStage::write_sites_csv(const std::string& path,
                                       const std::vector<std::int64_t>& false_safe) const {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::make(StatusCode::kNotFound, "%s: cannot write", path.c_str());
  std::fprintf(f,
               "stamp_ns,x_m,y_m,z_m,cost,j_d_m,j_un_m,patch_min_x,patch_min_y,patch_max_x,"
               "patch_max_y,false_safe_cells\n");
  for (std::size_t i = 0; i < chosen_sites_.size(); ++i) {
    const ChosenSite& c = chosen_sites_[i];
    const kernels::LandingSite& s = c.site;
    std::fprintf(f, "%lld,%.3f,%.3f,%.3f,%.6f,%.4f,%.4f,%d,%d,%d,%d,",
                 static_cast<long long>(c.stamp_ns), s.position_W.x(), s.position_W.y(),
                 s.position_W.z(), s.cost, s.j_d_m, s.j_un_m, s.patch.min_x, s.patch.min_y,
                 s.patch.max_x, s.patch.max_y);
    if (false_safe[i] >= 0) std::fprintf(f, "%lld", static_cast<long long>(false_safe[i]));
    std::fputc('\n', f);
  }
  const bool ok = std::ferror(f) == 0;
  if (std::fclose(f) != 0 || !ok)
    return Status::make(StatusCode::kDataLoss, "%s: write failed", path.c_str());
  return Status::ok();
}
std::string MapReportStage::report_text() const {
  std::ostringstream os;
  os << "map: " << files_ << (error_.empty() ? "" : " (error: " + error_ + ")") << "\n";
  if (scored_) {
    char buf[400];
    std::snprintf(buf, sizeof(buf),
                  "map accuracy vs ground truth: %.2f%% over %lld overflown cells (TP %lld, TN "
                  "%lld, FP %lld, FN %lld, %lld unknown); safe precision %.2f%%; false-safe cells "
                  "in chosen patches: %lld of %zu patches\n",
                  100 * score_.accuracy, static_cast<long long>(score_.evaluated),
                  static_cast<long long>(score_.tp), static_cast<long long>(score_.tn),
                  static_cast<long long>(score_.fp), static_cast<long long>(score_.fn),
                  static_cast<long long>(score_.unknown), 100 * score_.precision_safe,
                  static_cast<long long>(false_safe_in_patch_), chosen_sites_.size());
    os << buf;
    if (unsafe_patches_ >= 0)
      os << "chosen patches judged whole on the true surface (slope, roughness, obstacles): "
         << unsafe_patches_ << " unsafe of " << distinct_patches_ << " distinct\n";
  } else if (!not_scored_.empty()) {
    os << "map not scored: " << not_scored_ << "\n";
  }
  if (terrain_.enabled) {
    char buf[400];
    std::snprintf(buf, sizeof(buf),
                  "terrain: %lld cells with heights: %lld flat, %lld hazard, %lld undecided; "
                  "height sigma p50 %.1f cm, p90 %.1f cm; hazard verdicts by test: slope %llu, "
                  "off plane %llu, top %llu, bottom %llu, hole %llu\n",
                  static_cast<long long>(terrain_.with_height),
                  static_cast<long long>(terrain_.flat), static_cast<long long>(terrain_.hazard),
                  static_cast<long long>(terrain_.unknown), 100 * terrain_.sigma_p50_m,
                  100 * terrain_.sigma_p90_m,
                  static_cast<unsigned long long>(map_->hazard_reasons().slope),
                  static_cast<unsigned long long>(map_->hazard_reasons().residual),
                  static_cast<unsigned long long>(map_->hazard_reasons().top),
                  static_cast<unsigned long long>(map_->hazard_reasons().bottom),
                  static_cast<unsigned long long>(map_->hazard_reasons().hole));
    os << buf;
  }
  return os.str();
}
std::string MapReportStage::report_json() const {
  std::ostringstream os;
  os << "{\"files\": \"" << files_ << "\"";
  if (scored_) {
    auto num = [](double v) { return std::isfinite(v) ? std::to_string(v) : std::string("null"); };
    os << ", \"accuracy\": " << num(score_.accuracy)
       << ", \"precision_safe\": " << num(score_.precision_safe)
       << ", \"recall_safe\": " << num(score_.recall_safe)
       << ", \"evaluated\": " << score_.evaluated << ", \"tp\": " << score_.tp
       << ", \"tn\": " << score_.tn << ", \"fp\": " << score_.fp << ", \"fn\": " << score_.fn
       << ", \"unknown\": " << score_.unknown
       << ", \"false_safe_in_chosen_patches\": " << false_safe_in_patch_
       << ", \"chosen_patches\": " << chosen_sites_.size();
    if (unsafe_patches_ >= 0)
      os << ", \"distinct_chosen_patches\": " << distinct_patches_
         << ", \"unsafe_chosen_patches_whole\": " << unsafe_patches_;
  } else if (!not_scored_.empty()) {
    os << ", \"not_scored\": \"" << not_scored_ << "\"";
  }
  if (terrain_.enabled)
    os << ", \"terrain\": {\"cells_with_height\": " << terrain_.with_height
       << ", \"flat\": " << terrain_.flat << ", \"hazard\": " << terrain_.hazard
       << ", \"undecided\": " << terrain_.unknown << ", \"sigma_p50_m\": " << terrain_.sigma_p50_m
       << ", \"sigma_p90_m\": " << terrain_.sigma_p90_m
       << ", \"hazard_by_test\": {\"slope\": " << map_->hazard_reasons().slope
       << ", \"off_plane\": " << map_->hazard_reasons().residual
       << ", \"top\": " << map_->hazard_reasons().top
       << ", \"bottom\": " << map_->hazard_reasons().bottom
       << ", \"hole\": " << map_->hazard_reasons().hole << "}}";
  if (!error_.empty()) os << ", \"error\": \"" << error_ << "\"";
  os << "}";
  return os.str();
}

// --- plan ------------------------------------------------------------------------------

void PlanStage::declare(ParamTable<Config>& t) {
  t.add("cruise_height_m", &Config::cruise_height_m, "m", "hover height above the site", 0.1, 100);
  t.add("max_speed_mps", &Config::max_speed_mps, "m/s", "approach speed limit", 0.05, 50);
  t.add("max_accel_mps2", &Config::max_accel_mps2, "m/s^2", "acceleration limit", 0.05, 50);
  t.add("descent_speed_mps", &Config::descent_speed_mps, "m/s", "peak descent speed", 0.05, 10);
}
Status PlanStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}
Status PlanStage::process(engine::Context&) {
  latest_ = site.get();
  have_site_ = latest_.site.found;
  return Status::ok();
}
void PlanStage::stop() {
  // The mission is over: plan the landing (allocates; not on the hot path).
  if (!have_site_) return;
  kernels::LandingPlanner::Config c;
  c.cruise_height_m = config_.cruise_height_m;
  c.max_speed_mps = config_.max_speed_mps;
  c.max_accel_mps2 = config_.max_accel_mps2;
  c.descent_speed_mps = config_.descent_speed_mps;
  kernels::TrajectoryState start;
  start.position = latest_.drone_W;
  Status s = kernels::plan_landing(c, start, latest_.site.position_W, &plan_);
  planned_ = s.is_ok();
  if (!planned_) error_ = s.message();
}
std::string PlanStage::report_text() const {
  if (!planned_)
    return error_.empty() ? "landing plan: no site to land on\n" : "landing plan: " + error_ + "\n";
  char buf[300];
  std::snprintf(buf, sizeof(buf),
                "landing plan: min-snap approach %.1f s to (%.2f, %.2f, %.2f), descent %.1f s; "
                "limits %s\n",
                plan_.approach.duration_s(), plan_.hover_W.x(), plan_.hover_W.y(),
                plan_.hover_W.z(), plan_.descent.duration_s(),
                plan_.limits_met ? "met" : "NOT met");
  return buf;
}
std::string PlanStage::report_json() const {
  if (!planned_) return "null";
  std::ostringstream os;
  os << "{\"approach_s\": " << plan_.approach.duration_s()
     << ", \"descent_s\": " << plan_.descent.duration_s() << ", \"hover\": [" << plan_.hover_W.x()
     << ", " << plan_.hover_W.y() << ", " << plan_.hover_W.z()
     << "], \"limits_met\": " << (plan_.limits_met ? "true" : "false") << "}";
  return os.str();
}

}  // namespace alight::stages
