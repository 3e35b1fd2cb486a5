#include "alight/stages/geometry_stages.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace alight::stages {

using engine::ParamTable;

// --- voxel -----------------------------------------------------------------------------

void VoxelStage::declare(ParamTable<Config>& t) {
  t.add("leaf_size_m", &Config::leaf_size_m, "m", "voxel edge length", 1e-4, 100.0);
  t.add("min_points_per_voxel", &Config::min_points_per_voxel, "points",
        "voxels with fewer points are dropped", 1, 1e6);
}
Status VoxelStage::configure(const Config& c) {
  kernels::VoxelGridConfig k;
  k.leaf_size_m = Eigen::Vector3f::Constant(static_cast<float>(c.leaf_size_m));
  k.min_points_per_voxel = c.min_points_per_voxel;
  return kernel_.configure(k, kMaxCloudPoints);
}

// --- outliers --------------------------------------------------------------------------

void OutliersStage::declare(ParamTable<Config>& t) {
  t.add("mean_k", &Config::mean_k, "points", "neighbours averaged per point", 1, 1000);
  t.add("stddev_mul", &Config::stddev_mul, "", "threshold = mean + stddev_mul * sigma", 0, 100);
}
Status OutliersStage::configure(const Config& c) {
  kernels::StatisticalOutlierRemovalConfig k;
  k.mean_k = c.mean_k;
  k.stddev_mul = c.stddev_mul;
  return kernel_.configure(k, kMaxCloudPoints);
}
Status OutliersStage::process(engine::Context& ctx) {
  const Status s = filter(ctx);
  if (s.code() != StatusCode::kFailedPrecondition) return s;  // too few points, or not
  ++sparse_frames_;
  auto m = out.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "outliers: pool exhausted");
  m->points.clear();
  m->pose = in.get().pose;
  out.publish(std::move(m));
  return Status::ok();
}

// --- mls -------------------------------------------------------------------------------

void MlsStage::declare(ParamTable<Config>& t) {
  t.add("search_radius_m", &Config::search_radius_m, "m", "neighbourhood radius", 1e-4, 100.0);
  t.add("polynomial_order", &Config::polynomial_order, "", "fitted surface order", 0, 2);
}
Status MlsStage::configure(const Config& c) {
  kernels::MovingLeastSquaresConfig k;
  k.search_radius_m = c.search_radius_m;
  k.polynomial_order = c.polynomial_order;
  return kernel_.configure(k, kMaxCloudPoints);
}
Status MlsStage::process(engine::Context& ctx) {
  if (!ctx.degraded()) return filter(ctx);
  // Degraded: smoothing is the most expendable step; pass the points through.
  auto m = out.acquire();
  if (!m)
    return Status::make(StatusCode::kResourceExhausted, "%s: pool exhausted",
                        ctx.node_name().c_str());
  const Cloud& c = in.get();
  m->points.resize(c.points.size());
  std::copy(c.points.x.begin(), c.points.x.end(), m->points.x.begin());
  std::copy(c.points.y.begin(), c.points.y.end(), m->points.y.begin());
  std::copy(c.points.z.begin(), c.points.z.end(), m->points.z.begin());
  m->points.width = static_cast<std::uint32_t>(c.points.size());
  m->points.height = 1;
  m->points.origin_m = c.points.origin_m;
  m->pose = c.pose;
  out.publish(std::move(m));
  return Status::ok();
}

// --- veto ----------------------------------------------------------------------------

void VetoStage::declare(ParamTable<Config>& t) {
  t.add("cell_size_m", &Config::cell_size_m, "m", "cell edge; must equal the grid's", 0.01, 10);
  t.add("max_height_sigma_m", &Config::max_height_sigma_m, "m",
        "points less certain than this in height give no height evidence", 1e-3, 100);
  t.add("points_per_measurement", &Config::points_per_measurement, "points",
        "points that share one stereo error (block_size^2 / pixel_stride^2 of the matcher "
        "and the cloud stage)",
        1, 1e6);
  t.add("confidence_sigmas", &Config::confidence_sigmas, "sigma",
        "margin of the per-cell top and bottom bounds", 0, 10);
}
Status VetoStage::configure(const Config& c) {
  config_ = c;
  kernels::HeightBinnerConfig k;
  k.cell_size_m = c.cell_size_m;
  k.max_sigma_m = c.max_height_sigma_m;
  k.points_per_measurement = c.points_per_measurement;
  k.confidence_sigmas = c.confidence_sigmas;
  k.max_cells = kMaxHeightCells;
  return binner_.configure(k);
}
Status VetoStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  T_B_S_ = rig->T_B_S;
  sc.board().put<double>(kBoardHeightsCell, std::make_shared<const double>(config_.cell_size_m));
  const double cell = config_.cell_size_m;
  heights.set_slot_init([cell](Heights& h) {
    h.cells.resize(kMaxHeightCells);
    h.cell_size_m = cell;
  });
  return Status::ok();
}
Status VetoStage::process(engine::Context& ctx) {
  auto h = heights.acquire();
  if (!h) return Status(StatusCode::kResourceExhausted, "veto: pool exhausted");
  const Cloud& c = raw.get();
  if (c.sigma_m.size() != c.points.size())
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: the raw cloud carries %zu sigmas for %zu points (connect the cloud "
                        "stage's raw output)",
                        ctx.node_name().c_str(), c.sigma_m.size(), c.points.size());
  const Eigen::Isometry3d T_W_S(c.pose.T_W_B.matrix() * T_B_S_.matrix());
  ALIGHT_RETURN_IF_ERROR(binner_.run(c.points, c.sigma_m.data(), T_W_S, h->cells.data(),
                                     static_cast<std::int32_t>(h->cells.size()), &h->n, &stats_));
  h->pose = c.pose;
  heights.publish(std::move(h));
  return Status::ok();
}

std::string VetoStage::report_text() const {
  char buf[300];
  std::snprintf(buf, sizeof(buf),
                "veto: %llu points, %llu too uncertain, %llu non-finite, %llu in cells beyond "
                "capacity; noise scale last %.2f, max %.2f\n",
                static_cast<unsigned long long>(stats_.points_in),
                static_cast<unsigned long long>(stats_.too_uncertain),
                static_cast<unsigned long long>(stats_.non_finite),
                static_cast<unsigned long long>(stats_.cells_overflowed),
                static_cast<double>(stats_.last_noise_scale),
                static_cast<double>(stats_.max_noise_scale));
  return buf;
}
std::string VetoStage::report_json() const {
  char buf[300];
  std::snprintf(buf, sizeof(buf),
                "{\"points\": %llu, \"too_uncertain\": %llu, \"non_finite\": %llu, "
                "\"cells_overflowed\": %llu, \"noise_scale_last\": %.4f, "
                "\"noise_scale_max\": %.4f}",
                static_cast<unsigned long long>(stats_.points_in),
                static_cast<unsigned long long>(stats_.too_uncertain),
                static_cast<unsigned long long>(stats_.non_finite),
                static_cast<unsigned long long>(stats_.cells_overflowed),
                static_cast<double>(stats_.last_noise_scale),
                static_cast<double>(stats_.max_noise_scale));
  return buf;
}

// --- planes ----------------------------------------------------------------------------

void PlanesStage::declare(ParamTable<Config>& t) {
  t.add("max_slope_deg", &Config::max_slope_deg, "deg", "steepest landable plane", 0, 90);
  t.add("distance_threshold_m", &Config::distance_threshold_m, "m",
        "roughness: farthest a safe point may lie from its plane", 1e-4, 10);
  t.add("max_planes", &Config::max_planes, "planes", "planes extracted per frame", 1,
        static_cast<double>(kMaxPlanes));
  t.add("min_plane_extent_m", &Config::min_plane_extent_m, "m",
        "a landable plane's inliers span at least this along x and y in W", 0, 100);
  t.add("min_inliers", &Config::min_inliers, "points", "smallest plane kept", 3, 1e6);
  t.add("max_iterations", &Config::max_iterations, "", "RANSAC hypotheses per plane", 1, 1e6);
  t.add("seed", &Config::seed, "", "RANSAC seed (reproducible results)", 0, 9e18);
  t.add("off_plane_unsafe", &Config::off_plane_unsafe,
        "a safe-class point on no plane is unsafe evidence (false: no evidence, for graphs "
        "whose grid judges terrain from the veto's raw heights)");
}
Status PlanesStage::configure(const Config& c) {
  config_ = c;
  kernels::RansacPlaneConfig k;
  k.distance_threshold_m = c.distance_threshold_m;
  k.max_iterations = c.max_iterations;
  k.max_planes = c.max_planes;
  k.min_inliers = c.min_inliers;
  k.seed = static_cast<std::uint64_t>(c.seed);
  k.use_axis = true;
  k.axis = Eigen::Vector3d::UnitZ();  // world z, against gravity
  k.axis_eps_deg = c.max_slope_deg;
  world_.reserve(kMaxCloudPoints);
  return ransac_.configure(k, kMaxCloudPoints);
}
Status PlanesStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  T_B_S_ = rig->T_B_S;
  evidence.set_slot_init([](Evidence& e) {
    e.xy_safe.resize(2 * kMaxCloudPoints);
    e.z_safe.resize(kMaxCloudPoints);
    e.xy_unsafe.resize(2 * kMaxCloudPoints);
  });
  return Status::ok();
}

Status PlanesStage::process(engine::Context&) {
  auto e = evidence.acquire();
  if (!e) return Status(StatusCode::kResourceExhausted, "planes: pool exhausted");
  ALIGHT_RETURN_IF_ERROR(classify(safe.get(), unsafe.get(), &*e));
  evidence.publish(std::move(e));
  return Status::ok();
}

Status PlanesStage::classify(const Cloud& s, const Cloud& u, Evidence* e) {
  if (e->z_safe.size() < kMaxCloudPoints || e->xy_safe.size() < 2 * kMaxCloudPoints ||
      e->xy_unsafe.size() < 2 * kMaxCloudPoints)
    return Status(StatusCode::kInvalidArgument, "planes: evidence arrays below capacity");
  const Eigen::Matrix4d T_W_S = (s.pose.T_W_B * T_B_S_).matrix();
  const Eigen::Matrix3f R = T_W_S.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3d t =
      T_W_S.topRightCorner<3, 1>() + T_W_S.topLeftCorner<3, 3>() * s.points.origin_m;
  // World coordinates relative to the drone's position keep float precision far from the
  // origin; the evidence is written back in absolute metres.
  const Eigen::Vector3d origin = s.pose.T_W_B.translation();
  const Eigen::Vector3f t_rel = (t - origin).cast<float>();
  const std::size_t n = s.points.size();
  // Every per-point array (world_, the RANSAC assignment, the evidence) holds kMaxCloudPoints.
  if (n > kMaxCloudPoints)
    return Status::make(StatusCode::kResourceExhausted,
                        "planes: %zu safe points exceed the capacity of %zu (raise the voxel "
                        "leaf size or the pixel stride)",
                        n, kMaxCloudPoints);
  world_.resize(n);
  world_.origin_m = origin;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p =
        R * Eigen::Vector3f(s.points.x[i], s.points.y[i], s.points.z[i]) + t_rel;
    world_.x[i] = p.x();
    world_.y[i] = p.y();
    world_.z[i] = p.z();
  }
  world_.width = static_cast<std::uint32_t>(n);
  world_.height = 1;
  ALIGHT_RETURN_IF_ERROR(ransac_.run(world_));

  // A plane is landable if it is level enough and its inliers span at least
  // min_plane_extent_m along both world axes: a smaller one (a box top, a step) cannot hold
  // the landing patch, and calling its points safe would put safe cells next to a drop.
  const auto& assignment = ransac_.assignment();
  const auto& planes = ransac_.planes();
  const std::size_t np = std::min<std::size_t>(planes.size(), kMaxPlanes);
  std::array<float, kMaxPlanes> x0, x1, y0, y1;
  x0.fill(INFINITY);
  y0.fill(INFINITY);
  x1.fill(-INFINITY);
  y1.fill(-INFINITY);
  for (std::size_t i = 0; i < n && i < assignment.size(); ++i) {
    const std::int32_t p = assignment[i];
    if (p < 0 || static_cast<std::size_t>(p) >= np) continue;
    x0[p] = std::min(x0[p], world_.x[i]);
    x1[p] = std::max(x1[p], world_.x[i]);
    y0[p] = std::min(y0[p], world_.y[i]);
    y1[p] = std::max(y1[p], world_.y[i]);
  }
  const double max_slope = config_.max_slope_deg * M_PI / 180.0;
  const float min_extent = static_cast<float>(config_.min_plane_extent_m);
  std::array<bool, kMaxPlanes> landable{};
  int accepted = 0, rejected = 0;
  for (std::size_t p = 0; p < np; ++p) {
    landable[p] = planes[p].slope_rad <= max_slope && x1[p] - x0[p] >= min_extent &&
                  y1[p] - y0[p] >= min_extent;
    (landable[p] ? accepted : rejected)++;
  }
  std::int32_t ns = 0, nu = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(world_.x[i])) continue;
    const std::int32_t p = i < assignment.size() ? assignment[i] : -1;
    const bool on_plane = p >= 0 && static_cast<std::size_t>(p) < np;
    // With the grid's terrain test downstream, a point on no plane is no evidence: it may be
    // noise, a surface RANSAC had no plane left for, or a real obstacle, and the terrain test
    // decides which on the raw heights. Without it (the paper's rule), it is unsafe.
    if (!on_plane && !config_.off_plane_unsafe) continue;
    const bool ok = on_plane && landable[p];
    const double x = world_.x[i] + origin.x(), y = world_.y[i] + origin.y();
    if (ok) {
      e->xy_safe[2 * ns] = static_cast<float>(x);
      e->xy_safe[2 * ns + 1] = static_cast<float>(y);
      e->z_safe[ns++] = static_cast<float>(world_.z[i] + origin.z());
    } else {
      e->xy_unsafe[2 * nu] = static_cast<float>(x);
      e->xy_unsafe[2 * nu++ + 1] = static_cast<float>(y);
    }
  }
  // Unsafe-class points: into W, as evidence only (no plane fit).
  const Eigen::Matrix4d T_W_Su = (u.pose.T_W_B * T_B_S_).matrix();
  const Eigen::Matrix3d Ru = T_W_Su.topLeftCorner<3, 3>();
  const Eigen::Vector3d tu = T_W_Su.topRightCorner<3, 1>() + Ru * u.points.origin_m;
  const std::size_t cap = e->xy_unsafe.size() / 2;
  for (std::size_t i = 0; i < u.points.size() && static_cast<std::size_t>(nu) < cap; ++i) {
    const Eigen::Vector3d p =
        Ru * Eigen::Vector3d(u.points.x[i], u.points.y[i], u.points.z[i]) + tu;
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) continue;
    e->xy_unsafe[2 * nu] = static_cast<float>(p.x());
    e->xy_unsafe[2 * nu++ + 1] = static_cast<float>(p.y());
  }
  e->n_safe = ns;
  e->n_unsafe = nu;
  e->planes_accepted = accepted;
  e->planes_rejected = rejected;
  e->pose = s.pose;
  return Status::ok();
}

}  // namespace alight::stages
