#include "alight/kernels/grid_map.hpp"

#include <algorithm>
#include <cmath>

namespace alight::kernels {
namespace {

constexpr double kMaxAbsCell = 536870912.0;  // 2^29 cells: tile and key arithmetic stay in range

double logit(double p) {
  return std::log(p / (1.0 - p));
}

std::int16_t saturate_q(double v) {
  const double r = std::round(v);
  if (r <= -32767.0) return -32767;  // -32768 is the unknown sentinel
  if (r >= 32767.0) return 32767;
  return static_cast<std::int16_t>(r);
}

}  // namespace

void GridDelta::add(std::int32_t slot, std::int32_t x, std::int32_t y) {
  ++changed_cells;
  box.extend(x, y);
  if (tiles_overflow) return;
  if (num_tiles > 0 && tiles[num_tiles - 1].slot == slot) {
    tiles[num_tiles - 1].box.extend(x, y);
    return;
  }
  if (num_tiles == kMaxTiles) {
    tiles_overflow = true;
    return;
  }
  tiles[num_tiles].slot = slot;
  tiles[num_tiles].box = CellBox{};
  tiles[num_tiles].box.extend(x, y);
  ++num_tiles;
}

double GridMap::q_to_probability(std::int16_t q) {
  return 1.0 / (1.0 + std::exp(-q_to_logodds(q)));
}

std::int16_t GridMap::probability_to_q(double p) {
  return saturate_q(logit(p) * kLogOddsScale);
}

Status GridMap::configure(const Config& c) {
  auto bad_p = [](double p) { return !(p > 0.0 && p < 1.0); };
  if (!(c.cell_size_m > 0.0) || !std::isfinite(c.cell_size_m))
    return Status::make(StatusCode::kInvalidArgument, "grid: cell_size_m: must be > 0, got %g",
                        c.cell_size_m);
  if (c.max_tiles < 1 || c.max_tiles > (1 << 24))
    return Status::make(StatusCode::kOutOfRange, "grid: max_tiles: must be in [1, 2^24], got %d",
                        c.max_tiles);
  if (c.max_points_per_frame < 1)
    return Status::make(StatusCode::kOutOfRange, "grid: max_points_per_frame: must be >= 1");
  if (bad_p(c.p_hit) || c.p_hit <= 0.5)
    return Status::make(StatusCode::kOutOfRange, "grid: p_hit: must be in (0.5, 1), got %g",
                        c.p_hit);
  if (bad_p(c.p_miss) || c.p_miss >= 0.5)
    return Status::make(StatusCode::kOutOfRange, "grid: p_miss: must be in (0, 0.5), got %g",
                        c.p_miss);
  if (bad_p(c.p_clamp_min) || bad_p(c.p_clamp_max) || c.p_clamp_min >= c.p_clamp_max)
    return Status::make(StatusCode::kOutOfRange,
                        "grid: p_clamp_min/p_clamp_max: need 0 < min < max < 1");
  if (bad_p(c.p_safe_threshold))
    return Status::make(StatusCode::kOutOfRange, "grid: p_safe_threshold: must be in (0, 1)");
  if (!(c.height_blend > 0.0 && c.height_blend <= 1.0))
    return Status::make(StatusCode::kOutOfRange, "grid: height_blend: must be in (0, 1]");
  const TerrainConfig& tc = c.terrain;
  if (tc.enabled) {
    if (tc.footprint_radius_cells < 0 || tc.footprint_radius_cells > 8)
      return Status::make(StatusCode::kOutOfRange,
                          "grid: terrain footprint_radius_cells: must be in [0, 8], got %d",
                          tc.footprint_radius_cells);
    if (tc.slope_radius_cells < 0 || tc.slope_radius_cells > 8)
      return Status::make(StatusCode::kOutOfRange,
                          "grid: terrain slope_radius_cells: must be in [0, 8], got %d",
                          tc.slope_radius_cells);
    auto finite_pos = [](double v) { return std::isfinite(v) && v > 0.0; };
    if (!(std::isfinite(tc.max_slope_deg) && tc.max_slope_deg > 0.0 && tc.max_slope_deg < 90.0))
      return Status::make(StatusCode::kOutOfRange,
                          "grid: terrain max_slope_deg: must be in (0, 90), got %g",
                          tc.max_slope_deg);
    if (!finite_pos(tc.max_roughness_m) || !finite_pos(tc.gate_sigmas) ||
        !finite_pos(tc.min_sigma_m) ||
        !(std::isfinite(tc.confidence_sigmas) && tc.confidence_sigmas >= 0.0) ||
        !(std::isfinite(tc.hazard_sigmas) && tc.hazard_sigmas >= 0.0))
      return Status(StatusCode::kOutOfRange,
                    "grid: terrain max_roughness_m, gate_sigmas, min_sigma_m must be finite and "
                    "> 0, confidence_sigmas and hazard_sigmas finite and >= 0");
  }
  if (std::fabs(logit(c.p_clamp_max)) * kLogOddsScale > 32000.0 ||
      std::fabs(logit(c.p_clamp_min)) * kLogOddsScale > 32000.0)
    return Status::make(StatusCode::kOutOfRange,
                        "grid: clamp probabilities exceed the int16 log-odds range");
  config_ = c;
  hit_q_ = probability_to_q(c.p_hit);
  miss_q_ = probability_to_q(c.p_miss);
  clamp_min_q_ = probability_to_q(c.p_clamp_min);
  clamp_max_q_ = probability_to_q(c.p_clamp_max);
  // Smallest q whose probability (in double) reaches the threshold.
  std::int16_t t = saturate_q(std::ceil(logit(c.p_safe_threshold) * kLogOddsScale));
  while (t > -32767 && q_to_probability(static_cast<std::int16_t>(t - 1)) >= c.p_safe_threshold)
    --t;
  while (t < 32767 && q_to_probability(t) < c.p_safe_threshold) ++t;
  safe_threshold_q_ = t;

  const std::int64_t cells = std::int64_t{c.max_tiles} * kTileCells;
  // new T[] without () leaves the memory untouched: pages are committed as tiles are used.
  logodds_.reset(new std::int16_t[cells]);
  height_.reset(new std::int16_t[cells]);
  terrain_.reset(new Terrain[cells]);
  terrain_on_ = tc.enabled;
  tan_max_slope_ = std::tan(tc.max_slope_deg * M_PI / 180.0);
  fuse_pass_ = 0;
  height_resets_ = 0;
  hazard_reasons_ = HazardReasons{};
  if (terrain_on_) {
    elevation_.reset(new Elevation[cells]);
    judged_at_.reset(new std::uint32_t[cells]);
  } else {
    elevation_.reset();
    judged_at_.reset();
  }
  tiles_.reset(new Tile[c.max_tiles]);
  std::uint32_t cap = 1;
  while (cap < 2u * static_cast<std::uint32_t>(c.max_tiles)) cap <<= 1;
  table_.reset(new std::int32_t[cap]);
  std::fill(table_.get(), table_.get() + cap, -1);
  table_mask_ = cap - 1;
  scratch_.reset(new Sample[c.max_points_per_frame]);
  num_tiles_ = 0;
  ++generation_;
  tiles_box_ = CellBox{};
  frame_ = 0;
  points_dropped_ = 0;
  points_refused_ = 0;
  return Status::ok();
}

std::uint32_t GridMap::hash_index(std::int32_t tx, std::int32_t ty) const {
  std::uint64_t k =
      (std::uint64_t{static_cast<std::uint32_t>(tx)} << 32) | static_cast<std::uint32_t>(ty);
  k ^= k >> 33;
  k *= 0xff51afd7ed558ccdULL;
  k ^= k >> 33;
  return static_cast<std::uint32_t>(k) & table_mask_;
}

std::int32_t GridMap::find_tile(std::int32_t tx, std::int32_t ty) const {
  if (!table_) return -1;
  for (std::uint32_t i = hash_index(tx, ty);; i = (i + 1) & table_mask_) {
    const std::int32_t s = table_[i];
    if (s < 0) return -1;
    if (tiles_[s].tx == tx && tiles_[s].ty == ty) return s;
  }
}

std::int32_t GridMap::find_or_add_tile(std::int32_t tx, std::int32_t ty) {
  std::uint32_t i = hash_index(tx, ty);
  for (;; i = (i + 1) & table_mask_) {
    const std::int32_t s = table_[i];
    if (s < 0) break;
    if (tiles_[s].tx == tx && tiles_[s].ty == ty) return s;
  }
  if (num_tiles_ >= config_.max_tiles) return -1;  // the table is never more than half full
  const std::int32_t s = num_tiles_++;
  tiles_[s] = Tile{tx, ty, frame_};
  table_[i] = s;
  std::fill_n(logodds_.get() + std::int64_t{s} * kTileCells, kTileCells, kUnknownLogOdds);
  std::fill_n(height_.get() + std::int64_t{s} * kTileCells, kTileCells, kUnknownHeight);
  // Without the terrain test every cell counts as flat, so safety is the log-odds alone.
  std::fill_n(terrain_.get() + std::int64_t{s} * kTileCells, kTileCells,
              terrain_on_ ? Terrain::kUnknown : Terrain::kFlat);
  if (terrain_on_) {
    const Elevation none{std::nanf(""), 0.0f, 0.0f, 0.0f, 0.0f};
    std::fill_n(elevation_.get() + std::int64_t{s} * kTileCells, kTileCells, none);
    std::fill_n(judged_at_.get() + std::int64_t{s} * kTileCells, kTileCells, 0u);
  }
  tiles_box_.extend(tx * kTileSide, ty * kTileSide);
  tiles_box_.extend(tx * kTileSide + kTileSide - 1, ty * kTileSide + kTileSide - 1);
  return s;
}

CellIndex GridMap::cell_of(double x_m, double y_m) const {
  return {static_cast<std::int32_t>(std::floor(x_m / config_.cell_size_m)),
          static_cast<std::int32_t>(std::floor(y_m / config_.cell_size_m))};
}

bool GridMap::point_to_cell(float x, float y, std::int32_t* cx, std::int32_t* cy) const {
  const double fx = std::floor(double{x} / config_.cell_size_m);
  const double fy = std::floor(double{y} / config_.cell_size_m);
  // Also rejects NaN: every comparison with NaN is false.
  if (!(std::fabs(fx) < kMaxAbsCell && std::fabs(fy) < kMaxAbsCell)) return false;
  *cx = static_cast<std::int32_t>(fx);
  *cy = static_cast<std::int32_t>(fy);
  return true;
}

std::int16_t GridMap::logodds_q(std::int32_t x, std::int32_t y) const {
  const std::int32_t s = find_tile(tile_of(x), tile_of(y));
  if (s < 0) return kUnknownLogOdds;
  return tile_logodds(s)[local_of(y) * kTileSide + local_of(x)];
}

bool GridMap::is_safe(std::int32_t x, std::int32_t y) const {
  const std::int32_t s = find_tile(tile_of(x), tile_of(y));
  if (s < 0) return false;
  const int i = local_of(y) * kTileSide + local_of(x);
  return is_safe_cell(tile_logodds(s)[i], tile_terrain(s)[i]);
}

Terrain GridMap::terrain(std::int32_t x, std::int32_t y) const {
  const std::int32_t s = find_tile(tile_of(x), tile_of(y));
  if (s < 0) return terrain_on_ ? Terrain::kUnknown : Terrain::kFlat;
  return tile_terrain(s)[local_of(y) * kTileSide + local_of(x)];
}

// The tile slot a direct write to cell (x, y) goes to, added if needed; a full pool refuses
// (and counts) the write.
Status GridMap::tile_for_write(std::int32_t x, std::int32_t y, const char* what,
                               std::int32_t* slot) {
  if (!table_)
    return Status::make(StatusCode::kFailedPrecondition, "grid: %s before configure", what);
  *slot = find_or_add_tile(tile_of(x), tile_of(y));
  if (*slot >= 0) return Status::ok();
  ++points_refused_;
  return Status::make(StatusCode::kResourceExhausted,
                      "grid: tile pool full (max_tiles = %d) at cell (%d, %d)", config_.max_tiles,
                      x, y);
}

Status GridMap::set_terrain(std::int32_t x, std::int32_t y, Terrain t, GridDelta* delta) {
  std::int32_t s = -1;
  ALIGHT_RETURN_IF_ERROR(tile_for_write(x, y, "set_terrain", &s));
  Terrain& cell = terrain_[std::int64_t{s} * kTileCells + local_of(y) * kTileSide + local_of(x)];
  if (cell != t) {
    cell = t;
    if (delta) delta->add(s, x, y);
  }
  return Status::ok();
}

double GridMap::probability_safe(std::int32_t x, std::int32_t y) const {
  const std::int16_t q = logodds_q(x, y);
  return q == kUnknownLogOdds ? std::nan("") : q_to_probability(q);
}

double GridMap::height_m(std::int32_t x, std::int32_t y) const {
  const std::int32_t s = find_tile(tile_of(x), tile_of(y));
  if (s < 0) return std::nan("");
  const std::int16_t h = tile_height(s)[local_of(y) * kTileSide + local_of(x)];
  return h == kUnknownHeight ? std::nan("") : h * 0.01;
}

Status GridMap::set_cell(std::int32_t x, std::int32_t y, std::int16_t q, std::int16_t height_cm,
                         GridDelta* delta) {
  std::int32_t s = -1;
  ALIGHT_RETURN_IF_ERROR(tile_for_write(x, y, "set_cell", &s));
  const int i = local_of(y) * kTileSide + local_of(x);
  std::int16_t* lo = logodds_.get() + std::int64_t{s} * kTileCells;
  height_[std::int64_t{s} * kTileCells + i] = height_cm;
  if (lo[i] != q) {
    lo[i] = q;
    if (delta) delta->add(s, x, y);
  }
  return Status::ok();
}

Status GridMap::update(const float* xy_safe, std::int32_t n, const float* xy_unsafe, std::int32_t m,
                       GridDelta* delta, const float* z_safe) {
  if (!table_) return Status(StatusCode::kFailedPrecondition, "grid: update before configure");
  if (delta == nullptr) return Status(StatusCode::kInvalidArgument, "grid: update: null delta");
  if (n < 0 || m < 0 || (n > 0 && !xy_safe) || (m > 0 && !xy_unsafe))
    return Status(StatusCode::kInvalidArgument, "grid: update: bad point arrays");
  if (std::int64_t{n} + m > config_.max_points_per_frame)
    return Status::make(StatusCode::kResourceExhausted,
                        "grid: update: %d points exceed max_points_per_frame = %d", n + m,
                        config_.max_points_per_frame);
  ++frame_;
  delta->clear();
  delta->frame = frame_;

  // 1. Points to (tile slot, cell, kind) keys.
  std::int32_t count = 0;
  auto add = [&](const float* xy, std::int32_t k, const float* z, std::uint64_t unsafe) {
    for (std::int32_t i = 0; i < k; ++i) {
      std::int32_t cx, cy;
      if (!point_to_cell(xy[2 * i], xy[2 * i + 1], &cx, &cy)) {
        ++points_dropped_;
        continue;
      }
      const std::int32_t s = find_or_add_tile(tile_of(cx), tile_of(cy));
      if (s < 0) {
        ++points_refused_;
        continue;
      }
      tiles_[s].last_seen = frame_;
      const std::uint64_t cell =
          static_cast<std::uint64_t>(local_of(cy) * kTileSide + local_of(cx));
      const float zi = (z && std::isfinite(z[i])) ? z[i] : std::nanf("");
      scratch_[count++] = Sample{(std::uint64_t(s) << 13) | (cell << 1) | unsafe, zi};
    }
  };
  add(xy_safe, n, z_safe, 0);
  add(xy_unsafe, m, nullptr, 1);

  // 2. Group per cell (sorting puts a tile's cells together, so the delta's tile list stays
  //    contiguous); unsafe wins; the group's safe heights are averaged.
  std::sort(scratch_.get(), scratch_.get() + count);
  const double blend = config_.height_blend;
  for (std::int32_t i = 0; i < count;) {
    const std::uint64_t cell_key = scratch_[i].key >> 1;
    bool unsafe = false;
    double z_sum = 0.0;
    int z_n = 0;
    std::int32_t j = i;
    for (; j < count && (scratch_[j].key >> 1) == cell_key; ++j) {
      unsafe |= (scratch_[j].key & 1u) != 0;
      if (std::isfinite(scratch_[j].z)) {
        z_sum += scratch_[j].z;
        ++z_n;
      }
    }
    i = j;
    const auto s = static_cast<std::int32_t>(cell_key >> 12);
    const int c = static_cast<int>(cell_key & (kTileCells - 1));
    std::int16_t* lo = logodds_.get() + std::int64_t{s} * kTileCells + c;
    const int old = *lo;
    const int base = old == kUnknownLogOdds ? 0 : old;
    const int next =
        std::clamp(base + (unsafe ? miss_q_ : hit_q_), int{clamp_min_q_}, int{clamp_max_q_});
    if (next != old) {
      *lo = static_cast<std::int16_t>(next);
      delta->add(s, tiles_[s].tx * kTileSide + (c & (kTileSide - 1)),
                 tiles_[s].ty * kTileSide + (c >> kTileShift));
    }
    if (!unsafe && z_n > 0 && !terrain_on_) {  // with terrain, fuse_heights() sets heights
      std::int16_t* h = height_.get() + std::int64_t{s} * kTileCells + c;
      const double z_cm = 100.0 * z_sum / z_n;
      const double hv = *h == kUnknownHeight ? z_cm : *h + blend * (z_cm - *h);
      *h = static_cast<std::int16_t>(std::clamp(std::round(hv), -32767.0, 32767.0));
    }
  }
  return Status::ok();
}

}  // namespace alight::kernels
