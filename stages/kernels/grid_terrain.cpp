// GridMap's terrain half: per-cell height fusion and the footprint-scale terrain verdict
// (datasheet in grid_map.hpp; the decision rule in docs/landing-map.md).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "alight/kernels/grid_map.hpp"

namespace alight::kernels {

// The tile slots under a square of half-width `reach` cells around (x, y): at most 2 × 2 tiles
// while reach < 64, looked up once instead of once per cell read.
struct GridMap::WindowTiles {
  std::int32_t tx0 = 0, ty0 = 0;
  std::int32_t slot[2][2] = {{-1, -1}, {-1, -1}};
  void load(const GridMap& g, std::int32_t x, std::int32_t y, int reach) {
    tx0 = tile_of(x - reach);
    ty0 = tile_of(y - reach);
    const std::int32_t tx1 = tile_of(x + reach), ty1 = tile_of(y + reach);
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i)
        slot[j][i] = tx0 + i <= tx1 && ty0 + j <= ty1 ? g.find_tile(tx0 + i, ty0 + j) : -1;
  }
  // Index of cell (cx, cy) in the cell pools, or -1 without a tile. (cx, cy) must lie in the
  // loaded square.
  std::int64_t index(std::int32_t cx, std::int32_t cy) const {
    const std::int32_t s = slot[tile_of(cy) - ty0][tile_of(cx) - tx0];
    return s < 0 ? -1 : std::int64_t{s} * kTileCells + local_of(cy) * kTileSide + local_of(cx);
  }
};

const GridMap::Elevation* GridMap::elevation_ptr(std::int32_t x, std::int32_t y) const {
  if (!terrain_on_) return nullptr;
  const std::int32_t s = find_tile(tile_of(x), tile_of(y));
  if (s < 0) return nullptr;
  const Elevation* e =
      elevation_.get() + std::int64_t{s} * kTileCells + local_of(y) * kTileSide + local_of(x);
  return std::isnan(e->mean_m) ? nullptr : e;
}

bool GridMap::elevation(std::int32_t x, std::int32_t y, Elevation* out) const {
  const Elevation* e = elevation_ptr(x, y);
  if (!e) return false;
  *out = *e;
  return true;
}

// The verdict on cell (x, y). The cell's own surface is judged against the plane of its
// footprint window W ((2r + 1)² cells), as the simulator's truth judges it:
//   1. Neighbours that stand certainly higher than the cell by more than the roughness limit
//      (mean_k − mean_c > τ + kh·σ) are things standing on the ground, not the ground the
//      cell is part of: they stay out of the plane (the truth skips obstacle samples too).
//      They make the CELL on which they stand a hazard (judged in its own window, where the
//      lower ground pulls its plane), and a landing patch needs every cell safe, so a patch
//      never holds one. Lower neighbours stay in: a cell on the rim of a step or a hole sees
//      the drop as slope. A cell with most of its window certainly higher is the bottom of
//      a hole or ditch narrower than the footprint: a hazard.
//   2. One weighted least-squares plane z = a + b·u + c·v through the remaining fused heights
//      (weights 1 / variance).
//   hazard  if the slope exceeds the limit by kh σ of its estimate, or the cell's height lies
//           farther than τ from the plane by kh σ of that height, or its top (a lower bound)
//           rises, or its bottom (an upper bound) falls, more than τ from the plane;
//   flat    if every cell of W has a height, the cell's height passes with k σ to spare, the
//           footprint plane's slope is within the limit, and the slope of the wider plane
//           (slope_radius_cells) and the cell's height against it pass with k σ to spare;
//   unknown otherwise.
// kh (hazard_sigmas) is wider than k (confidence_sigmas): a window makes a dozen tests at
// once, and noise alone must not paint hazards.
namespace {

// A weighted least-squares plane z = a + b·u + c·v through a window's fused heights.
struct WindowPlane {
  bool ok = false;       // at least three non-collinear cells
  double a = 0;          // the plane's height at the window's centre
  double tan_slope = 0;  // hypot(b, c)
  double sigma_tan = 0;  // standard deviation of the slope terms (the larger one)
  int known = 0, total = 0, higher = 0;
};

}  // namespace

// Fits the plane of the window of half-width `radius` around (x, y), leaving out neighbours
// certainly higher than the centre by more than τ (see judge_terrain).
template <class ElevationAt>
static WindowPlane fit_window(const ElevationAt& elevation_at, std::int32_t x, std::int32_t y,
                              int radius, double cell, const GridMap::Elevation& centre, double tau,
                              double kh) {
  WindowPlane p;
  // Normal equations, in cell-centre coordinates relative to (x, y).
  double s_w = 0, s_u = 0, s_v = 0, s_uu = 0, s_uv = 0, s_vv = 0, s_z = 0, s_uz = 0, s_vz = 0;
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx) {
      ++p.total;
      const GridMap::Elevation* e = elevation_at(x + dx, y + dy);
      if (!e) continue;
      ++p.known;
      if (e->mean_m - centre.mean_m > tau + kh * std::sqrt(e->var_m2 + centre.var_m2)) {
        ++p.higher;  // something standing on the ground next to the cell
        continue;
      }
      const double u = dx * cell, v = dy * cell, w = 1.0 / e->var_m2, z = e->mean_m;
      s_w += w;
      s_u += w * u;
      s_v += w * v;
      s_uu += w * u * u;
      s_uv += w * u * v;
      s_vv += w * v * v;
      s_z += w * z;
      s_uz += w * u * z;
      s_vz += w * v * z;
    }
  // The inverse of the (symmetric, 3 × 3) normal matrix gives the plane and, on its
  // diagonal, the variances of the slope terms.
  Eigen::Matrix3d normal;
  normal << s_w, s_u, s_v, s_u, s_uu, s_uv, s_v, s_uv, s_vv;
  const double det = normal.determinant();
  // Fewer than three cells, or collinear ones, leave a slope undetermined.
  if (!(det > 1e-9 * s_w * s_w * s_w * cell * cell * cell * cell)) return p;
  const Eigen::Matrix3d inv = normal.inverse();
  const Eigen::Vector3d abc = inv * Eigen::Vector3d(s_z, s_uz, s_vz);
  p.ok = true;
  p.a = abc[0];
  p.tan_slope = std::hypot(abc[1], abc[2]);
  p.sigma_tan = std::sqrt(std::max({inv(1, 1), inv(2, 2), 0.0}));
  return p;
}

Terrain GridMap::judge_terrain(std::int32_t x, std::int32_t y, const WindowTiles& tiles) const {
  const TerrainConfig& tc = config_.terrain;
  const int r = tc.footprint_radius_cells;
  const double cell = config_.cell_size_m;
  const double k = tc.confidence_sigmas, kh = tc.hazard_sigmas, tau = tc.max_roughness_m;
  auto elevation_at = [&](std::int32_t cx, std::int32_t cy) -> const Elevation* {
    const std::int64_t i = tiles.index(cx, cy);
    if (i < 0) return nullptr;
    const Elevation* e = elevation_.get() + i;
    return std::isnan(e->mean_m) ? nullptr : e;
  };
  const Elevation* centre = elevation_at(x, y);
  if (!centre) return Terrain::kUnknown;
  const WindowPlane foot = fit_window(elevation_at, x, y, r, cell, *centre, tau, kh);
  // Most of the footprint certainly higher: the cell is the bottom of a hole or a ditch.
  if (2 * foot.higher > foot.known - 1) {
    ++hazard_reasons_.hole;
    return Terrain::kHazard;
  }
  if (!foot.ok) return Terrain::kUnknown;
  const double res = std::fabs(centre->mean_m - foot.a), sigma = std::sqrt(centre->var_m2);
  const bool steep = foot.tan_slope - kh * foot.sigma_tan > tan_max_slope_;
  const bool off_plane = res - kh * sigma > tau;
  // Top and bottom bounds, when some frame gave them, put back on the fused mean.
  const bool bounded = centre->bounded_frames > 0.0f;
  const bool top = bounded && centre->mean_m + centre->top_above_m - foot.a > tau;
  const bool bottom = bounded && foot.a - (centre->mean_m - centre->bottom_below_m) > tau;
  if (steep || off_plane || top || bottom) {
    hazard_reasons_.slope += steep;
    hazard_reasons_.residual += off_plane;
    hazard_reasons_.top += top;
    hazard_reasons_.bottom += bottom;
    return Terrain::kHazard;
  }
  // The footprint's own plane must be within the slope limit too (its tilt is too noisy to
  // certify, but a kerb's edge tilts it well past the limit while the wider plane averages
  // the step away).
  if (foot.known != foot.total || res + k * sigma > tau || foot.tan_slope > tan_max_slope_)
    return Terrain::kUnknown;
  // Flat needs the slope certified too: on the landing patch's scale (slope_radius_cells),
  // where the plane's tilt is far better determined than on the footprint's 3 × 3 cells.
  const WindowPlane wide =
      tc.slope_radius_cells > r
          ? fit_window(elevation_at, x, y, tc.slope_radius_cells, cell, *centre, tau, kh)
          : foot;
  // and the cell's surface within τ of that wider plane as well: the paper's plane spans the
  // whole 0.5 m patch, and bumps that each footprint forgives can add up across it.
  const bool flat = wide.ok && wide.tan_slope + k * wide.sigma_tan <= tan_max_slope_ &&
                    std::fabs(centre->mean_m - wide.a) + k * sigma <= tau;
  return flat ? Terrain::kFlat : Terrain::kUnknown;
}

Status GridMap::fuse_heights(const HeightSample* samples, std::int32_t n, GridDelta* delta) {
  if (!table_)
    return Status(StatusCode::kFailedPrecondition, "grid: fuse_heights before configure");
  if (!terrain_on_) return Status::ok();
  if (delta == nullptr)
    return Status(StatusCode::kInvalidArgument, "grid: fuse_heights: null delta");
  if (n < 0 || (n > 0 && samples == nullptr))
    return Status(StatusCode::kInvalidArgument, "grid: fuse_heights: bad sample array");
  if (n > config_.max_points_per_frame)
    return Status::make(StatusCode::kResourceExhausted,
                        "grid: fuse_heights: %d samples exceed max_points_per_frame = %d", n,
                        config_.max_points_per_frame);
  const TerrainConfig& tc = config_.terrain;
  const float min_var = static_cast<float>(tc.min_sigma_m * tc.min_sigma_m);
  const float gate2 = static_cast<float>(tc.gate_sigmas * tc.gate_sigmas);
  constexpr double kMaxAbsCell = 536870912.0;

  // 1. Kalman update of each cell's height; a measurement outside the gate replaces the cell
  //    (the scene changed under it: something arrived or left), as elevation_mapping does for
  //    a surface that appears above the fused one.
  for (std::int32_t i = 0; i < n; ++i) {
    const HeightSample& m = samples[i];
    // top and bottom may be ±infinity (no bound), never NaN.
    if (!(std::isfinite(m.mean_m) && std::isfinite(m.var_m2) && !std::isnan(m.top_m) &&
          !std::isnan(m.bottom_m)) ||
        std::fabs(static_cast<double>(m.x)) >= kMaxAbsCell ||
        std::fabs(static_cast<double>(m.y)) >= kMaxAbsCell) {
      ++points_dropped_;
      continue;
    }
    const std::int32_t s = find_or_add_tile(tile_of(m.x), tile_of(m.y));
    if (s < 0) {
      ++points_refused_;
      continue;
    }
    tiles_[s].last_seen = frame_;
    const std::int64_t ci =
        std::int64_t{s} * kTileCells + local_of(m.y) * kTileSide + local_of(m.x);
    Elevation& e = elevation_[ci];
    const float var_m = std::max(m.var_m2, min_var);
    const float d = m.mean_m - e.mean_m;
    if (std::isnan(e.mean_m) || d * d > gate2 * (e.var_m2 + var_m)) {
      if (!std::isnan(e.mean_m)) ++height_resets_;
      e.mean_m = m.mean_m;
      e.var_m2 = var_m;
      e.top_above_m = 0.0f;
      e.bottom_below_m = 0.0f;
      e.bounded_frames = 0.0f;
    } else {
      const float gain = e.var_m2 / (e.var_m2 + var_m);
      e.mean_m += gain * d;
      e.var_m2 = std::max(e.var_m2 * (1.0f - gain), min_var);
    }
    // A sample bounds top and bottom only when it had two points or more (finite bounds).
    if (std::isfinite(m.top_m) && std::isfinite(m.bottom_m)) {
      e.bounded_frames += 1.0f;
      const float w = 1.0f / e.bounded_frames;
      e.top_above_m += w * ((m.top_m - m.mean_m) - e.top_above_m);
      e.bottom_below_m += w * ((m.mean_m - m.bottom_m) - e.bottom_below_m);
    }
    height_[ci] =
        static_cast<std::int16_t>(std::clamp(std::round(100.0 * e.mean_m), -32767.0, 32767.0));
  }

  // 2. Re-judge every cell whose window holds a fused cell, once per pass.
  if (++fuse_pass_ == 0) {  // the stamp wrapped: forget every stamp
    std::fill_n(judged_at_.get(), std::int64_t{num_tiles_} * kTileCells, 0u);
    fuse_pass_ = 1;
  }
  // A sample changes the footprint plane of the cells within r of it and the slope plane of
  // the cells within slope_radius_cells: judge all of those.
  const int reach = std::max(tc.footprint_radius_cells, tc.slope_radius_cells);
  const int r = reach;
  WindowTiles tiles;
  for (std::int32_t i = 0; i < n; ++i) {
    const HeightSample& m = samples[i];
    if (std::fabs(static_cast<double>(m.x)) >= kMaxAbsCell - 2 * r ||
        std::fabs(static_cast<double>(m.y)) >= kMaxAbsCell - 2 * r)
      continue;
    // The cells within r of the sample are judged on windows within r + reach of it.
    tiles.load(*this, m.x, m.y, r + reach);
    for (std::int32_t y = m.y - r; y <= m.y + r; ++y)
      for (std::int32_t x = m.x - r; x <= m.x + r; ++x) {
        const std::int64_t ci = tiles.index(x, y);
        if (ci < 0) continue;  // no tile: unknown, nothing stored
        if (judged_at_[ci] == fuse_pass_) continue;
        judged_at_[ci] = fuse_pass_;
        const Terrain t = judge_terrain(x, y, tiles);
        if (terrain_[ci] != t) {
          terrain_[ci] = t;
          delta->add(static_cast<std::int32_t>(ci / kTileCells), x, y);
        }
      }
  }
  return Status::ok();
}

}  // namespace alight::kernels
