// The messages of the landing pipeline, and their digests for deterministic replay.
//
//   driver ─Frame─▶ segment ─Labels─┐
//      └──Frame─▶ disparity ─Disparity─▶ cloud ─Cloud(safe)─▶ voxel ▶ outliers ▶ mls ▶ planes
//                                           ├──Cloud(unsafe)─────────────────────────▶ planes
//                                           └──Cloud(raw, σ)─▶ veto ─Heights─┐
//   planes ─Evidence─────────────────────────────────────────────▶ grid ◀────┘
//   grid ─GridUpdate─▶ assess ─Site─▶ plan / sinks
//
// Blackboard keys (static data published at start by the driver):
//   "rig"           RigCalibration of the camera rig
//   "ground_truth"  drivers::GroundTruthMap (simulated datasets only)
#pragma once

#include <opencv2/core/mat.hpp>
#include <vector>

#include "alight/engine/digest.hpp"
#include "alight/frame.hpp"
#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/point_cloud.hpp"
#include "alight/types.hpp"

namespace alight {

inline constexpr const char* kBoardRig = "rig";
inline constexpr const char* kBoardGroundTruth = "ground_truth";

// Per-pixel SemanticClass values at the RGB camera's resolution.
struct Labels {
  cv::Mat labels;  // CV_8UC1
};

struct Disparity {
  cv::Mat disparity;  // CV_16S (pixels x 16, from SGBM) or CV_32F (pixels, depth path)
  Pose pose;          // odometry of the frame, carried for the cloud stage
};

// Points in the left stereo frame S, with the pose that takes them to the world.
struct Cloud {
  kernels::PointCloud points;
  std::vector<float> sigma_m;  // per point depth σ_z (metres); empty unless the producer says
  Pose pose;                   // T_W_B of the frame
};

// One frame's per-cell height evidence in W, for the grid's terrain layer (veto stage).
struct Heights {
  std::vector<kernels::HeightSample> cells;  // capacity reserved at start; n used
  std::int32_t n = 0;
  double cell_size_m = 0.1;
  Pose pose;
};

// Evidence for the grid, in the world frame W: interleaved (x, y) pairs.
struct Evidence {
  std::vector<float> xy_safe;    // 2 n floats
  std::vector<float> z_safe;     // n heights
  std::vector<float> xy_unsafe;  // 2 m floats
  std::int32_t n_safe = 0, n_unsafe = 0;
  std::int32_t planes_accepted = 0, planes_rejected = 0;
  Pose pose;
};

// What one frame changed in the map. `map` points into the grid stage: read it only on the
// grid's thread (the input port enforces that).
// The map after one update. `map` is the grid stage's live map, not a copy: a reader may use it
// only inside its process() on the grid's thread, where no update can run at the same time.
// Inputs that read it declare set_needs_producer_thread(), and the graph refuses a layout that
// puts them on another thread (test/stages/test_map_contract.cpp).
struct GridUpdate {
  kernels::GridDelta delta;
  const kernels::GridMap* map = nullptr;
  Pose pose;
};

// The ground-truth safe map of a simulated world, on the landing grid's cells: cell
// (ix0 + c, iy0 + rows - 1 - r) is at row r, column c (north up), 1 = safe.
struct TruthMap {
  double cell_m = 0.1;
  double max_slope_deg = 15.0;  // the limits the truth was judged with
  double max_roughness_m = 0.05;
  std::int32_t ix0 = 0, iy0 = 0, cols = 0, rows = 0;
  std::vector<std::uint8_t> safe;
  // When the world itself is known (the simulator): judges a whole patch [x0, x1) × [y0, y1)
  // in W on the true surface, with one plane and this truth's limits
  // (drivers::Simulator::judge_patch). Empty for recorded datasets. Not for the hot path.
  std::function<bool(double x0_m, double y0_m, double x1_m, double y1_m)> patch_safe;
  // When the world itself is known: the same truth judged in other cells and limits (a grid
  // configured with its own cell_size_m, max_slope_deg, max_roughness_m is scored against the
  // truth of its own definition of safe). Empty for recorded datasets, whose truth is fixed.
  std::function<std::shared_ptr<const TruthMap>(double cell_m, double max_slope_deg,
                                                double max_roughness_m)>
      remake;
  bool safe_at_cell(std::int32_t ix, std::int32_t iy) const {
    const std::int32_t c = ix - ix0, r = iy0 + rows - 1 - iy;
    return c >= 0 && r >= 0 && c < cols && r < rows && safe[static_cast<std::size_t>(r) * cols + c];
  }
};

struct Site {
  kernels::LandingSite site;
  Eigen::Vector3d drone_W = Eigen::Vector3d::Zero();
};

// Digests: the contents that define each message, for deterministic-replay comparison.
inline void hash_mat(engine::Hasher& h, const cv::Mat& m) {
  h.pod(m.rows);
  h.pod(m.cols);
  h.pod(m.type());
  for (int r = 0; r < m.rows; ++r) h.bytes(m.ptr(r), m.cols * m.elemSize());
}
inline void hash_pose(engine::Hasher& h, const Pose& p) {
  h.pod(p.stamp_ns);
  h.bytes(p.T_W_B.matrix().data(), sizeof(double) * 16);
}
inline void hash_value(engine::Hasher& h, const Frame& f) {
  h.pod(f.seq);
  h.pod(f.stamp_ns);
  hash_mat(h, f.left);
  hash_mat(h, f.right);
  hash_mat(h, f.rgb);
  hash_mat(h, f.depth);
  hash_mat(h, f.labels);
  hash_pose(h, f.pose);
}
inline void hash_value(engine::Hasher& h, const Labels& l) {
  hash_mat(h, l.labels);
}
inline void hash_value(engine::Hasher& h, const Disparity& d) {
  hash_mat(h, d.disparity);
  hash_pose(h, d.pose);
}
inline void hash_value(engine::Hasher& h, const Cloud& c) {
  const std::size_t n = c.points.size();
  h.pod(n);
  h.bytes(c.points.x.data(), n * sizeof(float));
  h.bytes(c.points.y.data(), n * sizeof(float));
  h.bytes(c.points.z.data(), n * sizeof(float));
  h.pod(c.sigma_m.size());
  h.bytes(c.sigma_m.data(), c.sigma_m.size() * sizeof(float));
  hash_pose(h, c.pose);
}
inline void hash_value(engine::Hasher& h, const Heights& m) {
  h.pod(m.n);
  h.pod(m.cell_size_m);
  for (std::int32_t i = 0; i < m.n; ++i) {
    const kernels::HeightSample& c = m.cells[i];
    h.pod(c.x);
    h.pod(c.y);
    h.pod(c.mean_m);
    h.pod(c.var_m2);
    h.pod(c.top_m);
    h.pod(c.bottom_m);
  }
  hash_pose(h, m.pose);
}
inline void hash_value(engine::Hasher& h, const Evidence& e) {
  h.pod(e.n_safe);
  h.pod(e.n_unsafe);
  h.bytes(e.xy_safe.data(), sizeof(float) * 2 * e.n_safe);
  h.bytes(e.z_safe.data(), sizeof(float) * e.n_safe);
  h.bytes(e.xy_unsafe.data(), sizeof(float) * 2 * e.n_unsafe);
  h.pod(e.planes_accepted);
  h.pod(e.planes_rejected);
  hash_pose(h, e.pose);
}
// Covers the cells the update changed, as the map holds them after it: semantic log-odds,
// height, terrain verdict and fused elevation of every cell in the changed box.
inline void hash_value(engine::Hasher& h, const GridUpdate& g) {
  h.pod(g.delta.frame);
  h.pod(g.delta.changed_cells);
  h.pod(g.delta.box);
  hash_pose(h, g.pose);
  if (!g.map || g.delta.box.empty()) return;
  for (std::int32_t y = g.delta.box.min_y; y <= g.delta.box.max_y; ++y)
    for (std::int32_t x = g.delta.box.min_x; x <= g.delta.box.max_x; ++x) {
      h.pod(g.map->logodds_q(x, y));
      const double z = g.map->height_m(x, y);
      h.pod(z);
      h.pod(g.map->terrain(x, y));
      kernels::GridMap::Elevation e{};
      if (g.map->elevation(x, y, &e)) h.pod(e);
    }
}
inline void hash_value(engine::Hasher& h, const Site& s) {
  h.pod(s.site.found);
  h.bytes(s.site.position_W.data(), sizeof(double) * 3);
  h.pod(s.site.cost);
}

}  // namespace alight
