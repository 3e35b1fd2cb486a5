// HeightBinner: one frame's stereo points → per-cell height evidence in the world frame, with
// the uncertainty each point carries from the rig (the input of GridMap::fuse_heights).
//
// Datasheet
//   Inputs   points p_S in the left stereo frame S (PointCloud x, y, z plus origin), each with
//            its depth standard deviation σ_z (metres, σ_z = z²·σ_d / (f·B)); T_W_S.
//   Method   A stereo error moves a point along its viewing ray: δp ≈ (δz / z)·p_S. So the
//            height error of a point is σ_h = σ_z·|(R_W_S·p_S)_z| / z. Points whose σ_h
//            exceeds max_sigma_m are no evidence. Per cell of cell_size_m in W:
//              mean    the 1/σ_h²-weighted mean height;
//              var     mean(σ_h²) / max(1, n / points_per_measurement): the stereo errors
//                      of neighbouring pixels are correlated over the matcher's block, so a
//                      cell holds one independent measurement per block (block_size² /
//                      pixel_stride² points), not one per point;
//              top     the second highest z − k·σ_h, k = confidence_sigmas: a lower bound
//                      on the cell's highest surface that one wild point cannot raise;
//              bottom  the second lowest z + k·σ_h, likewise an upper bound on the lowest.
//            Self-calibration: when the points scatter about their cell means more than the
//            model predicts (the median ratio over the frame's cells with ≥ 8 points, e.g. in
//            dim light or on low texture), every σ of the frame is scaled up by that ratio
//            (never down): a noisier frame is less certain, not falsely rough.
//            With one point, top is −∞ and bottom +∞ (no bound).
//   Outputs  HeightSample per observed cell, in the order cells were first met (deterministic).
//   Memory   max_cells · 56 B of accumulators and ratios + a hash table of 2·max_cells int32,
//   reserved by
//            configure(). A frame that meets more than max_cells cells drops the points of the
//            extra cells (counted in cells_overflowed()).
//   Threads  not thread-safe (one scratch). run() does not allocate, lock or throw.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>

#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

struct HeightBinnerConfig {
  double cell_size_m = 0.1;
  double max_sigma_m = 0.25;  // points less certain than this in height give no evidence
  double points_per_measurement = 12.25;  // points sharing one stereo error (7² px / 2² px)
  double confidence_sigmas = 3.0;         // k of the top and bottom bounds
  std::int32_t max_cells = 1 << 16;
};

struct HeightBinnerStats {
  std::uint64_t points_in = 0;
  std::uint64_t too_uncertain = 0;  // σ_h > max_sigma_m
  std::uint64_t non_finite = 0;
  std::uint64_t cells_overflowed = 0;
  float last_noise_scale = 1.0f;  // the last frame's sigma scale (observed / modelled noise)
  float max_noise_scale = 1.0f;
};

class HeightBinner {
 public:
  Status configure(const HeightBinnerConfig& config);
  const HeightBinnerConfig& config() const { return config_; }

  // Bins `points` (in S, with sigma_z[i] per point) into at most `capacity` samples of
  // `out`; *count receives how many were written.
  Status run(const PointCloud& points, const float* sigma_z, const Eigen::Isometry3d& T_W_S,
             HeightSample* out, std::int32_t capacity, std::int32_t* count,
             HeightBinnerStats* stats);

 private:
  struct Acc {
    std::int32_t x, y, n;
    std::uint32_t slot;  // its hash-table entry, cleared after the frame
    float sum_w, sum_wz, sum_var;
    float z_ref, sum_dz, sum_dz2;  // scatter about the first point
    float top1, top2, bot1, bot2;  // the two highest and two lowest heights
  };
  HeightBinnerConfig config_;
  std::unique_ptr<Acc[]> acc_;
  std::unique_ptr<float[]> ratio_;         // per-cell observed / modelled scatter, for the median
  std::unique_ptr<std::int32_t[]> table_;  // -1 = empty, else index into acc_
  std::uint32_t mask_ = 0;
  std::int32_t used_ = 0;
};

}  // namespace alight::kernels
