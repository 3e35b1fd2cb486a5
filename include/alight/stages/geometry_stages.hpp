// Geometric filtering of the safe points (paper §Geometric Information): voxel-grid
// downsampling, statistical outlier removal, MLS smoothing, and RANSAC planes in the world
// frame with slope and roughness limits. Thin adapters over stages/kernels.
#pragma once

#include "alight/engine/reporter.hpp"
#include "alight/engine/stage.hpp"
#include "alight/kernels/height_binner.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"
#include "alight/messages.hpp"

namespace alight::stages {

// Capacity of every cloud message and kernel buffer (points per frame).
inline constexpr std::size_t kMaxCloudPoints = 1 << 18;
// Cells of one frame's height evidence (a 0.1 m grid: 655 m² of ground in view).
inline constexpr std::int32_t kMaxHeightCells = 1 << 16;
// Board key: the veto stage's cell size, which the grid checks against its own.
inline constexpr const char* kBoardHeightsCell = "heights_cell_size_m";

// What the voxel, outliers and mls stages share: one Cloud in, one Cloud out through a
// kernel with run(in, out), the frame's pose carried over, and pooled clouds reserved in
// start() for kMaxCloudPoints with every field a kernel may copy from its input.
template <class Kernel>
class CloudFilterStage : public engine::Stage {
 public:
  Status start(engine::StartContext&) override {
    out.set_slot_init([](Cloud& c) {
      c.points.has_label = true;  // reserve the label field too; kernels set the flags
      c.points.reserve(kMaxCloudPoints);
      c.points.has_label = false;
    });
    return Status::ok();
  }
  Status process(engine::Context& ctx) override { return filter(ctx); }

  engine::Input<Cloud> in{this, "in"};
  engine::Output<Cloud> out{this, "out"};

 protected:
  Status filter(engine::Context& ctx) {
    auto m = out.acquire();
    if (!m)
      return Status::make(StatusCode::kResourceExhausted, "%s: pool exhausted",
                          ctx.node_name().c_str());
    const Cloud& c = in.get();
    ALIGHT_RETURN_IF_ERROR(kernel_.run(c.points, m->points));
    m->pose = c.pose;
    out.publish(std::move(m));
    return Status::ok();
  }
  Kernel kernel_;
};

// voxel — centroid per occupied voxel.
//   inputs: in (Cloud)  outputs: out (Cloud)
//   params: leaf_size_m (0.1, the paper's), min_points_per_voxel (1)
//   example: {name: voxel, stage: voxel, params: {leaf_size_m: 0.1}}
class VoxelStage final : public CloudFilterStage<kernels::VoxelGrid> {
 public:
  struct Config {
    double leaf_size_m = 0.1;
    int min_points_per_voxel = 1;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
};

// outliers — statistical outlier removal: drops points whose mean distance to their
// mean_k nearest neighbours exceeds the global mean + stddev_mul·σ.
//   inputs: in (Cloud)  outputs: out (Cloud)
//   params: mean_k (10), stddev_mul (1.0)
//   sparse frames: with mean_k finite points or fewer nothing can be judged, so nothing is
//   kept: the frame passes on empty (it still reaches the map) and is counted
//   (sparse_frames(); a camera just above the ground, or seeing only sky)
class OutliersStage final : public CloudFilterStage<kernels::StatisticalOutlierRemoval> {
 public:
  struct Config {
    int mean_k = 10;
    double stddev_mul = 1.0;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status process(engine::Context& ctx) override;
  std::uint64_t sparse_frames() const { return sparse_frames_; }

 private:
  std::uint64_t sparse_frames_ = 0;
};

// mls — moving least squares smoothing (PCL's SIMPLE projection).
//   inputs: in (Cloud)  outputs: out (Cloud)
//   params: search_radius_m (0.25: a few 0.1 m voxels), polynomial_order (2)
//   degrade: passes points through unsmoothed when the node is told to degrade
class MlsStage final : public CloudFilterStage<kernels::MovingLeastSquares> {
 public:
  struct Config {
    double search_radius_m = 0.25;
    int polynomial_order = 2;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status process(engine::Context& ctx) override;
  bool can_degrade() const override { return true; }
};

// veto — the geometric evidence that the network cannot overrule: every stereo point of the
// frame, whatever its class and BEFORE any smoothing (voxel and MLS would erase a kerb or a
// 10 cm object), binned into the grid's cells in W with the uncertainty it carries from the
// rig (kernels::HeightBinner: weighted mean height and its variance, bounds on the cell's top
// and bottom). The grid fuses these over frames and judges slope, roughness and steps at the
// drone's footprint scale (GridMap terrain).
//   inputs:  raw (Cloud in S with sigma_m, the cloud stage's raw output)
//   outputs: heights (Heights in W)
//   params:  cell_size_m (0.1, must equal the grid's), max_height_sigma_m (0.25),
//            points_per_measurement (12.25 = 7² / 2²: the matcher's 7 px block over the cloud's
//            2 px stride), confidence_sigmas (3)
//   memory:  kMaxHeightCells samples per pooled message + the binner's 2.6 MiB of scratch
//   report:  points binned, too uncertain, cells overflowed, and the frames' noise scale
//            (observed / modelled point scatter; > 1 means the matcher is noisier than
//            cloud.disparity_sigma_px says, and the map less certain)
//   publishes on the board: "heights_cell_size_m"
//   example: {name: veto, stage: veto, params: {cell_size_m: 0.1}}
class VetoStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    double cell_size_m = 0.1;
    double max_height_sigma_m = 0.25;
    double points_per_measurement = 12.25;
    double confidence_sigmas = 3.0;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  engine::Input<Cloud> raw{this, "raw"};
  engine::Output<Heights> heights{this, "heights"};
  const kernels::HeightBinnerStats& stats() const { return stats_; }
  std::string report_text() const override;
  std::string report_json() const override;

 private:
  Config config_;
  kernels::HeightBinner binner_;
  kernels::HeightBinnerStats stats_;
  Transform T_B_S_ = Transform::Identity();
};

// planes — moves the points into the world frame (T_W_B · T_B_S) and extracts planes. A
// plane is landable if it lies within max_slope_deg of horizontal and its inliers span at
// least min_plane_extent_m along both world axes (default 0.5 m, the paper's patch side:
// a box top or a step smaller than the patch cannot hold the drone). A safe point is an
// inlier (within distance_threshold_m) of a landable plane; an inlier of a plane that is not
// landable, and every unsafe-class point, is unsafe evidence. A point on no plane is unsafe
// evidence too (the paper's rule), unless off_plane_unsafe is false: then it is no evidence,
// for graphs whose grid judges terrain from the veto stage's raw heights.
//   inputs:  safe (Cloud in S), unsafe (Cloud in S)
//   outputs: evidence (Evidence in W)
//   params:  max_slope_deg (15), distance_threshold_m (0.05), min_plane_extent_m (0.5),
//            max_planes (3, at most 64), min_inliers (10), max_iterations (200), seed,
//            off_plane_unsafe (true)
class PlanesStage final : public engine::Stage {
 public:
  static constexpr std::size_t kMaxPlanes = 64;
  struct Config {
    double max_slope_deg = 15.0;
    double distance_threshold_m = 0.05;
    double min_plane_extent_m = 0.5;
    int max_planes = 3;
    int min_inliers = 10;
    int max_iterations = 200;
    std::int64_t seed = 7;
    bool off_plane_unsafe = true;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  engine::Input<Cloud> safe{this, "safe"};
  engine::Input<Cloud> unsafe{this, "unsafe"};
  engine::Output<Evidence> evidence{this, "evidence"};

  // The stage's decision for one frame, without the graph (process() calls it; tests too):
  // fills *e, whose arrays must hold kMaxCloudPoints points (the pool's slot size). Uses
  // T_B_S from start(), or identity before it.
  Status classify(const Cloud& s, const Cloud& u, Evidence* e);

 private:
  Config config_;
  kernels::RansacPlanes ransac_;
  kernels::PointCloud world_;
  Transform T_B_S_ = Transform::Identity();
};

}  // namespace alight::stages
