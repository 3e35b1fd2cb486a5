#include "alight/kernels/height_binner.hpp"

#include <algorithm>
#include <cmath>

namespace alight::kernels {
namespace {
// Cells with fewer points say little about the frame's noise.
constexpr std::int32_t kMinPointsForScatter = 8;
constexpr std::int32_t kMinCellsForScale = 16;
}  // namespace

Status HeightBinner::configure(const HeightBinnerConfig& c) {
  if (!(std::isfinite(c.cell_size_m) && c.cell_size_m > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "height_binner: cell_size_m: must be finite and > 0, got %g",
                        c.cell_size_m);
  if (!(std::isfinite(c.max_sigma_m) && c.max_sigma_m > 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "height_binner: max_sigma_m: must be finite and > 0, got %g",
                        c.max_sigma_m);
  if (!(std::isfinite(c.confidence_sigmas) && c.confidence_sigmas >= 0))
    return Status::make(StatusCode::kInvalidArgument,
                        "height_binner: confidence_sigmas: must be finite and >= 0, got %g",
                        c.confidence_sigmas);
  if (!(std::isfinite(c.points_per_measurement) && c.points_per_measurement >= 1))
    return Status::make(StatusCode::kInvalidArgument,
                        "height_binner: points_per_measurement: must be finite and >= 1, got %g",
                        c.points_per_measurement);
  if (c.max_cells < 1 || c.max_cells > (1 << 24))
    return Status::make(StatusCode::kOutOfRange,
                        "height_binner: max_cells: must be in [1, 2^24], got %d", c.max_cells);
  config_ = c;
  acc_.reset(new Acc[c.max_cells]);
  ratio_.reset(new float[c.max_cells]);
  std::uint32_t cap = 1;
  while (cap < 2u * static_cast<std::uint32_t>(c.max_cells)) cap <<= 1;
  table_.reset(new std::int32_t[cap]);
  std::fill_n(table_.get(), cap, -1);
  mask_ = cap - 1;
  used_ = 0;
  return Status::ok();
}

Status HeightBinner::run(const PointCloud& points, const float* sigma_z,
                         const Eigen::Isometry3d& T_W_S, HeightSample* out, std::int32_t capacity,
                         std::int32_t* count, HeightBinnerStats* stats) {
  if (!acc_) return Status(StatusCode::kFailedPrecondition, "height_binner: run before configure");
  if (!out || !count || !stats || capacity < 0 || (points.size() > 0 && !sigma_z))
    return Status(StatusCode::kInvalidArgument, "height_binner: run: bad arguments");
  const Eigen::Matrix3d R = T_W_S.linear();
  const Eigen::Vector3d t = T_W_S.translation() + R * points.origin_m;
  // Cell arithmetic in double on absolute coordinates; the accumulators hold heights relative
  // to the frame's origin height so that float keeps millimetres.
  const double inv_cell = 1.0 / config_.cell_size_m;
  const float k = static_cast<float>(config_.confidence_sigmas);
  const float max_sigma = static_cast<float>(config_.max_sigma_m);
  const double z0 = t.z();
  const std::size_t n = points.size();
  stats->points_in += n;
  std::int32_t last = -1;
  for (std::size_t i = 0; i < n; ++i) {
    const double px = points.x[i], py = points.y[i], pz = points.z[i];
    const Eigen::Vector3d ray = R * Eigen::Vector3d(px, py, pz);
    const double depth = pz + points.origin_m.z();
    const Eigen::Vector3d w = ray + t;
    if (!(std::isfinite(w.x()) && std::isfinite(w.y()) && std::isfinite(w.z()) &&
          std::isfinite(sigma_z[i]) && depth > 0)) {
      ++stats->non_finite;
      continue;
    }
    const float sigma_h = static_cast<float>(sigma_z[i] * std::fabs(ray.z()) / depth);
    if (!(sigma_h <= max_sigma)) {
      ++stats->too_uncertain;
      continue;
    }
    const double fx = std::floor(w.x() * inv_cell), fy = std::floor(w.y() * inv_cell);
    if (!(std::fabs(fx) < 536870912.0 && std::fabs(fy) < 536870912.0)) {
      ++stats->non_finite;
      continue;
    }
    const auto cx = static_cast<std::int32_t>(fx), cy = static_cast<std::int32_t>(fy);
    std::int32_t a = -1;
    if (last >= 0 && acc_[last].x == cx && acc_[last].y == cy) {
      a = last;  // neighbouring pixels mostly share a cell: skip the hash
    } else {
      std::uint64_t h =
          (std::uint64_t{static_cast<std::uint32_t>(cx)} << 32) | static_cast<std::uint32_t>(cy);
      h ^= h >> 33;
      h *= 0xff51afd7ed558ccdULL;
      h ^= h >> 33;
      std::uint32_t slot = static_cast<std::uint32_t>(h) & mask_;
      for (;; slot = (slot + 1) & mask_) {
        const std::int32_t e = table_[slot];
        if (e < 0) break;
        if (acc_[e].x == cx && acc_[e].y == cy) {
          a = e;
          break;
        }
      }
      if (a < 0) {
        if (used_ == config_.max_cells) {
          ++stats->cells_overflowed;
          continue;
        }
        a = used_++;
        table_[slot] = a;
        acc_[a] = Acc{cx,  cy,  0,   slot,      0.f,       0.f,      0.f,
                      0.f, 0.f, 0.f, -INFINITY, -INFINITY, INFINITY, INFINITY};
      }
    }
    last = a;
    Acc& c = acc_[a];
    const float z = static_cast<float>(w.z() - z0);
    const float var = std::max(sigma_h * sigma_h, 1e-8f);
    const float wt = 1.0f / var;
    if (c.n == 0) c.z_ref = z;
    ++c.n;
    c.sum_w += wt;
    c.sum_wz += wt * z;
    c.sum_var += var;
    const float dz = z - c.z_ref;  // the scatter about the first point keeps float precision
    c.sum_dz += dz;
    c.sum_dz2 += dz * dz;
    if (z > c.top1) {
      c.top2 = c.top1;
      c.top1 = z;
    } else if (z > c.top2) {
      c.top2 = z;
    }
    if (z < c.bot1) {
      c.bot2 = c.bot1;
      c.bot1 = z;
    } else if (z < c.bot2) {
      c.bot2 = z;
    }
  }
  // The matcher's real noise in this frame: the median, over cells with enough points, of the
  // points' scatter about their cell mean against what the model predicts. Dim light, low
  // texture or sensor noise make it exceed 1; every sigma of the frame is then scaled up, so
  // a noisier frame is less certain, not falsely rough. Never below 1: the model is a floor.
  std::int32_t nr = 0;
  for (std::int32_t i = 0; i < used_; ++i) {
    const Acc& c = acc_[i];
    if (c.n < kMinPointsForScatter) continue;
    const float mean_dz = c.sum_dz / c.n;
    const float scatter = (c.sum_dz2 / c.n - mean_dz * mean_dz) * c.n / (c.n - 1);
    ratio_[nr++] = scatter / (c.sum_var / c.n);
  }
  float noise_scale = 1.0f;  // of the variances
  if (nr >= kMinCellsForScale) {
    std::nth_element(ratio_.get(), ratio_.get() + nr / 2, ratio_.get() + nr);
    noise_scale = std::max(1.0f, ratio_[nr / 2]);
  }
  stats->last_noise_scale = std::sqrt(noise_scale);
  stats->max_noise_scale = std::max(stats->max_noise_scale, stats->last_noise_scale);
  // Emit in first-met order and clear the table for the next frame (only the used slots).
  const std::int32_t m = std::min(used_, capacity);
  const float zf = static_cast<float>(z0);
  const auto per_measurement = static_cast<float>(config_.points_per_measurement);
  for (std::int32_t i = 0; i < m; ++i) {
    const Acc& c = acc_[i];
    HeightSample& s = out[i];
    s.x = c.x;
    s.y = c.y;
    const float mean = c.sum_wz / c.sum_w;
    s.mean_m = mean + zf;
    const float independent = std::max(1.0f, static_cast<float>(c.n) / per_measurement);
    const float point_var = noise_scale * c.sum_var / c.n;
    s.var_m2 = point_var / independent;
    // One point bounds nothing (it could be the one wild match): ±infinity, no evidence.
    const float margin = k * std::sqrt(point_var);
    s.top_m = c.n >= 2 ? c.top2 - margin + zf : -INFINITY;
    s.bottom_m = c.n >= 2 ? c.bot2 + margin + zf : INFINITY;
  }
  stats->cells_overflowed += static_cast<std::uint64_t>(used_ - m);
  // Clear only the used slots of the table, ready for the next frame.
  for (std::int32_t i = 0; i < used_; ++i) table_[acc_[i].slot] = -1;
  used_ = 0;
  *count = m;
  return Status::ok();
}

}  // namespace alight::kernels
