#include "alight/kernels/statistical_outlier_removal.hpp"

#include <cmath>

#ifdef ALIGHT_HAVE_TBB
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#endif

namespace alight::kernels {

Status StatisticalOutlierRemoval::configure(const StatisticalOutlierRemovalConfig& config,
                                            std::size_t max_points) {
  if (config.mean_k < 1)
    return Status::make(StatusCode::kInvalidArgument, "outliers: mean_k = %d must be >= 1",
                        config.mean_k);
  if (!std::isfinite(config.stddev_mul))
    return Status(StatusCode::kInvalidArgument, "outliers: stddev_mul must be finite");
  config_ = config;
  grid_.reserve(max_points);
  distances_.reserve(max_points);
  scratch_.reserve(max_points + 4);
  knn_sq_dist_.resize(static_cast<std::size_t>(config.mean_k) + 1);
  configured_ = true;
  return Status::ok();
}

Status StatisticalOutlierRemoval::run(const PointCloud& in, PointCloud& out) {
  if (!configured_)
    return Status(StatusCode::kFailedPrecondition, "outliers: run before configure");
  out.copy_layout_from(in);
  out.has_normals = in.has_normals;
  out.clear();
  mean_ = stddev_ = threshold_ = 0;
  const int k1 = config_.mean_k + 1;
  ALIGHT_RETURN_IF_ERROR(grid_.build_for_knn(in, k1));
  const std::size_t n_valid = grid_.size();
  if (n_valid == 0) return Status::ok();  // empty or all-NaN: nothing to keep
  if (n_valid < static_cast<std::size_t>(k1))
    return Status::make(StatusCode::kFailedPrecondition,
                        "outliers: %zu finite points, need more than mean_k = %d", n_valid,
                        config_.mean_k);
  const std::size_t n = in.size();
  // Non-finite points keep 0 (PCL's convention); the others are visited in cell order.
  distances_.assign(n, 0.0f);
  const std::vector<std::uint32_t>& order = grid_.cell_order();

  scratch_.resize(n_valid + 4);  // the search left-packs four lanes at a time
  auto mean_distance = [&](std::size_t i, float* scratch, float* d2, float& radius_hint) {
    const int found = grid_.nearest_k_sq_dist(in.x[i], in.y[i], in.z[i], k1, d2, scratch,
                                              radius_hint, NeighborGrid::KnnOrder::kAny);
    // PCL averages ranks 1..k (the nearest, normally the point itself, is skipped), summing
    // in ascending order; here in the search's order: the double sums differ by ~1e-16
    // relative, far below the float the mean is rounded to.
    int nearest = 0;
    for (int j = 1; j < found; ++j) nearest = d2[j] < d2[nearest] ? j : nearest;
    double sum = 0;
    for (int j = 0; j < found; ++j)
      sum += j == nearest ? 0.0 : std::sqrt(static_cast<double>(d2[j]));
    return static_cast<float>(sum / config_.mean_k);
  };

  bool done = false;
#ifdef ALIGHT_HAVE_TBB
  if (config_.use_parallel && n >= 20000) {
    struct Scratch {
      std::vector<float> candidates;
      std::vector<float> d2;
    };
    tbb::enumerable_thread_specific<Scratch> scratch([&] {
      return Scratch{std::vector<float>(n_valid + 4), std::vector<float>(k1)};
    });
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, n, 2048), [&](const tbb::blocked_range<std::size_t>& r) {
          Scratch& s = scratch.local();
          float radius_hint = 0.0f;
          for (std::size_t i = r.begin(); i < r.end(); ++i)
            distances_[i] = in.is_finite(i)
                                ? mean_distance(i, s.candidates.data(), s.d2.data(), radius_hint)
                                : 0.0f;
        });
    done = true;
  }
#endif
  if (!done) {
    float radius_hint = 0.0f;  // neighbouring queries have similar k-th distances
    for (std::uint32_t i : order)
      distances_[i] = mean_distance(i, scratch_.data(), knn_sq_dist_.data(), radius_hint);
  }

  double sum = 0, sq_sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float d = distances_[i];
    sum += d;
    sq_sum += d * d;  // float square, as PCL
  }
  const double nv = static_cast<double>(n_valid);
  mean_ = sum / nv;
  const double variance = n_valid > 1 ? (sq_sum - sum * sum / nv) / (nv - 1.0) : 0.0;
  stddev_ = std::sqrt(std::max(0.0, variance));
  threshold_ = mean_ + config_.stddev_mul * stddev_;

  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i)
    kept += (in.is_finite(i) && !(distances_[i] > threshold_)) ? 1 : 0;
  out.resize(kept);
  std::size_t o = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!in.is_finite(i) || distances_[i] > threshold_) continue;
    out.x[o] = in.x[i];
    out.y[o] = in.y[i];
    out.z[o] = in.z[i];
    out.copy_attributes(in, i, o);
    if (out.has_normals) {
      out.normal_x[o] = in.normal_x[i];
      out.normal_y[o] = in.normal_y[i];
      out.normal_z[o] = in.normal_z[i];
      out.curvature[o] = in.curvature[i];
    }
    ++o;
  }
  return Status::ok();
}

}  // namespace alight::kernels
