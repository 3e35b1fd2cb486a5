#include "alight/kernels/neighbor_grid.hpp"

#include <algorithm>
#include <limits>

#include "simd4.hpp"

namespace alight::kernels {

void NeighborGrid::reserve(std::size_t max_points) {
  const std::size_t cap = std::max<std::size_t>(16 * max_points, std::size_t{1} << 18);
  cell_start_.reserve(cap + 1);
  point_cell_.reserve(max_points);
  px_.reserve(max_points + kPad);
  py_.reserve(max_points + kPad);
  pz_.reserve(max_points + kPad);
  sorted_index_.reserve(max_points);
}

Status NeighborGrid::build(const PointCloud& cloud, float cell_size_m) {
  if (!(cell_size_m > 0.0f) || !std::isfinite(cell_size_m))
    return Status::make(StatusCode::kInvalidArgument, "neighbor grid: cell size %g m invalid",
                        static_cast<double>(cell_size_m));
  const std::size_t n_in = cloud.size();
  double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                  std::numeric_limits<double>::max()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  std::size_t n = 0;
  for (std::size_t i = 0; i < n_in; ++i) {
    if (!cloud.is_finite(i)) continue;
    ++n;
    lo[0] = std::min<double>(lo[0], cloud.x[i]);
    hi[0] = std::max<double>(hi[0], cloud.x[i]);
    lo[1] = std::min<double>(lo[1], cloud.y[i]);
    hi[1] = std::max<double>(hi[1], cloud.y[i]);
    lo[2] = std::min<double>(lo[2], cloud.z[i]);
    hi[2] = std::max<double>(hi[2], cloud.z[i]);
  }
  sorted_index_.resize(n);
  // Padded so that four-lane loads at the last points stay inside the arrays.
  px_.assign(n + kPad, 0.0f);
  py_.assign(n + kPad, 0.0f);
  pz_.assign(n + kPad, 0.0f);
  if (n == 0) {
    dims_[0] = dims_[1] = dims_[2] = 0;
    cell_start_.assign(1, 0);
    return Status::ok();
  }
  const double cap = static_cast<double>(std::max<std::size_t>(16 * n, std::size_t{1} << 18));
  double cell = cell_size_m;
  double d[3];
  for (int iter = 0; iter < 64; ++iter) {
    double product = 1;
    for (int a = 0; a < 3; ++a) {
      d[a] = std::floor((hi[a] - lo[a]) / cell) + 1;
      product *= d[a];
    }
    if (product <= cap) break;
    cell *= std::cbrt(product / cap) * 1.01;
  }
  cell_ = static_cast<float>(cell);
  inv_cell_ = static_cast<float>(1.0 / cell);
  for (int a = 0; a < 3; ++a) {
    origin_[a] = static_cast<float>(lo[a]);
    dims_[a] = static_cast<int>(d[a]);
  }
  const std::size_t cells = static_cast<std::size_t>(dims_[0]) * dims_[1] * dims_[2];
  cell_start_.assign(cells + 1, 0);
  point_cell_.resize(n_in);
  for (std::size_t i = 0; i < n_in; ++i) {
    if (!cloud.is_finite(i)) {
      point_cell_[i] = std::numeric_limits<std::uint32_t>::max();
      continue;
    }
    const std::size_t c = (static_cast<std::size_t>(cell_coord(cloud.z[i], 2)) * dims_[1] +
                           cell_coord(cloud.y[i], 1)) *
                              dims_[0] +
                          cell_coord(cloud.x[i], 0);
    point_cell_[i] = static_cast<std::uint32_t>(c);
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  // Scatter using cell_start_ as running cursors, then shift back.
  for (std::size_t i = 0; i < n_in; ++i) {
    const std::uint32_t c = point_cell_[i];
    if (c == std::numeric_limits<std::uint32_t>::max()) continue;
    const std::uint32_t pos = cell_start_[c]++;
    px_[pos] = cloud.x[i];
    py_[pos] = cloud.y[i];
    pz_[pos] = cloud.z[i];
    sorted_index_[pos] = static_cast<std::uint32_t>(i);
  }
  for (std::size_t c = cells; c > 0; --c) cell_start_[c] = cell_start_[c - 1];
  cell_start_[0] = 0;
  return Status::ok();
}

Status NeighborGrid::build_for_knn(const PointCloud& cloud, int k) {
  if (k < 1) return Status(StatusCode::kInvalidArgument, "neighbor grid: k must be >= 1");
  double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                  std::numeric_limits<double>::max()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  std::size_t n = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.is_finite(i)) continue;
    ++n;
    lo[0] = std::min<double>(lo[0], cloud.x[i]);
    hi[0] = std::max<double>(hi[0], cloud.x[i]);
    lo[1] = std::min<double>(lo[1], cloud.y[i]);
    hi[1] = std::max<double>(hi[1], cloud.y[i]);
    lo[2] = std::min<double>(lo[2], cloud.z[i]);
    hi[2] = std::max<double>(hi[2], cloud.z[i]);
  }
  if (n == 0) return build(cloud, 1.0f);
  // First guess: as many cells as points over the bounding box.
  double volume = 1;
  double max_extent = 0;
  for (int a = 0; a < 3; ++a) max_extent = std::max(max_extent, hi[a] - lo[a]);
  if (max_extent <= 0) return build(cloud, 1.0f);  // all points coincide
  for (int a = 0; a < 3; ++a) volume *= std::max(hi[a] - lo[a], max_extent * 1e-3);
  double cell = std::cbrt(volume / static_cast<double>(n));
  const double target = std::max(2.0, 0.5 * k);
  for (int iter = 0; iter < 2; ++iter) {
    ALIGHT_RETURN_IF_ERROR(build(cloud, static_cast<float>(cell)));
    std::size_t occupied = 0;
    const std::size_t cells = cell_start_.size() - 1;
    for (std::size_t c = 0; c < cells; ++c) occupied += cell_start_[c + 1] != cell_start_[c];
    const double per_cell = static_cast<double>(n) / static_cast<double>(occupied);
    const double factor = std::sqrt(target / per_cell);
    if (factor > 0.8 && factor < 1.25) return Status::ok();
    cell = cell_ * std::clamp(factor, 0.25, 4.0);
  }
  return build(cloud, static_cast<float>(cell));
}

void NeighborGrid::scan_row_knn(int x0, int x1, int y, int z, float qx, float qy, float qz, int k,
                                std::uint32_t* idx, float* d2, int& found) const {
  const std::size_t row = (static_cast<std::size_t>(z) * dims_[1] + y) * dims_[0];
  const std::uint32_t b = cell_start_[row + x0], e = cell_start_[row + x1 + 1];
  for (std::uint32_t i = b; i < e; ++i) {
    const float dx = qx - px_[i], dy = qy - py_[i], dz = qz - pz_[i];
    const float d = dx * dx + dy * dy + dz * dz;
    const std::uint32_t id = sorted_index_[i];
    if (found == k && !(d < d2[k - 1] || (d == d2[k - 1] && id < idx[k - 1]))) continue;
    int pos = found < k ? found++ : k - 1;
    while (pos > 0 && (d < d2[pos - 1] || (d == d2[pos - 1] && id < idx[pos - 1]))) {
      d2[pos] = d2[pos - 1];
      idx[pos] = idx[pos - 1];
      --pos;
    }
    d2[pos] = d;
    idx[pos] = id;
  }
}

int NeighborGrid::gather_offsets_within(float qx, float qy, float qz, float radius_m, int cap,
                                        float* dx_out, float* dy_out, float* dz_out) const {
  using namespace simd;
  if (sorted_index_.empty()) return 0;
  const float r2 = radius_m * radius_m;
  const Float4 vqx = splat(qx), vqy = splat(qy), vqz = splat(qz), vr2 = splat(r2);
  const int x0 = cell_coord(qx - radius_m, 0), x1 = cell_coord(qx + radius_m, 0);
  const int y0 = cell_coord(qy - radius_m, 1), y1 = cell_coord(qy + radius_m, 1);
  const int z0 = cell_coord(qz - radius_m, 2), z1 = cell_coord(qz + radius_m, 2);
  int count = 0;
  for (int z = z0; z <= z1; ++z) {
    for (int y = y0; y <= y1; ++y) {
      const std::size_t row = (static_cast<std::size_t>(z) * dims_[1] + y) * dims_[0];
      const std::uint32_t b = cell_start_[row + x0], e = cell_start_[row + x1 + 1];
      for (std::uint32_t i = b; i < e; i += 4) {
        // p - q, the same float differences as the squared distance below.
        const Float4 dx = load4(&px_[i]) - vqx, dy = load4(&py_[i]) - vqy,
                     dz = load4(&pz_[i]) - vqz;
        const Float4 d2 = dx * dx + dy * dy + dz * dz;
        const Int4 keep =
            (d2 < vr2) & lanes_below(static_cast<std::int32_t>(i), static_cast<std::int32_t>(e));
        for (int l = 0; l < 4; ++l) {  // left-pack, branch-free: slot `cap` takes the overflow
          const int slot = std::min(count, cap);
          dx_out[slot] = dx[l];
          dy_out[slot] = dy[l];
          dz_out[slot] = dz[l];
          count -= keep[l];  // -1 where kept
        }
      }
    }
  }
  return count;
}

int NeighborGrid::gather_offsets_within(float qx, float qy, float qz, float radius_m, int cap,
                                        double* offsets) const {
  if (sorted_index_.empty()) return 0;
  const float r2 = radius_m * radius_m;
  const int x0 = cell_coord(qx - radius_m, 0), x1 = cell_coord(qx + radius_m, 0);
  const int y0 = cell_coord(qy - radius_m, 1), y1 = cell_coord(qy + radius_m, 1);
  const int z0 = cell_coord(qz - radius_m, 2), z1 = cell_coord(qz + radius_m, 2);
  int count = 0;
  for (int z = z0; z <= z1; ++z) {
    for (int y = y0; y <= y1; ++y) {
      const std::size_t row = (static_cast<std::size_t>(z) * dims_[1] + y) * dims_[0];
      const std::uint32_t b = cell_start_[row + x0], e = cell_start_[row + x1 + 1];
      for (std::uint32_t i = b; i < e; ++i) {
        const float px = px_[i], py = py_[i], pz = pz_[i];
        const float dx = qx - px, dy = qy - py, dz = qz - pz;
        const float d2 = dx * dx + dy * dy + dz * dz;
        if (count < cap) {  // predictable; the distance test below is not, so it is arithmetic
          double* o = offsets + 3 * count;
          o[0] = static_cast<double>(px) - qx;
          o[1] = static_cast<double>(py) - qy;
          o[2] = static_cast<double>(pz) - qz;
        }
        count += d2 < r2 ? 1 : 0;
      }
    }
  }
  return count;
}

int NeighborGrid::nearest_k(float qx, float qy, float qz, int k, std::uint32_t* out_index,
                            float* out_sq_dist) const {
  if (sorted_index_.empty() || k <= 0) return 0;
  const int cx = cell_coord(qx, 0), cy = cell_coord(qy, 1), cz = cell_coord(qz, 2);
  int found = 0;
  const int max_ring = std::max({dims_[0], dims_[1], dims_[2]});
  for (int r = 0; r <= max_ring; ++r) {
    const int x0 = cx - r, x1 = cx + r, y0 = cy - r, y1 = cy + r, z0 = cz - r, z1 = cz + r;
    const int cx0 = std::max(x0, 0), cx1 = std::min(x1, dims_[0] - 1);
    for (int z = std::max(z0, 0); z <= std::min(z1, dims_[2] - 1); ++z) {
      for (int y = std::max(y0, 0); y <= std::min(y1, dims_[1] - 1); ++y) {
        if (r == 0 || z == z0 || z == z1 || y == y0 || y == y1) {
          scan_row_knn(cx0, cx1, y, z, qx, qy, qz, k, out_index, out_sq_dist, found);
        } else {
          if (x0 >= 0) scan_row_knn(x0, x0, y, z, qx, qy, qz, k, out_index, out_sq_dist, found);
          if (x1 < dims_[0])
            scan_row_knn(x1, x1, y, z, qx, qy, qz, k, out_index, out_sq_dist, found);
        }
      }
    }
    // Every point outside the scanned block is at least `guard` away from q.
    float guard = std::numeric_limits<float>::infinity();
    bool covers_all = true;
    const float q[3] = {qx, qy, qz};
    const int lo[3] = {x0, y0, z0}, hi[3] = {x1, y1, z1};
    for (int a = 0; a < 3; ++a) {
      if (lo[a] > 0) {
        guard = std::min(guard, q[a] - (origin_[a] + static_cast<float>(lo[a]) * cell_));
        covers_all = false;
      }
      if (hi[a] < dims_[a] - 1) {
        guard = std::min(guard, (origin_[a] + static_cast<float>(hi[a] + 1) * cell_) - q[a]);
        covers_all = false;
      }
    }
    if (covers_all) break;
    // Shrink the guard by a hair so float rounding in the cell arithmetic cannot hide a point.
    guard = std::max(0.0f, guard * 0.999f - 1e-6f * cell_);
    if (found == k && out_sq_dist[k - 1] < guard * guard) break;
  }
  return found;
}

int NeighborGrid::nearest_k_sq_dist(float qx, float qy, float qz, int k, float* out_sq_dist,
                                    float* scratch) const {
  float radius_hint = 0.0f;
  return nearest_k_sq_dist(qx, qy, qz, k, out_sq_dist, scratch, radius_hint);
}

int NeighborGrid::nearest_k_sq_dist(float qx, float qy, float qz, int k, float* out_sq_dist,
                                    float* scratch, float& radius_hint, KnnOrder order) const {
  if (sorted_index_.empty() || k <= 0) return 0;
  // Scan the cells of the box q ± radius and keep only candidates closer than `guard`, the
  // distance from q to the nearest face of the scanned block that is not a grid boundary:
  // every unscanned point lies beyond it. Once k candidates are kept, the k nearest are among
  // them (exact), and selecting from ~k kept candidates instead of every scanned one avoids
  // the branchy partition that dominated. The hint (the previous query's k-th distance, queries
  // in cell order) makes one scan enough for most queries.
  using namespace simd;
  float radius = radius_hint > 0.0f ? radius_hint : 0.5f * cell_;
  const float q[3] = {qx, qy, qz};
  const Float4 vqx = splat(qx), vqy = splat(qy), vqz = splat(qz);
  int count = 0;
  for (;;) {
    int lo[3], hi[3];
    float guard = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
      lo[a] = cell_coord(q[a] - radius, a);
      hi[a] = cell_coord(q[a] + radius, a);
      if (lo[a] > 0)
        guard = std::min(guard, q[a] - (origin_[a] + static_cast<float>(lo[a]) * cell_));
      if (hi[a] < dims_[a] - 1)
        guard = std::min(guard, (origin_[a] + static_cast<float>(hi[a] + 1) * cell_) - q[a]);
    }
    const bool covers_all = guard == std::numeric_limits<float>::infinity();
    // Shrink the guard by a hair so float rounding in the cell arithmetic cannot hide a point.
    // Keeping only d < min(guard, radius) is still exact once k are kept (the rest are farther
    // than all of them) and keeps ~k candidates instead of the whole block's.
    const float shrunk = std::max(0.0f, std::min(guard * 0.999f - 1e-6f * cell_, radius));
    const float guard_sq = covers_all ? guard : shrunk * shrunk;
    const simd::Float4 vguard = simd::splat(guard_sq);
    count = 0;
    for (int z = lo[2]; z <= hi[2]; ++z) {
      for (int y = lo[1]; y <= hi[1]; ++y) {
        const std::size_t row = (static_cast<std::size_t>(z) * dims_[1] + y) * dims_[0];
        const std::uint32_t b = cell_start_[row + lo[0]], e = cell_start_[row + hi[0] + 1];
        for (std::uint32_t i = b; i < e; i += 4) {
          const Float4 dx = vqx - load4(&px_[i]), dy = vqy - load4(&py_[i]),
                       dz = vqz - load4(&pz_[i]);
          const Float4 d2 = dx * dx + dy * dy + dz * dz;
          const Int4 keep = (d2 < vguard) &
                            lanes_below(static_cast<std::int32_t>(i), static_cast<std::int32_t>(e));
          for (int l = 0; l < 4; ++l) {  // branchless left-pack: most candidates are rejected
            scratch[count] = d2[l];
            count -= keep[l];  // -1 where kept
          }
        }
      }
    }
    if (count >= k || covers_all) break;
    radius = std::max(radius * 1.5f, 0.5f * cell_);
  }
  if (count > k + kMaxDropped) {
    std::nth_element(scratch, scratch + (k - 1), scratch + count);
    count = k;  // the rest can never enter the k nearest
  }
  // With the hint, only a few more than k are kept: dropping the largest one at a time
  // (branch-free scans) beats a selection's unpredictable partition.
  while (count > k) {
    int largest = 0;
    for (int j = 1; j < count; ++j) largest = scratch[j] > scratch[largest] ? j : largest;
    scratch[largest] = scratch[--count];
  }
  if (order == KnnOrder::kAscending) {
    std::sort(scratch, scratch + count);
  }
  float kth = 0.0f;
  for (int j = 0; j < count; ++j) kth = std::max(kth, scratch[j]);
  std::copy(scratch, scratch + count, out_sq_dist);
  if (count > 0) radius_hint = std::sqrt(kth) * 1.1f;
  return count;
}

}  // namespace alight::kernels
