// Assessor: finds and scores landing patches on a GridMap, incrementally (paper §Environment
// Assessment).
//
// Datasheet
//   Inputs   a GridMap (read-only, not owned) and the GridDelta of each update; the drone
//            position in W for best().
//   Outputs  LandingSite: the patch with the lowest cost J = α·J_d + β/J_un + γ·E, or none.
//   Patch    side k = ceil(patch_scale · drone_diameter_m / cell_size_m − 1e-6) cells; the
//            defaults 1.85 · 0.27 m = 0.4995 m give k = 5 at 0.1 m. A patch is named by its
//            centre cell c and covers cells [c − k/2, c − k/2 + k) on both axes (integer k/2;
//            for odd k the centre cell's centre is the patch centre).
//   Rule     a patch is a candidate iff every cell is safe (p ≥ 0.95; unknown is never safe),
//            counted in O(1) per patch with a summed-area table of "bad" cells, and its J_un
//            is at least min_clearance_m (0 = no more than the patch itself: the paper's rule).
//            The clearance keeps a touchdown away from what the map calls unsafe or has not
//            seen, whatever α and β trade: a person next to the patch, an unseen edge.
//   Terms    J_d  = 2D distance from the patch centre to the drone [m].
//            J_un = distance from the centre cell to the nearest bad (unsafe or unknown) cell,
//                   centre to centre [m], by an exact Felzenszwalb–Huttenlocher EDT, capped at
//                   j_un_cap_m. "Bad" is the complement of "safe", so every candidate's
//                   J_un is at least (k/2 + 1) cells and β/J_un is finite.
//            E    = 3D distance from the drone to (centre, height of the centre cell or 0);
//                   weight gamma_energy, 0 (off) by default.
//   Layer    one uint16 per grid cell: 0 = not a candidate, else min(EDT², cap²) in cells²
//            (≥ 1). Per tile: the maximum layer value (→ min of β/J_un). Per block of 16 × 16
//            tiles: the maximum over its tiles.
//   Incremental  apply(delta): with C = ceil(cap / cell) and R = max(C, k/2), only centres
//            within R (Chebyshev) of a changed cell can change. Each changed box B is
//            recomputed on the window B ⊕ R, from an EDT and SAT over B ⊕ (R + C) (outside
//            allocated tiles = unknown = bad), which is exact below the cap. Boxes larger than
//            max_chunk_cells per side are processed per changed tile instead. Then the
//            summaries of the tiles under B ⊕ R (and their blocks) are rescanned. The cost
//            depends on the delta's size only, never on the map size.
//   best()   J_d moves with the drone, so nothing is cached across calls: a branch-and-bound
//            over blocks, then tiles, with the lower bound (α + γ)·dist2D(drone, box of
//            centres) + β / max J_un, scanning a tile's cells only when its bound beats the
//            best so far. Ties go to the lower (y, x) centre cell, so the answer is unique.
//            Cost: O(#blocks) (one per 102.4 m × 102.4 m at 0.1 m: ~100 per km²) plus the few
//            tiles near the optimum.
//   Memory   2 B per pool cell (reserved with the grid's max_tiles) + 1 KiB per block +
//            window scratch ≈ 9 B · (max_chunk + 2(R + C))².
//   Reload   when the grid is reconfigured (e.g. load_map), the next call rebuilds the whole
//            assessment (one full recomputation); if its max_tiles or cell size changed,
//            nothing is found until configure() is called again.
//   Threads  not thread-safe. apply() and best() do not allocate, lock or throw.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "alight/kernels/distance_transform.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

struct LandingSite {
  bool found = false;
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();  // patch centre; z = centre height or 0
  double cost = 0.0;
  double j_d_m = 0.0;
  double j_un_m = 0.0;
  double energy_m = 0.0;  // 3D drone–site distance (used only when gamma_energy > 0)
  CellIndex centre;
  CellBox patch;  // the patch's cells, inclusive
};

class Assessor {
 public:
  static constexpr int kBlockShift = 4;  // 16 × 16 tiles per block
  static constexpr int kBlockSide = 1 << kBlockShift;

  struct Config {
    double drone_diameter_m = 0.27;
    double patch_scale = 1.85;           // patch side / drone diameter (paper)
    double alpha = 0.65;                 // weight of J_d
    double beta = 0.35;                  // weight of 1 / J_un
    double gamma_energy = 0.0;           // weight of the 3D distance (battery) term; 0 = off
    double j_un_cap_m = 2.0;             // J_un saturates here; bounds the incremental window
    double min_clearance_m = 0.0;        // a candidate's least J_un; 0 = off, ≤ j_un_cap_m
    std::int32_t max_chunk_cells = 160;  // largest delta box side recomputed in one window
  };

  Assessor() = default;
  Assessor(const Assessor&) = delete;
  Assessor& operator=(const Assessor&) = delete;

  // Binds to a configured grid (kept by pointer; it must outlive the assessor) and allocates.
  Status configure(const GridMap* grid, const Config& config);
  const Config& config() const { return config_; }

  // Recomputes what `delta` can have changed.
  void apply(const GridDelta& delta);
  // Recomputes every allocated tile (after loading a map, or as a reference).
  void recompute_all();

  // The best landing site for a drone at drone_W.
  LandingSite best(const Eigen::Vector3d& drone_W);

  // Scores one candidate centre (returns found = false when c is not a candidate).
  LandingSite evaluate(CellIndex c, const Eigen::Vector3d& drone_W) const;

  int patch_cells() const { return patch_k_; }
  int cap_cells() const { return cap_cells_; }
  // Layer value at a cell: 0 = not a candidate centre, else min(EDT², cap²) in cells².
  std::uint16_t layer(std::int32_t x, std::int32_t y) const;
  double j_un_of_layer(std::uint16_t v) const;  // metres

  std::uint64_t windows_processed() const { return windows_processed_; }

 private:
  struct Block {
    std::int32_t bx = 0, by = 0;
    std::uint16_t max_value = 0;
    std::int32_t tiles[kBlockSide * kBlockSide];  // tile slot per local tile, -1 = none
  };
  struct Ranked {
    double bound;
    std::int32_t index;
    bool operator<(const Ranked& o) const { return bound < o.bound; }
  };

  void adopt_new_tiles();
  bool follow_grid();  // false while the grid's shape no longer matches the pools
  void process_box(const CellBox& changed);
  void rescan_tile(std::int32_t slot);
  void rescan_block(std::int32_t block);
  std::int32_t find_or_add_block(std::int32_t bx, std::int32_t by);
  double box_distance(double min_x, double min_y, double max_x, double max_y,
                      const Eigen::Vector3d& p) const;
  void scan_tile(std::int32_t slot, const Eigen::Vector3d& drone_W, double* best_cost,
                 CellIndex* best_cell) const;
  double cost_of(std::int32_t x, std::int32_t y, std::uint16_t v, std::int16_t height_cm,
                 const Eigen::Vector3d& drone_W, double* j_d, double* energy) const;
  void mark_tile_dirty(std::int32_t slot);
  void finish_dirty();

  const GridMap* grid_ = nullptr;
  Config config_;
  int patch_k_ = 5, half_ = 2, cap_cells_ = 20, reach_ = 20;
  std::uint16_t cap_sq_ = 400;
  float min_sq_ = 0.0f;  // min_clearance_m², cells²; a centre closer to a bad cell is no candidate
  double cell_m_ = 0.1;
  std::vector<double> inv_j_un_;  // β / J_un per layer value
  std::unique_ptr<std::uint16_t[]> layer_;
  std::vector<std::uint16_t> tile_max_;
  std::vector<std::int32_t> tile_block_;
  std::vector<Block> blocks_;
  std::int32_t num_blocks_ = 0;
  std::vector<std::int32_t> block_table_;
  std::uint32_t block_mask_ = 0;
  std::int32_t tiles_adopted_ = 0;
  std::uint64_t grid_generation_ = 0;
  std::int32_t pool_tiles_ = 0;
  // Window scratch.
  int window_side_ = 0;
  std::vector<std::uint8_t> bad_;
  std::vector<float> dist_sq_;
  std::vector<std::int32_t> sat_;
  EdtWorkspace edt_;
  std::vector<std::uint8_t> tile_dirty_, block_dirty_;
  std::vector<std::int32_t> dirty_tiles_, dirty_blocks_;
  std::int32_t num_dirty_tiles_ = 0;
  std::vector<Ranked> rank_blocks_, rank_tiles_;
  std::uint64_t windows_processed_ = 0;
};

// True when every cell of the site's patch is still safe in `grid` (abort/re-plan check).
bool site_still_safe(const GridMap& grid, const LandingSite& site);

}  // namespace alight::kernels
