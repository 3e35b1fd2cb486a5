// assess_survey: overlapping blocks of a world-frame cloud through the planes stage's test
// into the landing grid (datasheet in survey_assess.hpp).
#include "alight/stages/survey_assess.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "alight/kernels/moving_least_squares.hpp"
#include "alight/types.hpp"

namespace alight::stages {

namespace {

struct LatticeSquare {  // one stride × stride square of the block lattice
  std::int64_t x = 0, y = 0;
  friend bool operator<(const LatticeSquare& a, const LatticeSquare& b) {
    return a.y != b.y ? a.y < b.y : a.x < b.x;
  }
  friend bool operator==(const LatticeSquare& a, const LatticeSquare& b) = default;
};

}  // namespace

Status assess_survey(const kernels::PointCloud& input_W, const SurveyAssessConfig& config,
                     kernels::GridMap* grid, SurveyAssessStats* stats,
                     const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
  if (grid == nullptr || !grid->configured())
    return Status(StatusCode::kInvalidArgument, "assess_survey: the grid is not configured");
  if (!(config.block_m >= 0.5 && config.block_m <= 1000.0))
    return Status::make(StatusCode::kOutOfRange, "assess_survey: block_m %g outside [0.5, 1000]",
                        config.block_m);
  if (!(config.mls_radius_m >= 0.0 && config.mls_radius_m <= 10.0))
    return Status::make(StatusCode::kOutOfRange, "assess_survey: mls_radius_m %g outside [0, 10]",
                        config.mls_radius_m);
  PlanesStage planes;
  ALIGHT_RETURN_IF_ERROR(planes.configure(config.planes));
  SurveyAssessStats st;
  for (std::size_t i = 0; i < input_W.size(); ++i)
    st.points_nonfinite += input_W.is_finite(i) ? 0 : 1;
  kernels::PointCloud smoothed;
  if (config.mls_radius_m > 0.0) {
    kernels::MovingLeastSquares mls;
    kernels::MovingLeastSquaresConfig mc;
    mc.search_radius_m = config.mls_radius_m;
    mc.polynomial_order = 2;
    mc.use_parallel = true;
    ALIGHT_RETURN_IF_ERROR(mls.configure(mc, input_W.size()));
    ALIGHT_RETURN_IF_ERROR(mls.run(input_W, smoothed));
    st.points_unsmoothed = input_W.size() - st.points_nonfinite - smoothed.size();
  }
  const kernels::PointCloud& cloud_W = config.mls_radius_m > 0.0 ? smoothed : input_W;
  const double stride = 0.5 * config.block_m;
  const bool labelled = config.use_labels && cloud_W.has_label;
  const std::size_t n = cloud_W.size();
  st.points = input_W.size();

  // Each finite point, keyed by its lattice square; sorted so that a block's four squares are
  // found by binary search.
  struct Keyed {
    LatticeSquare sq;
    std::uint32_t index;
  };
  std::vector<Keyed> keyed;
  keyed.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = cloud_W.x[i] + cloud_W.origin_m.x(), y = cloud_W.y[i] + cloud_W.origin_m.y();
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(cloud_W.z[i])) continue;
    if (labelled && !is_safe_class(static_cast<SemanticClass>(cloud_W.label[i])))
      ++st.points_unsafe_class;
    keyed.push_back({{static_cast<std::int64_t>(std::floor(x / stride)),
                      static_cast<std::int64_t>(std::floor(y / stride))},
                     static_cast<std::uint32_t>(i)});
  }
  std::sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
    return a.sq < b.sq || (a.sq == b.sq && a.index < b.index);
  });
  // Blocks: the lattice corner (x, y) covers squares x..x+1 × y..y+1, so a square's points
  // are in the blocks of corners (x-1..x, y-1..y).
  std::vector<LatticeSquare> corners;
  for (std::size_t k = 0; k < keyed.size(); ++k) {
    if (k > 0 && keyed[k].sq == keyed[k - 1].sq) continue;
    for (int dy = -1; dy <= 0; ++dy)
      for (int dx = -1; dx <= 0; ++dx) corners.push_back({keyed[k].sq.x + dx, keyed[k].sq.y + dy});
  }
  std::sort(corners.begin(), corners.end());
  corners.erase(std::unique(corners.begin(), corners.end()), corners.end());
  st.blocks = corners.size();

  Cloud safe, unsafe;
  safe.points.reserve(kMaxCloudPoints);
  unsafe.points.reserve(kMaxCloudPoints);
  Evidence e;
  e.xy_safe.resize(2 * kMaxCloudPoints);
  e.z_safe.resize(kMaxCloudPoints);
  e.xy_unsafe.resize(2 * kMaxCloudPoints);
  std::vector<std::uint32_t> members;
  kernels::GridDelta delta;
  std::uint64_t done = 0;
  for (const LatticeSquare& c : corners) {
    members.clear();
    for (int dy = 0; dy <= 1; ++dy) {
      const LatticeSquare row{c.x, c.y + dy};
      const LatticeSquare end{c.x + 2, c.y + dy};
      auto lo = std::lower_bound(keyed.begin(), keyed.end(), row,
                                 [](const Keyed& a, const LatticeSquare& s) { return a.sq < s; });
      for (; lo != keyed.end() && lo->sq < end; ++lo) members.push_back(lo->index);
    }
    // The block's own frame: centred on the block, so float coordinates stay precise.
    const Eigen::Vector3d centre((c.x + 1) * stride, (c.y + 1) * stride,
                                 cloud_W.z[members.front()] + cloud_W.origin_m.z());
    const Eigen::Vector3d shift = cloud_W.origin_m - centre;
    std::size_t step = 1;
    if (members.size() > kMaxCloudPoints) {
      step = (members.size() + kMaxCloudPoints - 1) / kMaxCloudPoints;
      ++st.blocks_subsampled;
    }
    safe.points.clear();
    unsafe.points.clear();
    for (std::size_t k = 0; k < members.size(); k += step) {
      const std::uint32_t i = members[k];
      const bool unsafe_class =
          labelled && !is_safe_class(static_cast<SemanticClass>(cloud_W.label[i]));
      Cloud& to = unsafe_class ? unsafe : safe;
      to.points.push_back(static_cast<float>(cloud_W.x[i] + shift.x()),
                          static_cast<float>(cloud_W.y[i] + shift.y()),
                          static_cast<float>(cloud_W.z[i] + shift.z()));
    }
    for (Cloud* cl : {&safe, &unsafe}) {
      cl->pose.T_W_B = Transform::Identity();
      cl->pose.T_W_B.translation() = centre;
    }
    ALIGHT_RETURN_IF_ERROR(planes.classify(safe, unsafe, &e));
    ALIGHT_RETURN_IF_ERROR(grid->update(e.xy_safe.data(), e.n_safe, e.xy_unsafe.data(), e.n_unsafe,
                                        &delta, e.z_safe.data()));
    st.planes_accepted += static_cast<std::uint64_t>(e.planes_accepted);
    st.planes_rejected += static_cast<std::uint64_t>(e.planes_rejected);
    st.safe_evidence += static_cast<std::uint64_t>(e.n_safe);
    st.unsafe_evidence += static_cast<std::uint64_t>(e.n_unsafe);
    if (progress) progress(++done, corners.size());
  }
  if (stats) *stats = st;
  return Status::ok();
}

}  // namespace alight::stages
