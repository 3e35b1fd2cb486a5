#include "alight/kernels/assess.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace alight::kernels {
namespace {

constexpr int kTileSide = GridMap::kTileSide;
constexpr int kTileCells = GridMap::kTileCells;
constexpr int kBlockCells = kTileSide * Assessor::kBlockSide;  // cells per block side

CellBox dilate(const CellBox& b, int r) {
  CellBox o;
  o.min_x = b.min_x - r;
  o.min_y = b.min_y - r;
  o.max_x = b.max_x + r;
  o.max_y = b.max_y + r;
  return o;
}

CellBox intersect(const CellBox& a, const CellBox& b) {
  CellBox o;
  o.min_x = std::max(a.min_x, b.min_x);
  o.min_y = std::max(a.min_y, b.min_y);
  o.max_x = std::min(a.max_x, b.max_x);
  o.max_y = std::min(a.max_y, b.max_y);
  return o;
}

CellBox tile_box(std::int32_t tx, std::int32_t ty) {
  CellBox b;
  b.min_x = tx * kTileSide;
  b.min_y = ty * kTileSide;
  b.max_x = b.min_x + kTileSide - 1;
  b.max_y = b.min_y + kTileSide - 1;
  return b;
}

// (y, x) lexicographic order: the tie-break of best().
bool before(CellIndex a, CellIndex b) {
  return a.y != b.y ? a.y < b.y : a.x < b.x;
}

}  // namespace

Status Assessor::configure(const GridMap* grid, const Config& c) {
  if (grid == nullptr || !grid->configured())
    return Status(StatusCode::kFailedPrecondition, "assess: grid is not configured");
  if (!(c.drone_diameter_m > 0.0) || !(c.patch_scale > 0.0))
    return Status(StatusCode::kInvalidArgument,
                  "assess: drone_diameter_m and patch_scale: must be > 0");
  if (!(c.alpha >= 0.0) || !(c.beta >= 0.0) || !(c.gamma_energy >= 0.0))
    return Status(StatusCode::kInvalidArgument, "assess: alpha, beta, gamma_energy: must be >= 0");
  const double cell = grid->config().cell_size_m;
  const double cap_cells = c.j_un_cap_m / cell;
  if (!(cap_cells >= 1.0) || cap_cells * cap_cells > 65000.0)
    return Status::make(StatusCode::kOutOfRange,
                        "assess: j_un_cap_m: must be in [1, 254] cells, got %g m", c.j_un_cap_m);
  if (!(c.min_clearance_m >= 0.0) || c.min_clearance_m > c.j_un_cap_m)
    return Status::make(StatusCode::kOutOfRange,
                        "assess: min_clearance_m: must be in [0, j_un_cap_m = %g] m, got %g",
                        c.j_un_cap_m, c.min_clearance_m);
  const double k = std::ceil(c.patch_scale * c.drone_diameter_m / cell - 1e-6);
  if (k < 1.0 || k > 255.0)
    return Status::make(StatusCode::kOutOfRange, "assess: patch side of %g cells is out of range",
                        k);
  if (c.max_chunk_cells < kTileSide || c.max_chunk_cells > 4096)
    return Status::make(StatusCode::kOutOfRange, "assess: max_chunk_cells: must be in [%d, 4096]",
                        kTileSide);
  grid_ = grid;
  config_ = c;
  cell_m_ = cell;
  patch_k_ = static_cast<int>(k);
  half_ = patch_k_ / 2;
  cap_cells_ = static_cast<int>(std::ceil(cap_cells - 1e-9));
  cap_sq_ = static_cast<std::uint16_t>(std::ceil(cap_cells * cap_cells - 1e-9));
  reach_ = std::max(cap_cells_, half_);
  const double min_cells = c.min_clearance_m / cell;
  min_sq_ = static_cast<float>(min_cells * min_cells - 1e-6);

  inv_j_un_.assign(cap_sq_ + 1, std::numeric_limits<double>::infinity());
  for (int v = 1; v <= cap_sq_; ++v)
    inv_j_un_[v] = c.beta / j_un_of_layer(static_cast<std::uint16_t>(v));

  const std::int32_t max_tiles = grid->config().max_tiles;
  layer_.reset(new std::uint16_t[std::int64_t{max_tiles} * kTileCells]);
  tile_max_.assign(max_tiles, 0);
  tile_block_.assign(max_tiles, -1);
  tile_dirty_.assign(max_tiles, 0);
  block_dirty_.assign(max_tiles, 0);
  dirty_tiles_.assign(max_tiles, 0);
  dirty_blocks_.assign(max_tiles, 0);
  blocks_.assign(max_tiles, Block{});
  num_blocks_ = 0;
  std::uint32_t cap = 1;
  while (cap < 2u * static_cast<std::uint32_t>(max_tiles)) cap <<= 1;
  block_table_.assign(cap, -1);
  block_mask_ = cap - 1;
  tiles_adopted_ = 0;
  grid_generation_ = grid->generation();
  pool_tiles_ = max_tiles;
  rank_blocks_.assign(max_tiles, Ranked{});
  rank_tiles_.assign(kBlockSide * kBlockSide, Ranked{});

  window_side_ = c.max_chunk_cells + 4 * reach_;
  const std::int64_t wcells = std::int64_t{window_side_} * window_side_;
  bad_.assign(wcells, 0);
  dist_sq_.assign(wcells, 0.0f);
  sat_.assign(std::int64_t{window_side_ + 1} * (window_side_ + 1), 0);
  edt_.reserve(window_side_);
  windows_processed_ = 0;
  return Status::ok();
}

double Assessor::j_un_of_layer(std::uint16_t v) const {
  return std::min(std::sqrt(static_cast<double>(v)) * cell_m_, config_.j_un_cap_m);
}

std::uint16_t Assessor::layer(std::int32_t x, std::int32_t y) const {
  const std::int32_t s = grid_->find_tile(GridMap::tile_of(x), GridMap::tile_of(y));
  if (s < 0 || s >= tiles_adopted_ || grid_->generation() != grid_generation_) return 0;
  return layer_[std::int64_t{s} * kTileCells + GridMap::local_of(y) * kTileSide +
                GridMap::local_of(x)];
}

std::int32_t Assessor::find_or_add_block(std::int32_t bx, std::int32_t by) {
  std::uint64_t k =
      (std::uint64_t{static_cast<std::uint32_t>(bx)} << 32) | static_cast<std::uint32_t>(by);
  k = (k ^ (k >> 31)) * 0x9e3779b97f4a7c15ULL;
  std::uint32_t i = static_cast<std::uint32_t>(k >> 20) & block_mask_;
  for (;; i = (i + 1) & block_mask_) {
    const std::int32_t b = block_table_[i];
    if (b < 0) break;
    if (blocks_[b].bx == bx && blocks_[b].by == by) return b;
  }
  const std::int32_t b = num_blocks_++;  // blocks ≤ tiles ≤ max_tiles: always room
  Block& blk = blocks_[b];
  blk.bx = bx;
  blk.by = by;
  blk.max_value = 0;
  std::fill(std::begin(blk.tiles), std::end(blk.tiles), -1);
  block_table_[i] = b;
  return b;
}

bool Assessor::follow_grid() {
  if (grid_->generation() == grid_generation_) return true;
  if (grid_->config().max_tiles != pool_tiles_ || grid_->config().cell_size_m != cell_m_)
    return false;
  // Same shape, new content: forget every tile and block, then rebuild from scratch.
  grid_generation_ = grid_->generation();
  tiles_adopted_ = 0;
  num_blocks_ = 0;
  std::fill(block_table_.begin(), block_table_.end(), -1);
  recompute_all();
  return true;
}

void Assessor::adopt_new_tiles() {
  for (; tiles_adopted_ < grid_->num_tiles(); ++tiles_adopted_) {
    const std::int32_t s = tiles_adopted_;
    std::fill_n(layer_.get() + std::int64_t{s} * kTileCells, kTileCells, std::uint16_t{0});
    tile_max_[s] = 0;
    const std::int32_t tx = grid_->tile_x(s), ty = grid_->tile_y(s);
    const std::int32_t b = find_or_add_block(tx >> kBlockShift, ty >> kBlockShift);
    blocks_[b].tiles[(ty & (kBlockSide - 1)) * kBlockSide + (tx & (kBlockSide - 1))] = s;
    tile_block_[s] = b;
  }
}

void Assessor::mark_tile_dirty(std::int32_t slot) {
  if (tile_dirty_[slot]) return;
  tile_dirty_[slot] = 1;
  dirty_tiles_[num_dirty_tiles_++] = slot;
}

void Assessor::process_box(const CellBox& changed) {
  ++windows_processed_;
  const CellBox w1 = dilate(changed, reach_);
  const CellBox w2 = dilate(changed, 2 * reach_);
  const int w = static_cast<int>(w2.width()), h = static_cast<int>(w2.height());
  const int sat_w = w + 1;

  // 1. Bad mask over w2: unsafe, unknown, or outside every tile.
  for (std::int32_t ty = GridMap::tile_of(w2.min_y); ty <= GridMap::tile_of(w2.max_y); ++ty) {
    for (std::int32_t tx = GridMap::tile_of(w2.min_x); tx <= GridMap::tile_of(w2.max_x); ++tx) {
      const CellBox part = intersect(w2, tile_box(tx, ty));
      const std::int32_t s = grid_->find_tile(tx, ty);
      const std::int16_t* lo = s >= 0 ? grid_->tile_logodds(s) : nullptr;
      const Terrain* te = s >= 0 ? grid_->tile_terrain(s) : nullptr;
      for (std::int32_t y = part.min_y; y <= part.max_y; ++y) {
        std::uint8_t* row = bad_.data() + std::int64_t{y - w2.min_y} * w - w2.min_x;
        if (!lo) {
          std::fill(row + part.min_x, row + part.max_x + 1, std::uint8_t{1});
          continue;
        }
        const std::ptrdiff_t off = GridMap::local_of(y) * kTileSide - tx * kTileSide;
        const std::int16_t* src = lo + off;
        const Terrain* tsrc = te + off;
        for (std::int32_t x = part.min_x; x <= part.max_x; ++x)
          row[x] = grid_->is_safe_cell(src[x], tsrc[x]) ? 0 : 1;
      }
    }
  }

  // 2. EDT to the nearest bad cell and a summed-area table of bad cells.
  edt_2d_squared(bad_.data(), w, h, dist_sq_.data(), &edt_);
  std::int32_t* sat = sat_.data();
  std::fill(sat, sat + sat_w, 0);
  for (int y = 0; y < h; ++y) {
    std::int32_t run = 0;
    const std::uint8_t* row = bad_.data() + std::int64_t{y} * w;
    std::int32_t* out = sat + std::int64_t{y + 1} * sat_w;
    const std::int32_t* above = out - sat_w;
    out[0] = 0;
    for (int x = 0; x < w; ++x) {
      run += row[x];
      out[x + 1] = above[x + 1] + run;
    }
  }

  // 3. Layer values for every centre in w1 that lies in an allocated tile.
  const int k = patch_k_;
  for (std::int32_t ty = GridMap::tile_of(w1.min_y); ty <= GridMap::tile_of(w1.max_y); ++ty) {
    for (std::int32_t tx = GridMap::tile_of(w1.min_x); tx <= GridMap::tile_of(w1.max_x); ++tx) {
      const std::int32_t s = grid_->find_tile(tx, ty);
      if (s < 0) continue;  // no storage; all unknown, so no candidates
      const CellBox part = intersect(w1, tile_box(tx, ty));
      std::uint16_t* lay = layer_.get() + std::int64_t{s} * kTileCells;
      for (std::int32_t y = part.min_y; y <= part.max_y; ++y) {
        const int wy = y - w2.min_y;
        const std::int32_t* top = sat + std::int64_t{wy - half_} * sat_w;
        const std::int32_t* bottom = top + std::int64_t{k} * sat_w;
        const float* dist = dist_sq_.data() + std::int64_t{wy} * w - w2.min_x;
        std::uint16_t* out = lay + GridMap::local_of(y) * kTileSide - tx * kTileSide;
        for (std::int32_t x = part.min_x; x <= part.max_x; ++x) {
          const int x0 = x - w2.min_x - half_;
          const std::int32_t bad = bottom[x0 + k] - bottom[x0] - top[x0 + k] + top[x0];
          std::uint16_t v = 0;
          if (bad == 0 && dist[x] >= min_sq_) {
            const float d = dist[x];
            v = d >= static_cast<float>(cap_sq_) ? cap_sq_
                                                 : static_cast<std::uint16_t>(std::lround(d));
          }
          out[x] = v;
        }
      }
      mark_tile_dirty(s);
    }
  }
}

void Assessor::rescan_tile(std::int32_t slot) {
  const std::uint16_t* lay = layer_.get() + std::int64_t{slot} * kTileCells;
  std::uint16_t m = 0;
  for (int i = 0; i < kTileCells; ++i) m = std::max(m, lay[i]);
  tile_max_[slot] = m;
}

void Assessor::rescan_block(std::int32_t b) {
  std::uint16_t m = 0;
  for (std::int32_t s : blocks_[b].tiles)
    if (s >= 0) m = std::max(m, tile_max_[s]);
  blocks_[b].max_value = m;
}

void Assessor::apply(const GridDelta& delta) {
  if (grid_->generation() != grid_generation_) {
    follow_grid();  // includes a full recomputation
    return;
  }
  adopt_new_tiles();
  num_dirty_tiles_ = 0;
  if (!delta.box.empty()) {
    const std::int64_t chunk = config_.max_chunk_cells;
    if (delta.box.width() <= chunk && delta.box.height() <= chunk) {
      process_box(delta.box);
    } else if (!delta.tiles_overflow) {
      for (int i = 0; i < delta.num_tiles; ++i) process_box(delta.tiles[i].box);
    } else {
      for (std::int64_t y = delta.box.min_y; y <= delta.box.max_y; y += chunk)
        for (std::int64_t x = delta.box.min_x; x <= delta.box.max_x; x += chunk) {
          CellBox b;
          b.min_x = static_cast<std::int32_t>(x);
          b.min_y = static_cast<std::int32_t>(y);
          b.max_x =
              static_cast<std::int32_t>(std::min<std::int64_t>(x + chunk - 1, delta.box.max_x));
          b.max_y =
              static_cast<std::int32_t>(std::min<std::int64_t>(y + chunk - 1, delta.box.max_y));
          process_box(b);
        }
    }
  }
  finish_dirty();
}

void Assessor::finish_dirty() {
  std::int32_t num_blocks = 0;
  for (std::int32_t i = 0; i < num_dirty_tiles_; ++i) {
    const std::int32_t s = dirty_tiles_[i];
    tile_dirty_[s] = 0;
    rescan_tile(s);
    const std::int32_t b = tile_block_[s];
    if (!block_dirty_[b]) {
      block_dirty_[b] = 1;
      dirty_blocks_[num_blocks++] = b;
    }
  }
  for (std::int32_t i = 0; i < num_blocks; ++i) {
    block_dirty_[dirty_blocks_[i]] = 0;
    rescan_block(dirty_blocks_[i]);
  }
  num_dirty_tiles_ = 0;
}

void Assessor::recompute_all() {
  if (grid_->generation() != grid_generation_) {
    follow_grid();
    return;
  }
  adopt_new_tiles();
  num_dirty_tiles_ = 0;
  for (std::int32_t s = 0; s < tiles_adopted_; ++s) {
    process_box(tile_box(grid_->tile_x(s), grid_->tile_y(s)));
    // Each window dirties up to 9 tiles; flush often so the dirty list never overflows.
    if (num_dirty_tiles_ > grid_->config().max_tiles - 16) finish_dirty();
  }
  finish_dirty();
}

double Assessor::cost_of(std::int32_t x, std::int32_t y, std::uint16_t v, std::int16_t height_cm,
                         const Eigen::Vector3d& drone_W, double* j_d, double* energy) const {
  const double off = patch_k_ * 0.5 - half_;
  const double dx = (x + off) * cell_m_ - drone_W.x();
  const double dy = (y + off) * cell_m_ - drone_W.y();
  const double d2 = std::sqrt(dx * dx + dy * dy);
  double cost = config_.alpha * d2 + inv_j_un_[v];
  double e = 0.0;
  if (config_.gamma_energy > 0.0 || energy) {
    const double z = height_cm == GridMap::kUnknownHeight ? 0.0 : height_cm * 0.01;
    const double dz = z - drone_W.z();
    e = std::sqrt(dx * dx + dy * dy + dz * dz);
    if (config_.gamma_energy > 0.0) cost += config_.gamma_energy * e;
  }
  if (j_d) *j_d = d2;
  if (energy) *energy = e;
  return cost;
}

double Assessor::box_distance(double min_x, double min_y, double max_x, double max_y,
                              const Eigen::Vector3d& p) const {
  const double dx = std::max({min_x - p.x(), 0.0, p.x() - max_x});
  const double dy = std::max({min_y - p.y(), 0.0, p.y() - max_y});
  return std::sqrt(dx * dx + dy * dy);
}

void Assessor::scan_tile(std::int32_t slot, const Eigen::Vector3d& drone_W, double* best_cost,
                         CellIndex* best_cell) const {
  const std::uint16_t* lay = layer_.get() + std::int64_t{slot} * kTileCells;
  const std::int16_t* height = grid_->tile_height(slot);
  const std::int32_t x0 = grid_->tile_x(slot) * kTileSide, y0 = grid_->tile_y(slot) * kTileSide;
  const double off = patch_k_ * 0.5 - half_;
  const double weight_d = config_.alpha + config_.gamma_energy;
  const double inv_min = inv_j_un_[tile_max_[slot]];
  for (int ly = 0; ly < kTileSide; ++ly) {
    // A whole row is skipped when even its best conceivable cell cannot win.
    const double dy = std::fabs((y0 + ly + off) * cell_m_ - drone_W.y());
    if (weight_d * dy + inv_min - 1e-9 > *best_cost) continue;
    const std::uint16_t* row = lay + ly * kTileSide;
    for (int lx = 0; lx < kTileSide; ++lx) {
      const std::uint16_t v = row[lx];
      if (v == 0) continue;
      const CellIndex c{x0 + lx, y0 + ly};
      const double cost =
          cost_of(c.x, c.y, v, height[ly * kTileSide + lx], drone_W, nullptr, nullptr);
      if (cost < *best_cost || (cost == *best_cost && before(c, *best_cell))) {
        *best_cost = cost;
        *best_cell = c;
      }
    }
  }
}

LandingSite Assessor::best(const Eigen::Vector3d& drone_W) {
  if (!follow_grid()) return LandingSite{};
  adopt_new_tiles();
  const double off = patch_k_ * 0.5 - half_;
  const double weight_d = config_.alpha + config_.gamma_energy;
  constexpr double kSlack = 1e-9;  // keeps the bounds below the exact cost despite rounding
  auto bound = [&](std::int32_t cx0, std::int32_t cy0, std::int32_t side, std::uint16_t vmax) {
    const double d =
        box_distance((cx0 + off) * cell_m_, (cy0 + off) * cell_m_, (cx0 + side - 1 + off) * cell_m_,
                     (cy0 + side - 1 + off) * cell_m_, drone_W);
    return weight_d * d + inv_j_un_[vmax] - kSlack;
  };

  std::int32_t nb = 0;
  for (std::int32_t b = 0; b < num_blocks_; ++b) {
    const Block& blk = blocks_[b];
    if (blk.max_value == 0) continue;
    rank_blocks_[nb++] = {
        bound(blk.bx * kBlockCells, blk.by * kBlockCells, kBlockCells, blk.max_value), b};
  }
  std::sort(rank_blocks_.begin(), rank_blocks_.begin() + nb);

  double best_cost = std::numeric_limits<double>::infinity();
  CellIndex best_cell{std::numeric_limits<std::int32_t>::max(),
                      std::numeric_limits<std::int32_t>::max()};
  for (std::int32_t i = 0; i < nb; ++i) {
    if (rank_blocks_[i].bound > best_cost) break;
    const Block& blk = blocks_[rank_blocks_[i].index];
    std::int32_t nt = 0;
    for (std::int32_t s : blk.tiles) {
      if (s < 0 || tile_max_[s] == 0) continue;
      rank_tiles_[nt++] = {bound(grid_->tile_x(s) * kTileSide, grid_->tile_y(s) * kTileSide,
                                 kTileSide, tile_max_[s]),
                           s};
    }
    std::sort(rank_tiles_.begin(), rank_tiles_.begin() + nt);
    for (std::int32_t j = 0; j < nt; ++j) {
      if (rank_tiles_[j].bound > best_cost) break;
      scan_tile(rank_tiles_[j].index, drone_W, &best_cost, &best_cell);
    }
  }
  if (!std::isfinite(best_cost)) return LandingSite{};
  return evaluate(best_cell, drone_W);
}

LandingSite Assessor::evaluate(CellIndex c, const Eigen::Vector3d& drone_W) const {
  LandingSite site;
  const std::uint16_t v = layer(c.x, c.y);
  if (v == 0) return site;
  const std::int32_t s = grid_->find_tile(GridMap::tile_of(c.x), GridMap::tile_of(c.y));
  const std::int16_t h =
      grid_->tile_height(s)[GridMap::local_of(c.y) * kTileSide + GridMap::local_of(c.x)];
  site.found = true;
  site.cost = cost_of(c.x, c.y, v, h, drone_W, &site.j_d_m, &site.energy_m);
  site.j_un_m = j_un_of_layer(v);
  const double off = patch_k_ * 0.5 - half_;
  site.position_W = Eigen::Vector3d((c.x + off) * cell_m_, (c.y + off) * cell_m_,
                                    h == GridMap::kUnknownHeight ? 0.0 : h * 0.01);
  site.centre = c;
  site.patch.min_x = c.x - half_;
  site.patch.min_y = c.y - half_;
  site.patch.max_x = c.x - half_ + patch_k_ - 1;
  site.patch.max_y = c.y - half_ + patch_k_ - 1;
  return site;
}

bool site_still_safe(const GridMap& grid, const LandingSite& site) {
  if (!site.found || site.patch.empty()) return false;
  for (std::int32_t y = site.patch.min_y; y <= site.patch.max_y; ++y)
    for (std::int32_t x = site.patch.min_x; x <= site.patch.max_x; ++x)
      if (!grid.is_safe(x, y)) return false;
  return true;
}

}  // namespace alight::kernels
