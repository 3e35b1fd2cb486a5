// GridMap: the 2D safe-landing map, a growing grid of log-odds "this cell is safe".
//
// Datasheet
//   Inputs   per frame: safe points (x, y[, z]) and unsafe points (x, y) in the world frame W.
//   Outputs  a GridDelta per frame: the box of cells whose log-odds changed, their count and
//            the per-tile boxes (what the assessor recomputes).
//   Cells    cell_size_m (default 0.1 m) squares in world XY; cell (i, j) covers
//            [i·s, (i+1)·s) × [j·s, (j+1)·s). Cells are grouped into 64 × 64 tiles that are
//            allocated on first touch from a pool sized at configure().
//   Cell     int16 quantised log-odds (kLogOddsScale units per nat; kUnknownLogOdds = never
//            observed) and int16 height in centimetres (kUnknownHeight = no height yet):
//            4 bytes per cell, 16 KiB per tile. 10^8 cells = 24 415 tiles = 400 MB.
//   Update   OctoMap rules with "hit" = safe evidence: p_hit 0.7, p_miss 0.4, clamped to
//            [0.1192, 0.971]. Each cell gets at most one update per frame: if a frame has
//            both safe and unsafe points in one cell, UNSAFE WINS (one miss, no hit) — a
//            landing map should be pessimistic. A never-observed cell starts at log-odds 0
//            (p = 0.5) when first updated; until then it is unknown, which is never safe.
//            Height: the mean z of the frame's safe points in the cell, blended into the cell
//            height with weight height_blend (the first sample sets it).
//   Safe     a cell is safe iff known and q ≥ safe_threshold_q(), where safe_threshold_q()
//            is the smallest quantised log-odds q with sigmoid(q / kLogOddsScale) ≥
//            p_safe_threshold (0.95), evaluated in double. The comparison on the hot path is
//            an integer compare, so the threshold is exact and reproducible.
//   Full     when the tile pool is exhausted, points that would need a new tile are REFUSED
//            (not applied) and counted in points_refused(); existing tiles keep working. We
//            refuse rather than evict because the assessor's per-tile summaries and a landing
//            site must never silently vanish under the vehicle.
//   Memory   max_tiles · 16 KiB (cells, reserved, touched only as tiles are used) + hash
//            table 2^⌈log2(2·max_tiles)⌉ · 4 B + max_points_per_frame · 16 B scratch.
//   Terrain  (when Config::terrain.enabled) each cell also holds a fused elevation — mean and
//            variance (a Kalman update gated at gate_sigmas, as in ANYbotics'
//            elevation_mapping), and how far the cell's top bound rises above, and its bottom
//            bound falls below, the frame's mean, averaged over frames — updated from per-cell
//            height samples (fuse_heights()), and a terrain verdict:
//            kFlat, kHazard or kUnknown, decided on the footprint window of
//            (2·footprint_radius_cells + 1)² cells around it (see TerrainConfig and
//            docs/landing-map.md). The semantic log-odds and the terrain verdict combine as
//              safe    ⟺ p(safe) ≥ p_safe_threshold  AND  terrain == kFlat
//              unsafe  ⟸ terrain == kHazard (whatever the network said), or p(safe) < 0.5
//            so geometry vetoes what it can see, and a cell too uncertain to decide the
//            roughness test is never safe. Memory: 1 byte per cell (the verdict) always, 24
//            more with terrain (elevation 20, a judging stamp 4), reserved untouched.
//   Threads  not thread-safe; one writer. Readers must not run concurrently with update().
//   Hot path update() and fuse_heights() do not allocate, lock or throw.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include "alight/status.hpp"

namespace alight::kernels {

struct CellIndex {
  std::int32_t x = 0;
  std::int32_t y = 0;
  friend bool operator==(const CellIndex&, const CellIndex&) = default;
};

// An inclusive box of cells; empty when min > max.
struct CellBox {
  std::int32_t min_x = std::numeric_limits<std::int32_t>::max();
  std::int32_t min_y = std::numeric_limits<std::int32_t>::max();
  std::int32_t max_x = std::numeric_limits<std::int32_t>::min();
  std::int32_t max_y = std::numeric_limits<std::int32_t>::min();

  bool empty() const { return min_x > max_x || min_y > max_y; }
  void extend(std::int32_t x, std::int32_t y) {
    if (x < min_x) min_x = x;
    if (x > max_x) max_x = x;
    if (y < min_y) min_y = y;
    if (y > max_y) max_y = y;
  }
  void extend(const CellBox& b) {
    if (b.empty()) return;
    extend(b.min_x, b.min_y);
    extend(b.max_x, b.max_y);
  }
  std::int64_t width() const { return empty() ? 0 : std::int64_t{max_x} - min_x + 1; }
  std::int64_t height() const { return empty() ? 0 : std::int64_t{max_y} - min_y + 1; }
  bool contains(std::int32_t x, std::int32_t y) const {
    return x >= min_x && x <= max_x && y >= min_y && y <= max_y;
  }
  friend bool operator==(const CellBox&, const CellBox&) = default;
};

// What one frame changed. Fixed capacity: no allocation.
struct GridDelta {
  static constexpr int kMaxTiles = 64;
  struct TileChange {
    std::int32_t slot = -1;
    CellBox box;  // changed cells of this tile, in global cell coordinates
  };

  std::uint64_t frame = 0;         // the grid's frame counter after the update
  CellBox box;                     // all changed cells; empty when nothing changed
  std::int32_t changed_cells = 0;  // cells whose log-odds changed
  std::int32_t num_tiles = 0;
  bool tiles_overflow = false;  // more than kMaxTiles tiles changed: use `box` only
  TileChange tiles[kMaxTiles];

  void clear() {
    box = CellBox{};
    changed_cells = 0;
    num_tiles = 0;
    tiles_overflow = false;
  }
  // Records one changed cell of tile `slot`. Consecutive calls for one slot share an entry;
  // interleaved slots only cost extra entries (and, past kMaxTiles, the overflow fallback).
  void add(std::int32_t slot, std::int32_t x, std::int32_t y);
};

// One frame's height evidence for one cell (from kernels::HeightBinner): the fused-height
// measurement and conservative bounds on the cell's top and bottom, all in W metres.
struct HeightSample {
  std::int32_t x = 0, y = 0;  // cell
  float mean_m = 0.0f;        // height of the cell's surface in this frame
  float var_m2 = 0.0f;        // variance of mean_m (sensor noise, correlated points)
  float top_m = -INFINITY;    // a lower confidence bound on the highest surface in the cell
  float bottom_m = INFINITY;  // an upper confidence bound on the lowest surface in the cell
};

// The geometric half of a cell's verdict.
enum class Terrain : std::uint8_t {
  kUnknown = 0,  // not enough height evidence, or too noisy, to decide
  kFlat = 1,     // the footprint window is certainly within the slope and roughness limits
  kHazard = 2,   // certainly a step, an object, a hole or a slope above the limits
};

// The terrain test (Config::terrain). Limits are the paper's: a landing surface lies within
// max_roughness_m of a plane tilted at most max_slope_deg, judged over the drone's footprint.
// A cell is kFlat only when every test passes with confidence_sigmas of margin, kHazard when
// one fails with hazard_sigmas of margin, and kUnknown in between: uncertain is neither safe
// nor unsafe.
struct TerrainConfig {
  bool enabled = false;            // false: safety is the log-odds alone (tests, old maps)
  int footprint_radius_cells = 1;  // window (2r+1)² cells: 0.3 m at 0.1 m, the 0.27 m drone
  // A flat verdict also certifies the slope over this wider window (5 × 5 cells = the 0.5 m
  // landing patch at 0.1 m), where stereo noise tilts the plane far less than on 3 × 3.
  int slope_radius_cells = 2;
  double max_slope_deg = 15.0;
  double max_roughness_m = 0.05;
  // Margin of a "flat" decision, in standard deviations (docs/landing-map.md, "Choosing the
  // margins": 1σ let roughness of 6-12 cm into chosen patches on tuning worlds).
  double confidence_sigmas = 2.0;
  // Margin of a "hazard" decision: wider, because a window makes a dozen tests at once and
  // noise alone must not paint hazards (they would only be unknown otherwise).
  double hazard_sigmas = 3.0;
  double gate_sigmas = 3.0;    // a measurement this far from the fused height resets it
  double min_sigma_m = 0.005;  // floor of a fused cell's standard deviation
};

class GridMap {
 public:
  static constexpr int kTileShift = 6;
  static constexpr int kTileSide = 1 << kTileShift;  // 64 cells
  static constexpr int kTileCells = kTileSide * kTileSide;
  static constexpr float kLogOddsScale = 4096.0f;  // quantisation units per nat
  static constexpr std::int16_t kUnknownLogOdds = std::numeric_limits<std::int16_t>::min();
  static constexpr std::int16_t kUnknownHeight = std::numeric_limits<std::int16_t>::min();

  struct Config {
    double cell_size_m = 0.1;
    std::int32_t max_tiles = 4096;  // 4096 tiles = 1.7·10^7 cells ≈ 0.17 km² at 0.1 m
    std::int32_t max_points_per_frame = 1 << 18;
    double p_hit = 0.7;   // probability after one safe observation
    double p_miss = 0.4;  // probability after one unsafe observation
    double p_clamp_min = 0.1192;
    double p_clamp_max = 0.971;
    double p_safe_threshold = 0.95;
    double height_blend = 0.25;  // weight of a new frame's mean height
    TerrainConfig terrain;
  };

  GridMap() = default;
  GridMap(const GridMap&) = delete;
  GridMap& operator=(const GridMap&) = delete;

  // Validates the config and allocates every pool. Clears the map.
  Status configure(const Config& config);
  const Config& config() const { return config_; }
  bool configured() const { return table_ != nullptr; }

  // One frame of evidence. xy_safe holds n interleaved (x, y) pairs in metres, z_safe (may be
  // null) their n heights; xy_unsafe holds m pairs. Non-finite points and points beyond ±2^29
  // cells are dropped (points_dropped()). Fills *delta (required). Fails with
  // kResourceExhausted, applying nothing, when n + m > max_points_per_frame.
  Status update(const float* xy_safe, std::int32_t n, const float* xy_unsafe, std::int32_t m,
                GridDelta* delta, const float* z_safe = nullptr);

  // One frame of height evidence (after update(), with the same delta): each sample is fused
  // into its cell's elevation, then the terrain verdict of every cell whose footprint window
  // holds a changed cell is recomputed; cells whose verdict changed are added to *delta (the
  // assessor recomputes them). Samples of cells outside the map's range are dropped, and of
  // cells that need a tile when the pool is full refused (both counted). No-op when terrain
  // is disabled. n ≤ max_points_per_frame.
  Status fuse_heights(const HeightSample* samples, std::int32_t n, GridDelta* delta);

  // Direct write of one cell (map loading, tests, simulators). q may be kUnknownLogOdds.
  // Records the change in *delta when given. kResourceExhausted when the pool is full.
  Status set_cell(std::int32_t x, std::int32_t y, std::int16_t q, std::int16_t height_cm,
                  GridDelta* delta = nullptr);

  // ---- cell geometry ----
  CellIndex cell_of(double x_m, double y_m) const;
  double cell_center_x(std::int32_t x) const { return (x + 0.5) * config_.cell_size_m; }
  double cell_center_y(std::int32_t y) const { return (y + 0.5) * config_.cell_size_m; }
  static std::int32_t tile_of(std::int32_t c) { return c >> kTileShift; }  // floors negatives
  static int local_of(std::int32_t c) { return c & (kTileSide - 1); }

  // ---- cell queries ----
  std::int16_t logodds_q(std::int32_t x, std::int32_t y) const;  // kUnknownLogOdds if unknown
  bool is_known(std::int32_t x, std::int32_t y) const { return logodds_q(x, y) != kUnknownLogOdds; }
  // Safe: the semantic log-odds reach the threshold and, with terrain enabled, the terrain is
  // kFlat. is_safe_q() is the semantic half alone.
  bool is_safe(std::int32_t x, std::int32_t y) const;
  bool is_safe_q(std::int16_t q) const { return q != kUnknownLogOdds && q >= safe_threshold_q_; }
  bool is_safe_cell(std::int16_t q, Terrain t) const {
    return is_safe_q(q) && (!terrain_on_ || t == Terrain::kFlat);
  }
  bool terrain_enabled() const { return terrain_on_; }
  // kFlat everywhere when terrain is disabled; kUnknown outside allocated tiles.
  Terrain terrain(std::int32_t x, std::int32_t y) const;
  // Fused height statistics of a cell; false when it has none.
  // Trivially constructible on purpose: the pool is reserved untouched (pages are committed
  // as tiles are used), like the other layers.
  struct Elevation {
    float mean_m, var_m2;
    // The cell's top and bottom bounds relative to its mean, each averaged over the frames
    // that bounded them (bounded_frames): measured against the same frame's mean, they do
    // not move with the pose, and an average, unlike a running maximum, does not creep up
    // with the number of frames when the matcher is noisier than its model.
    float top_above_m, bottom_below_m;
    float bounded_frames;
  };
  bool elevation(std::int32_t x, std::int32_t y, Elevation* out) const;
  // p(safe) of a known cell; NaN for an unknown one.
  double probability_safe(std::int32_t x, std::int32_t y) const;
  // Height in metres; NaN when the cell has none.
  double height_m(std::int32_t x, std::int32_t y) const;

  // ---- quantisation ----
  static double q_to_logodds(std::int16_t q) { return q / double{kLogOddsScale}; }
  static double q_to_probability(std::int16_t q);
  static std::int16_t probability_to_q(double p);  // rounded, clamped to the int16 range
  std::int16_t safe_threshold_q() const { return safe_threshold_q_; }
  std::int16_t hit_q() const { return hit_q_; }
  std::int16_t miss_q() const { return miss_q_; }
  std::int16_t clamp_min_q() const { return clamp_min_q_; }
  std::int16_t clamp_max_q() const { return clamp_max_q_; }

  // ---- tiles ----
  std::int32_t num_tiles() const { return num_tiles_; }  // slots 0..num_tiles()-1 are in use
  std::int32_t find_tile(std::int32_t tx, std::int32_t ty) const;  // slot or -1
  std::int32_t tile_x(std::int32_t slot) const { return tiles_[slot].tx; }
  std::int32_t tile_y(std::int32_t slot) const { return tiles_[slot].ty; }
  std::uint64_t tile_last_seen_frame(std::int32_t slot) const { return tiles_[slot].last_seen; }
  const std::int16_t* tile_logodds(std::int32_t slot) const {
    return logodds_.get() + std::int64_t{slot} * kTileCells;
  }
  const std::int16_t* tile_height(std::int32_t slot) const {
    return height_.get() + std::int64_t{slot} * kTileCells;
  }
  // Terrain verdicts of a tile (Terrain values); all kFlat when terrain is disabled.
  const Terrain* tile_terrain(std::int32_t slot) const {
    return terrain_.get() + std::int64_t{slot} * kTileCells;
  }
  // Direct write of a cell's terrain verdict (map loading, tests).
  Status set_terrain(std::int32_t x, std::int32_t y, Terrain t, GridDelta* delta = nullptr);
  CellBox tiles_box() const { return tiles_box_; }  // cells covered by allocated tiles

  // ---- counters ----
  std::uint64_t frame() const { return frame_; }
  // Incremented by every configure(): lets readers notice that the map was replaced.
  std::uint64_t generation() const { return generation_; }
  std::uint64_t points_dropped() const { return points_dropped_; }
  std::uint64_t points_refused() const { return points_refused_; }
  std::uint64_t height_resets() const { return height_resets_; }  // gated-out measurements
  // How often each terrain test has called a cell a hazard (a cell can fail several at once).
  struct HazardReasons {
    std::uint64_t slope = 0, residual = 0, top = 0, bottom = 0, hole = 0;
  };
  const HazardReasons& hazard_reasons() const { return hazard_reasons_; }

 private:
  struct Tile {
    std::int32_t tx = 0, ty = 0;
    std::uint64_t last_seen = 0;
  };
  struct Sample {
    std::uint64_t key;  // slot << 13 | cell << 1 | unsafe
    float z;            // NaN when none
    bool operator<(const Sample& o) const { return key < o.key; }
  };

  std::int32_t find_or_add_tile(std::int32_t tx, std::int32_t ty);
  Status tile_for_write(std::int32_t x, std::int32_t y, const char* what, std::int32_t* slot);
  struct WindowTiles;  // grid_terrain.cpp
  Terrain judge_terrain(std::int32_t x, std::int32_t y, const WindowTiles& tiles) const;
  const Elevation* elevation_ptr(std::int32_t x, std::int32_t y) const;
  std::uint32_t hash_index(std::int32_t tx, std::int32_t ty) const;
  bool point_to_cell(float x, float y, std::int32_t* cx, std::int32_t* cy) const;

  Config config_;
  std::int16_t safe_threshold_q_ = 0, hit_q_ = 0, miss_q_ = 0;
  std::int16_t clamp_min_q_ = 0, clamp_max_q_ = 0;
  std::unique_ptr<std::int16_t[]> logodds_;
  std::unique_ptr<std::int16_t[]> height_;
  std::unique_ptr<Elevation[]> elevation_;  // mean NaN = no height yet
  std::unique_ptr<Terrain[]> terrain_;
  std::unique_ptr<std::uint32_t[]> judged_at_;  // the fuse pass that last judged the cell
  std::uint32_t fuse_pass_ = 0;
  bool terrain_on_ = false;
  double tan_max_slope_ = 0.0;
  std::unique_ptr<Tile[]> tiles_;
  std::unique_ptr<std::int32_t[]> table_;  // open addressing, linear probing; -1 = empty
  std::uint32_t table_mask_ = 0;
  std::unique_ptr<Sample[]> scratch_;
  std::int32_t num_tiles_ = 0;
  CellBox tiles_box_;
  std::uint64_t frame_ = 0;
  std::uint64_t generation_ = 0;
  std::uint64_t points_dropped_ = 0;
  std::uint64_t points_refused_ = 0;
  std::uint64_t height_resets_ = 0;
  mutable HazardReasons hazard_reasons_;  // diagnostics, counted by the const judge
};

}  // namespace alight::kernels
