// Simulator: trajectory, odometry noise, rig and per-frame rendering (see simulator.hpp).
// Rows are rendered in packets of World::kPacket pixels: ray directions, casts
// (World::cast_packet), shading, the far-ground noise of the rays that leave the map, texture,
// sensor noise and stores each run over the packet,
// four pixels at a time with SSE2 where that pays, the texture and sensor-noise passes eight at a
// time with AVX2 where the CPU has it (sim::World::use_avx2(), checked once at run time); every
// lane performs the scalar expression's float operations in the same order, so the bytes are
// those of the plain per-pixel loop on either path.
#include "alight/drivers/simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/core.hpp>

#include "noise.hpp"
#include "sse2_lanes.hpp"
#include "world.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if ALIGHT_SIM_AVX2
#include <immintrin.h>
#endif

namespace alight::drivers {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr TimeNs kStartNs = kNsPerSec;  // first pose at t = 1 s: timestamps never 0

Eigen::Matrix3d rpy_to_matrix(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

// The flight as a polyline at constant altitude (or the waypoints' own heights).
std::vector<Eigen::Vector3d> sim::path_polyline(const PathSpec& p) {
  std::vector<Eigen::Vector3d> pts;
  switch (p.type) {
    case PathType::kFigure8: {
      const int per_lap = 720, laps = std::max(1, p.laps);
      for (int k = 0; k <= per_lap * laps; ++k) {
        const double th = 2.0 * kPi * k / per_lap;
        pts.emplace_back(p.center[0] + 0.5 * p.size[0] * std::sin(th),
                         p.center[1] + 0.5 * p.size[1] * std::sin(2.0 * th), p.altitude_m);
      }
      break;
    }
    case PathType::kLawnmower: {
      const double x0 = p.center[0] - 0.5 * p.size[0], x1 = p.center[0] + 0.5 * p.size[0];
      const double y0 = p.center[1] - 0.5 * p.size[1];
      const int lines = std::max(1, static_cast<int>(p.size[1] / std::max(0.1, p.spacing_m)) + 1);
      for (int l = 0; l < lines; ++l) {
        const double y = y0 + l * p.size[1] / std::max(1, lines - 1);
        const bool fwd = (l % 2) == 0;
        pts.emplace_back(fwd ? x0 : x1, y, p.altitude_m);
        pts.emplace_back(fwd ? x1 : x0, y, p.altitude_m);
      }
      break;
    }
    case PathType::kWaypoints:
      for (const auto& w : p.points) pts.emplace_back(w[0], w[1], w[2]);
      break;
  }
  return pts;
}

Simulator::Simulator() = default;
Simulator::~Simulator() = default;

RigCalibration make_calibration(const CameraRigSpec& r) {
  RigCalibration c;
  c.left.width = c.right.width = r.width;
  c.left.height = c.right.height = r.height;
  c.left.fx = c.right.fx = r.fx;
  c.left.fy = c.right.fy = r.fy;
  c.left.cx = c.right.cx = r.cx;
  c.left.cy = c.right.cy = r.cy;
  c.rgb.width = r.rgb_width;
  c.rgb.height = r.rgb_height;
  c.rgb.fx = r.rgb_fx;
  c.rgb.fy = r.rgb_fy;
  c.rgb.cx = r.rgb_cx;
  c.rgb.cy = r.rgb_cy;
  c.baseline_m = r.baseline_m;
  c.T_RGB_S = Transform::Identity();
  c.T_RGB_S.linear() = rpy_to_matrix(r.rgb_rpy_deg[0] * kDegToRad, r.rgb_rpy_deg[1] * kDegToRad,
                                     r.rgb_rpy_deg[2] * kDegToRad);
  c.T_RGB_S.translation() =
      Eigen::Vector3d(r.rgb_translation_m[0], r.rgb_translation_m[1], r.rgb_translation_m[2]);
  // Body: x forward, y left, z up. Camera pitched down by pitch_deg from looking forward;
  // image x points to the body's right.
  const double th = r.pitch_deg * kDegToRad;
  Eigen::Matrix3d R_B_S;
  R_B_S.col(0) = Eigen::Vector3d(0, -1, 0);
  R_B_S.col(2) = Eigen::Vector3d(std::cos(th), 0, -std::sin(th));
  R_B_S.col(1) = R_B_S.col(2).cross(R_B_S.col(0));
  c.T_B_S = Transform::Identity();
  c.T_B_S.linear() = R_B_S;
  c.T_B_S.translation() = Eigen::Vector3d(r.offset_m[0], r.offset_m[1], r.offset_m[2]);
  return c;
}

Status Simulator::create(const Scenario& scenario, std::unique_ptr<Simulator>* out) {
  const CameraRigSpec& r = scenario.rig;
  if (r.width < 8 || r.height < 8 || r.width > 8192 || r.height > 8192 || r.rgb_width < 8 ||
      r.rgb_height < 8 || r.rgb_width > 8192 || r.rgb_height > 8192)
    return Status(StatusCode::kOutOfRange, "rig: image sizes must be in [8, 8192]");
  if (!(r.fx > 0 && r.fy > 0 && r.rgb_fx > 0 && r.rgb_fy > 0 && r.baseline_m > 0))
    return Status(StatusCode::kOutOfRange, "rig: focal lengths and baseline_m must be > 0");
  const PathSpec& p = scenario.path;
  if (!(p.speed_mps > 0 && p.camera_rate_hz > 0 && p.pose_rate_hz >= p.camera_rate_hz &&
        p.pose_rate_hz <= 10000))
    return Status(StatusCode::kOutOfRange,
                  "path: need speed_mps > 0, 0 < camera_rate_hz <= pose_rate_hz <= 10000");
  auto sim = std::unique_ptr<Simulator>(new Simulator());
  sim->scenario_ = scenario;
  sim->calib_ = make_calibration(r);
  sim->world_ = std::make_unique<sim::World>();
  ALIGHT_RETURN_IF_ERROR(sim->world_->build(scenario));

  // Poses at pose_rate_hz along the polyline at constant speed.
  const std::vector<Eigen::Vector3d> pts = sim::path_polyline(p);
  if (pts.empty()) return Status(StatusCode::kInvalidArgument, "path: no waypoints");
  std::vector<double> arc(pts.size(), 0.0);
  for (std::size_t k = 1; k < pts.size(); ++k) arc[k] = arc[k - 1] + (pts[k] - pts[k - 1]).norm();
  const double duration_s = arc.back() / p.speed_mps;
  const TimeNs pose_period_ns = static_cast<TimeNs>(std::llround(1e9 / p.pose_rate_hz));
  const std::size_t num_poses = static_cast<std::size_t>(duration_s * p.pose_rate_hz) + 1;
  if (num_poses > 10'000'000)
    return Status(StatusCode::kOutOfRange, "path: longer than 10 million poses");
  sim->truth_.resize(num_poses);
  sim->odometry_.resize(num_poses);
  std::size_t seg = 0;
  sim::Rng rng(sim::mix64(scenario.seed + 0x0d0ULL));
  const OdometryNoise& on = scenario.odometry;
  const double dt = 1.0 / p.pose_rate_hz, sqrt_dt = std::sqrt(dt);
  Eigen::Vector3d drift = Eigen::Vector3d::Zero();
  double yaw_drift = 0.0;
  double last_yaw = p.yaw_deg * kDegToRad;
  for (std::size_t k = 0; k < num_poses; ++k) {
    const double s = std::min(arc.back(), k * dt * p.speed_mps);
    while (seg + 2 < pts.size() && arc[seg + 1] < s) ++seg;
    const double len = std::max(1e-12, arc[seg + 1 < pts.size() ? seg + 1 : seg] - arc[seg]);
    const Eigen::Vector3d a = pts[seg], b = pts[std::min(seg + 1, pts.size() - 1)];
    const double u = std::clamp((s - arc[seg]) / len, 0.0, 1.0);
    const Eigen::Vector3d pos = a + u * (b - a);
    double yaw = p.yaw_deg * kDegToRad;
    if (p.yaw_follow && (b - a).head<2>().norm() > 1e-9) {
      yaw = std::atan2(b.y() - a.y(), b.x() - a.x());
      last_yaw = yaw;
    } else if (p.yaw_follow) {
      yaw = last_yaw;
    }
    Pose& t = sim->truth_[k];
    t.stamp_ns = kStartNs + static_cast<TimeNs>(k) * pose_period_ns;
    t.T_W_B = Transform::Identity();
    t.T_W_B.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    t.T_W_B.translation() = pos;
    // Odometry: random-walk drift plus white noise; the truth renders the images.
    for (int c = 0; c < 3; ++c) drift[c] += on.drift_m_per_sqrt_s * sqrt_dt * rng.normal();
    yaw_drift += on.yaw_drift_deg_per_s * kDegToRad * sqrt_dt * rng.normal();
    Eigen::Vector3d white(rng.normal(), rng.normal(), rng.normal());
    const double yaw_white = on.yaw_noise_deg * kDegToRad * rng.normal();
    Pose& o = sim->odometry_[k];
    o.stamp_ns = t.stamp_ns;
    o.T_W_B = Transform::Identity();
    o.T_W_B.linear() =
        Eigen::AngleAxisd(yaw + yaw_drift + yaw_white, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    o.T_W_B.translation() = pos + drift + on.position_noise_m * white;
  }
  // Frames at camera_rate_hz, each snapped to the nearest pose.
  const double ratio = p.pose_rate_hz / p.camera_rate_hz;
  for (std::size_t f = 0;; ++f) {
    const std::size_t k = static_cast<std::size_t>(std::llround(f * ratio));
    if (k >= num_poses) break;
    sim->frame_pose_index_.push_back(k);
    sim->frame_stamps_ns_.push_back(sim->truth_[k].stamp_ns);
  }
  // Ray tables: direction of each pixel centre in the camera frame, z = 1.
  auto rays = [](const PinholeCamera& cam, std::vector<float>* out) {
    out->resize(static_cast<std::size_t>(cam.width) * cam.height * 2);
    std::size_t n = 0;
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        (*out)[n++] = static_cast<float>((u - cam.cx) / cam.fx);
        (*out)[n++] = static_cast<float>((v - cam.cy) / cam.fy);
      }
  };
  rays(sim->calib_.left, &sim->rays_left_);
  rays(sim->calib_.rgb, &sim->rays_rgb_);
  ALIGHT_RETURN_IF_ERROR(sim->add_walkers());
  *out = std::move(sim);
  return Status::ok();
}

// ---- Walkers ----

Status Simulator::add_walkers() {
  const Scenario& s = scenario_;
  std::vector<Walker> all = s.walkers;
  if (s.intruder) {
    Walker w;
    w.radius_m = s.intruder->radius_m;
    w.height_m = s.intruder->height_m;
    w.speed_mps = s.intruder->speed_mps;
    all.push_back(w);
  }
  // Off the map by more than any walker's footprint (radius_m <= 5 m, below).
  park_ = Eigen::Vector2d(s.world.origin_m[0] - 50.0, s.world.origin_m[1] - 50.0);
  for (std::size_t k = 0; k < all.size(); ++k) {
    const Walker& w = all[k];
    bool finite = std::isfinite(w.start[0]) && std::isfinite(w.start[1]);
    for (const auto& p : w.path) finite &= std::isfinite(p[0]) && std::isfinite(p[1]);
    if (!finite || !(w.radius_m > 0 && w.radius_m <= 5) || !(w.height_m > 0 && w.height_m <= 10) ||
        !(w.speed_mps > 0 && w.speed_mps <= 20) || !(w.start_s >= 0) ||
        (s.intruder && !(s.intruder->start_offset_m >= 0)))
      return Status::make(StatusCode::kOutOfRange,
                          "walkers[%zu]: need finite points, radius_m in (0, 5], height_m in "
                          "(0, 10], speed_mps in (0, 20], start_s >= 0",
                          k);
    if (world_->add_walker(w.radius_m, w.height_m) != static_cast<int>(k))
      return Status(StatusCode::kResourceExhausted, "walkers: more than 65000 objects");
    WalkerScript script;
    script.spec = w;
    script.parked = s.intruder && k + 1 == all.size();
    walkers_.push_back(script);
  }
  if (s.intruder) intruder_ = all.size() - 1;
  set_time(frame_stamps_ns_.front());
  return Status::ok();
}

namespace {

// Where a walk back and forth along the polyline start, path... puts a walker `walked_m`
// metres after it set off.
Eigen::Vector2d along_path(const Walker& w, double walked_m) {
  const Eigen::Vector2d start(w.start[0], w.start[1]);
  if (w.path.empty() || !(walked_m > 0)) return start;
  double total = 0.0;
  Eigen::Vector2d prev = start;
  for (const auto& p : w.path) {
    const Eigen::Vector2d q(p[0], p[1]);
    total += (q - prev).norm();
    prev = q;
  }
  if (!(total > 0)) return start;
  double s = std::fmod(walked_m, 2.0 * total);  // exact: a pure function of the time
  if (s > total) s = 2.0 * total - s;           // on the way back
  prev = start;
  for (const auto& p : w.path) {
    const Eigen::Vector2d q(p[0], p[1]);
    const double len = (q - prev).norm();
    if (s <= len && len > 0) return prev + (q - prev) * (s / len);
    s -= len;
    prev = q;
  }
  return prev;
}

}  // namespace

Eigen::Vector2d Simulator::script_position(const WalkerScript& w, TimeNs t, bool* visible) const {
  *visible = true;
  // The last leg sent that has begun by t.
  for (auto it = w.legs.rbegin(); it != w.legs.rend(); ++it) {
    if (t < it->t_start) continue;
    const Eigen::Vector2d d = it->to - it->from;
    const double len = d.norm();
    const double walked = w.spec.speed_mps * static_cast<double>(t - it->t_start) * 1e-9;
    return walked >= len ? it->to : Eigen::Vector2d(it->from + d * (walked / len));
  }
  if (w.parked) {
    *visible = false;
    return park_;
  }
  const double t_s = static_cast<double>(t - frame_stamps_ns_.front()) * 1e-9;
  return along_path(w.spec, w.spec.speed_mps * (t_s - w.spec.start_s));
}

void Simulator::set_time(TimeNs t) {
  for (std::size_t k = 0; k < walkers_.size(); ++k) {
    WalkerScript& w = walkers_[k];
    bool visible = false;
    const Eigen::Vector2d p = script_position(w, t, &visible);
    if (w.placed && p == w.at && visible == w.visible) continue;  // standing still: no work
    w.at = p;
    w.visible = visible;
    w.placed = true;
    world_->place_walker(static_cast<int>(k), p.x(), p.y());
  }
}

// The intruder's way onto (x, y): offset_m long, from the side of the world's centre first,
// then turning by 45° steps either way, the first that starts on the map and keeps the
// walker's footprint off static obstacles all the way; else the first that starts on the map;
// else the first, clamped onto the map.
Eigen::Vector2d Simulator::intruder_entry(const Walker& spec, double offset_m, double x,
                                          double y) const {
  const sim::World& w = *world_;
  const double cell = w.cell_m(), r = spec.radius_m;
  const double lo_x = w.x0() + r + cell, hi_x = w.x0() + (w.nx() - 1) * cell - r - cell;
  const double lo_y = w.y0() + r + cell, hi_y = w.y0() + (w.ny() - 1) * cell - r - cell;
  const double cx = w.x0() + 0.5 * (w.nx() - 1) * cell, cy = w.y0() + 0.5 * (w.ny() - 1) * cell;
  const double a0 = std::hypot(cx - x, cy - y) > 1e-9 ? std::atan2(cy - y, cx - x) : 0.0;
  auto clear = [&](const Eigen::Vector2d& from) {
    const Eigen::Vector2d to(x, y);
    const int steps = std::max(1, static_cast<int>(std::ceil((to - from).norm() / cell)));
    const int n = static_cast<int>(std::ceil(r / cell));
    for (int s = 0; s <= steps; ++s) {
      const Eigen::Vector2d c = from + (to - from) * (static_cast<double>(s) / steps);
      const int ci = static_cast<int>(std::lround((c.x() - w.x0()) / cell));
      const int cj = static_cast<int>(std::lround((c.y() - w.y0()) / cell));
      for (int j = std::max(0, cj - n); j <= std::min(w.ny() - 1, cj + n); ++j)
        for (int i = std::max(0, ci - n); i <= std::min(w.nx() - 1, ci + n); ++i) {
          const double dx = w.x0() + i * cell - c.x(), dy = w.y0() + j * cell - c.y();
          if (dx * dx + dy * dy <= r * r && w.static_obstacle(i, j)) return false;
        }
    }
    return true;
  };
  std::optional<Eigen::Vector2d> on_map;
  for (int k = 0; k < 8; ++k) {
    const int turn = (k + 1) / 2 * (k % 2 ? 1 : -1);  // 0, +1, -1, +2, -2, +3, -3, +4
    const double a = a0 + turn * kPi / 4.0;
    const Eigen::Vector2d p(x + offset_m * std::cos(a), y + offset_m * std::sin(a));
    if (p.x() < lo_x || p.x() > hi_x || p.y() < lo_y || p.y() > hi_y) continue;
    if (clear(p)) return p;
    if (!on_map) on_map = p;
  }
  if (on_map) return *on_map;
  return Eigen::Vector2d(std::clamp(x + offset_m * std::cos(a0), lo_x, std::max(lo_x, hi_x)),
                         std::clamp(y + offset_m * std::sin(a0), lo_y, std::max(lo_y, hi_y)));
}

void Simulator::send_walker(std::size_t k, double x, double y, TimeNs t_start) {
  WalkerScript& w = walkers_[k];
  bool visible = false;
  Eigen::Vector2d from = script_position(w, t_start, &visible);
  if (!visible)
    from =
        intruder_entry(w.spec, scenario_.intruder ? scenario_.intruder->start_offset_m : 0.0, x, y);
  WalkerLeg leg;
  leg.t_start = t_start;
  leg.from = from;
  leg.to = Eigen::Vector2d(x, y);
  w.legs.push_back(leg);
}

namespace {

// Horizontal distance from (x, y) to an obstacle's footprint (0 inside it).
double footprint_distance(const Obstacle& o, double x, double y) {
  switch (o.type) {
    case ObstacleType::kBox:
    case ObstacleType::kVehicle: {
      const double c = std::cos(o.yaw_deg * kDegToRad), s = std::sin(o.yaw_deg * kDegToRad);
      const double dx = x - o.center[0], dy = y - o.center[1];
      const double qx = std::abs(c * dx + s * dy) - 0.5 * o.size[0];
      const double qy = std::abs(-s * dx + c * dy) - 0.5 * o.size[1];
      return std::hypot(std::max(qx, 0.0), std::max(qy, 0.0));
    }
    case ObstacleType::kWall: {
      const double wx = o.to[0] - o.from[0], wy = o.to[1] - o.from[1];
      const double px = x - o.from[0], py = y - o.from[1];
      const double u =
          std::clamp((px * wx + py * wy) / std::max(1e-12, wx * wx + wy * wy), 0.0, 1.0);
      return std::max(0.0, std::hypot(px - u * wx, py - u * wy) - 0.5 * o.thickness_m);
    }
    default:
      return std::max(0.0, std::hypot(x - o.center[0], y - o.center[1]) - o.radius_m);
  }
}

}  // namespace

double Simulator::nearest_person_m(double x, double y) const {
  double best = std::numeric_limits<double>::infinity();
  for (const WalkerScript& w : walkers_)
    if (w.visible)
      best = std::min(best, std::max(0.0, (w.at - Eigen::Vector2d(x, y)).norm() - w.spec.radius_m));
  for (const Obstacle& o : world_->obstacles())
    if (o.cls == SemanticClass::kPeopleAnimals) best = std::min(best, footprint_distance(o, x, y));
  return best;
}

Pose Simulator::true_pose(std::size_t i) const {
  return truth_[frame_pose_index_[i]];
}
Pose Simulator::odometry_pose(std::size_t i) const {
  return odometry_[frame_pose_index_[i]];
}

Simulator::Clearance Simulator::path_clearance(double radius_m) const {
  Clearance c;
  c.min_m = std::numeric_limits<double>::infinity();
  const double step = world_->cell_m();
  const int n = static_cast<int>(std::ceil(radius_m / step));
  Eigen::Vector3d last = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  for (const Pose& p : truth_) {
    const Eigen::Vector3d t = p.T_W_B.translation();
    // Poses 100 Hz apart are ~2 cm apart: sample one per height-map cell of travel.
    if ((t - last).cwiseAbs().maxCoeff() < step) continue;
    last = t;
    double top = -std::numeric_limits<double>::infinity();
    for (int j = -n; j <= n; ++j)
      for (int i = -n; i <= n; ++i) {
        if ((i * i + j * j) * step * step > radius_m * radius_m) continue;
        top = std::max(
            top, static_cast<double>(world_->height_bilinear(t.x() + i * step, t.y() + j * step)));
      }
    if (t.z() - top < c.min_m) {
      c.min_m = t.z() - top;
      c.at_W = t;
    }
  }
  return c;
}

double Simulator::height_at(double x, double y) const {
  return world_->height_bilinear(x, y);
}

SemanticClass Simulator::class_at(double x, double y) const {
  const int i = std::clamp(static_cast<int>(std::lround((x - world_->x0()) / world_->cell_m())), 0,
                           world_->nx() - 1);
  const int j = std::clamp(static_cast<int>(std::lround((y - world_->y0()) / world_->cell_m())), 0,
                           world_->ny() - 1);
  return world_->cls(i, j);
}

Status Simulator::render(std::size_t index, Frame& out) const {
  if (index >= num_frames())
    return Status::make(StatusCode::kOutOfRange, "simulator: frame %zu of %zu", index,
                        num_frames());
  render_at(truth_[frame_pose_index_[index]].T_W_B, index, frame_stamps_ns_[index], out);
  out.pose = odometry_[frame_pose_index_[index]];
  return Status::ok();
}

namespace {

struct CameraPose {
  float R[9];
  float o[3];
};

CameraPose to_camera_pose(const Transform& T_W_C) {
  CameraPose c;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) c.R[3 * r + k] = static_cast<float>(T_W_C.linear()(r, k));
    c.o[r] = static_cast<float>(T_W_C.translation()[r]);
  }
  return c;
}

// Fine surface detail evaluated per pixel in world coordinates: stereo needs texture at the
// scale of a few pixels. z enters the coordinates so that vertical faces are textured too.
inline float detail(const sim::Hit& h, std::uint32_t seed) {
  const float n = sim::value_noise(h.x * 60.f + h.z * 37.f, h.y * 60.f - h.z * 41.f, seed);
  return 0.78f + 0.44f * n;
}

inline std::uint8_t to_u8(float v) {
  return static_cast<std::uint8_t>(v <= 0.f ? 0.f : (v >= 255.f ? 255.f : v + 0.5f));
}

inline float sensor_noise(int u, int v, std::uint32_t seed, float amplitude) {
  const std::uint32_t h = sim::hash2(u, v, seed);
  return amplitude * (static_cast<float>(h >> 24) * (2.0f / 255.0f) - 1.0f);
}

// What a ray sees when it leaves the height map: ceiling, far ground or sky.
inline SemanticClass background(const Scenario& s, float oz, float dx, float dy, float dz, float ox,
                                float oy, float* t_out, float* grey, float rgb[3]) {
  if (s.world.indoor && dz > 0.f) {
    const float t = (static_cast<float>(s.world.ceiling_m) - oz) / dz;
    const float x = ox + t * dx, y = oy + t * dy;
    const float fx = x * 0.25f - static_cast<float>(sim::floor_to_int(x * 0.25f));
    const float fy = y * (1.f / 3.f) - static_cast<float>(sim::floor_to_int(y * (1.f / 3.f)));
    *t_out = t;
    if (fx > 0.4f && fx < 0.6f && fy > 0.3f && fy < 0.7f) {
      *grey = 250.f;
      rgb[0] = rgb[1] = 250.f;
      rgb[2] = 240.f;
      return SemanticClass::kLight;
    }
    const float n = 140.f + 60.f * sim::value_noise(x * 8.f, y * 8.f, 71u);
    *grey = n;
    rgb[0] = rgb[1] = rgb[2] = n;
    return SemanticClass::kBuildings;
  }
  if (dz < 0.f) {
    const float t = -oz / dz;
    const float x = ox + t * dx, y = oy + t * dy;
    const float n = sim::fbm(x * 0.5f, y * 0.5f, 2, 93u);
    *t_out = t;
    rgb[0] = 70.f + 60.f * n;
    rgb[1] = 85.f + 60.f * n;
    rgb[2] = 55.f + 40.f * n;
    *grey = 0.299f * rgb[0] + 0.587f * rgb[1] + 0.114f * rgb[2];
    return SemanticClass::kBackground;
  }
  const float len2 = dx * dx + dy * dy + dz * dz;
  const float up = dz * dz / len2;  // sin^2 of elevation
  *t_out = 0.f;
  rgb[0] = 150.f + 60.f * up;
  rgb[1] = 180.f + 40.f * up;
  rgb[2] = 225.f + 20.f * up;
  *grey = 0.299f * rgb[0] + 0.587f * rgb[1] + 0.114f * rgb[2];
  return SemanticClass::kSky;
}

// Per-pixel passes of the renderer over a packet of n pixels of one row, four at a time with
// SSE2 where available. Each lane performs the scalar expression's float operations in the same
// order (no FMA: drivers/ builds with -ffp-contract=off), so both paths give the same bits.
#if defined(__SSE2__)
using sim::floor_int4;
using sim::select;
// Low 32 bits of the lane-wise product (SSE2 has only the 32 x 32 -> 64 bit multiply).
inline __m128i mullo4(__m128i a, __m128i b) {
  const __m128i even = _mm_mul_epu32(a, b);
  const __m128i odd = _mm_mul_epu32(_mm_srli_epi64(a, 32), _mm_srli_epi64(b, 32));
  return _mm_unpacklo_epi32(_mm_shuffle_epi32(even, _MM_SHUFFLE(0, 0, 2, 0)),
                            _mm_shuffle_epi32(odd, _MM_SHUFFLE(0, 0, 2, 0)));
}
inline __m128i hash_finalise4(__m128i h) {
  h = _mm_xor_si128(h, _mm_srli_epi32(h, 16));
  h = mullo4(h, _mm_set1_epi32(static_cast<int>(0x7feb352du)));
  h = _mm_xor_si128(h, _mm_srli_epi32(h, 15));
  h = mullo4(h, _mm_set1_epi32(static_cast<int>(0x846ca68bu)));
  return _mm_xor_si128(h, _mm_srli_epi32(h, 16));
}
// sim::value_noise for four points.
inline __m128 value_noise4(__m128 x, __m128 y, std::uint32_t seed) {
  const __m128i ix = floor_int4(x), iy = floor_int4(y);
  const __m128 three = _mm_set1_ps(3.f), two = _mm_set1_ps(2.f);
  __m128 fx = _mm_sub_ps(x, _mm_cvtepi32_ps(ix)), fy = _mm_sub_ps(y, _mm_cvtepi32_ps(iy));
  fx = _mm_mul_ps(_mm_mul_ps(fx, fx), _mm_sub_ps(three, _mm_mul_ps(two, fx)));
  fy = _mm_mul_ps(_mm_mul_ps(fy, fy), _mm_sub_ps(three, _mm_mul_ps(two, fy)));
  const __m128i kx = _mm_set1_epi32(static_cast<int>(sim::kHashX));
  const __m128i ky = _mm_set1_epi32(static_cast<int>(sim::kHashY));
  const __m128i hx0 = mullo4(ix, kx), hx1 = _mm_add_epi32(hx0, kx);
  const __m128i hy0 = mullo4(iy, ky), hy1 = _mm_add_epi32(hy0, ky);
  const __m128i hs = _mm_set1_epi32(static_cast<int>(seed * sim::kHashSeed));
  const __m128 scale = _mm_set1_ps(1.0f / 16777216.0f);
  auto corner = [&](__m128i a, __m128i b) {
    const __m128i h = hash_finalise4(_mm_xor_si128(_mm_xor_si128(a, b), hs));
    return _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(h, 8)), scale);
  };
  const __m128 v00 = corner(hx0, hy0), v10 = corner(hx1, hy0);
  const __m128 v01 = corner(hx0, hy1), v11 = corner(hx1, hy1);
  const __m128 a = _mm_add_ps(v00, _mm_mul_ps(_mm_sub_ps(v10, v00), fx));
  const __m128 b = _mm_add_ps(v01, _mm_mul_ps(_mm_sub_ps(v11, v01), fx));
  return _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), fy));
}
// sim::fbm(x[k], y[k], 2, seed) for k < m, four at a time: the far ground of background().
void far_ground_noises(const float* x, const float* y, int m, std::uint32_t seed, float* out) {
  int k = 0;
  for (; k + 4 <= m; k += 4) {
    const __m128 vx = _mm_loadu_ps(x + k), vy = _mm_loadu_ps(y + k);
    const __m128 two = _mm_set1_ps(2.f);
    __m128 sum =
        _mm_add_ps(_mm_setzero_ps(), _mm_mul_ps(_mm_set1_ps(0.5f), value_noise4(vx, vy, seed)));
    sum = _mm_add_ps(
        sum, _mm_mul_ps(_mm_set1_ps(0.25f),
                        value_noise4(_mm_mul_ps(vx, two), _mm_mul_ps(vy, two), seed + 977u)));
    _mm_storeu_ps(out + k, _mm_div_ps(sum, _mm_set1_ps(0.5f + 0.25f)));
  }
  for (; k < m; ++k) out[k] = sim::fbm(x[k], y[k], 2, seed);
}
// to_u8 for four values, stored as four bytes.
inline void store_u8x4(__m128 v, std::uint8_t* out) {
  const __m128 zero = _mm_setzero_ps(), top = _mm_set1_ps(255.f);
  const __m128 r = select(_mm_cmple_ps(v, zero), zero,
                          select(_mm_cmpge_ps(v, top), top, _mm_add_ps(v, _mm_set1_ps(0.5f))));
  const __m128i i = _mm_cvttps_epi32(r);
  const __m128i b = _mm_packus_epi16(_mm_packs_epi32(i, i), _mm_setzero_si128());
  const int word = _mm_cvtsi128_si32(b);
  std::memcpy(out, &word, 4);
}
#endif

#if ALIGHT_SIM_AVX2
// details() and sensor_noises() eight pixels at a time (AVX2, on the AVX2 path of
// sim::World::use_avx2()): the same lane-wise operations as the SSE2 passes above, with the
// native 32-bit multiply; the tails go through the SSE2 / scalar passes.
#pragma GCC push_options
#pragma GCC target("avx2")
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // the helpers below are inlined, never an ABI edge
inline __m256i hash_finalise8(__m256i h) {
  h = _mm256_xor_si256(h, _mm256_srli_epi32(h, 16));
  h = _mm256_mullo_epi32(h, _mm256_set1_epi32(static_cast<int>(0x7feb352du)));
  h = _mm256_xor_si256(h, _mm256_srli_epi32(h, 15));
  h = _mm256_mullo_epi32(h, _mm256_set1_epi32(static_cast<int>(0x846ca68bu)));
  return _mm256_xor_si256(h, _mm256_srli_epi32(h, 16));
}
inline __m256i floor_int8(__m256 v) {  // sim::floor_int4
  const __m256i i = _mm256_cvttps_epi32(v);
  return _mm256_add_epi32(i,
                          _mm256_castps_si256(_mm256_cmp_ps(v, _mm256_cvtepi32_ps(i), _CMP_LT_OS)));
}
inline __m256 value_noise8(__m256 x, __m256 y, std::uint32_t seed) {  // value_noise4
  const __m256i ix = floor_int8(x), iy = floor_int8(y);
  const __m256 three = _mm256_set1_ps(3.f), two = _mm256_set1_ps(2.f);
  __m256 fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(ix)),
         fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(iy));
  fx = _mm256_mul_ps(_mm256_mul_ps(fx, fx), _mm256_sub_ps(three, _mm256_mul_ps(two, fx)));
  fy = _mm256_mul_ps(_mm256_mul_ps(fy, fy), _mm256_sub_ps(three, _mm256_mul_ps(two, fy)));
  const __m256i kx = _mm256_set1_epi32(static_cast<int>(sim::kHashX));
  const __m256i ky = _mm256_set1_epi32(static_cast<int>(sim::kHashY));
  const __m256i hx0 = _mm256_mullo_epi32(ix, kx), hx1 = _mm256_add_epi32(hx0, kx);
  const __m256i hy0 = _mm256_mullo_epi32(iy, ky), hy1 = _mm256_add_epi32(hy0, ky);
  const __m256i hs = _mm256_set1_epi32(static_cast<int>(seed * sim::kHashSeed));
  const __m256 scale = _mm256_set1_ps(1.0f / 16777216.0f);
  auto corner = [&](__m256i a, __m256i b) {
    const __m256i h = hash_finalise8(_mm256_xor_si256(_mm256_xor_si256(a, b), hs));
    return _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(h, 8)), scale);
  };
  const __m256 v00 = corner(hx0, hy0), v10 = corner(hx1, hy0);
  const __m256 v01 = corner(hx0, hy1), v11 = corner(hx1, hy1);
  const __m256 a = _mm256_add_ps(v00, _mm256_mul_ps(_mm256_sub_ps(v10, v00), fx));
  const __m256 b = _mm256_add_ps(v01, _mm256_mul_ps(_mm256_sub_ps(v11, v01), fx));
  return _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), fy));
}
// The first n - n % 8 of details(); returns how many were done.
int details8(const float* x, const float* y, const float* z, int n, std::uint32_t seed,
             float* out) {
  const __m256 c60 = _mm256_set1_ps(60.f), c37 = _mm256_set1_ps(37.f), c41 = _mm256_set1_ps(41.f);
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    const __m256 vx = _mm256_loadu_ps(x + k), vy = _mm256_loadu_ps(y + k);
    const __m256 vz = _mm256_loadu_ps(z + k);
    const __m256 nx = _mm256_add_ps(_mm256_mul_ps(vx, c60), _mm256_mul_ps(vz, c37));
    const __m256 ny = _mm256_sub_ps(_mm256_mul_ps(vy, c60), _mm256_mul_ps(vz, c41));
    const __m256 v = value_noise8(nx, ny, seed);
    _mm256_storeu_ps(out + k,
                     _mm256_add_ps(_mm256_set1_ps(0.78f), _mm256_mul_ps(_mm256_set1_ps(0.44f), v)));
  }
  return k;
}
// The first n - n % 8 of sensor_noises(); returns how many were done.
int sensor_noises8(int u0, int v, int n, std::uint32_t seed, float amplitude, float* out) {
  const __m256i base = _mm256_set1_epi32(
      static_cast<int>(static_cast<std::uint32_t>(v) * sim::kHashY ^ seed * sim::kHashSeed));
  const __m256i kx = _mm256_set1_epi32(static_cast<int>(sim::kHashX));
  const __m256 amp = _mm256_set1_ps(amplitude), s = _mm256_set1_ps(2.0f / 255.0f);
  const __m256 one = _mm256_set1_ps(1.f);
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    const __m256i u =
        _mm256_add_epi32(_mm256_set1_epi32(u0 + k), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    const __m256i h = hash_finalise8(_mm256_xor_si256(_mm256_mullo_epi32(u, kx), base));
    const __m256 f = _mm256_cvtepi32_ps(_mm256_srli_epi32(h, 24));
    _mm256_storeu_ps(out + k, _mm256_mul_ps(amp, _mm256_sub_ps(_mm256_mul_ps(f, s), one)));
  }
  return k;
}
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif

// World directions of the n pixels whose (x/z, y/z) camera rays are interleaved in ray.
inline void ray_directions(const CameraPose& cp, const float* ray, int n, float* dx, float* dy,
                           float* dz) {
  int k = 0;
#if defined(__SSE2__)
  const __m128 r0 = _mm_set1_ps(cp.R[0]), r1 = _mm_set1_ps(cp.R[1]), r2 = _mm_set1_ps(cp.R[2]);
  const __m128 r3 = _mm_set1_ps(cp.R[3]), r4 = _mm_set1_ps(cp.R[4]), r5 = _mm_set1_ps(cp.R[5]);
  const __m128 r6 = _mm_set1_ps(cp.R[6]), r7 = _mm_set1_ps(cp.R[7]), r8 = _mm_set1_ps(cp.R[8]);
  for (; k + 4 <= n; k += 4) {
    const __m128 a = _mm_loadu_ps(ray + 2 * k), b = _mm_loadu_ps(ray + 2 * k + 4);
    const __m128 rx = _mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0));
    const __m128 ry = _mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1));
    _mm_storeu_ps(dx + k, _mm_add_ps(_mm_add_ps(_mm_mul_ps(r0, rx), _mm_mul_ps(r1, ry)), r2));
    _mm_storeu_ps(dy + k, _mm_add_ps(_mm_add_ps(_mm_mul_ps(r3, rx), _mm_mul_ps(r4, ry)), r5));
    _mm_storeu_ps(dz + k, _mm_add_ps(_mm_add_ps(_mm_mul_ps(r6, rx), _mm_mul_ps(r7, ry)), r8));
  }
#endif
  for (; k < n; ++k) {
    const float rx = ray[2 * k], ry = ray[2 * k + 1];
    dx[k] = cp.R[0] * rx + cp.R[1] * ry + cp.R[2];
    dy[k] = cp.R[3] * rx + cp.R[4] * ry + cp.R[5];
    dz[k] = cp.R[6] * rx + cp.R[7] * ry + cp.R[8];
  }
}

// detail() at the n points (x, y, z)[k].
inline void details(const float* x, const float* y, const float* z, int n, std::uint32_t seed,
                    float* out, bool avx2) {
  int k = 0;
#if ALIGHT_SIM_AVX2
  if (avx2) k = details8(x, y, z, n, seed, out);
#else
  (void)avx2;
#endif
#if defined(__SSE2__)
  const __m128 c60 = _mm_set1_ps(60.f), c37 = _mm_set1_ps(37.f), c41 = _mm_set1_ps(41.f);
  for (; k + 4 <= n; k += 4) {
    const __m128 vx = _mm_loadu_ps(x + k), vy = _mm_loadu_ps(y + k), vz = _mm_loadu_ps(z + k);
    const __m128 nx = _mm_add_ps(_mm_mul_ps(vx, c60), _mm_mul_ps(vz, c37));
    const __m128 ny = _mm_sub_ps(_mm_mul_ps(vy, c60), _mm_mul_ps(vz, c41));
    const __m128 v = value_noise4(nx, ny, seed);
    _mm_storeu_ps(out + k, _mm_add_ps(_mm_set1_ps(0.78f), _mm_mul_ps(_mm_set1_ps(0.44f), v)));
  }
#endif
  for (; k < n; ++k) {
    sim::Hit h;
    h.x = x[k];
    h.y = y[k];
    h.z = z[k];
    out[k] = detail(h, seed);
  }
}

// sensor_noise() of pixels (u0 + k, v), k < n.
inline void sensor_noises(int u0, int v, int n, std::uint32_t seed, float amplitude, float* out,
                          bool avx2) {
  int k = 0;
#if ALIGHT_SIM_AVX2
  if (avx2) k = sensor_noises8(u0, v, n, seed, amplitude, out);
#else
  (void)avx2;
#endif
#if defined(__SSE2__)
  const __m128i base = _mm_set1_epi32(
      static_cast<int>(static_cast<std::uint32_t>(v) * sim::kHashY ^ seed * sim::kHashSeed));
  const __m128i kx = _mm_set1_epi32(static_cast<int>(sim::kHashX));
  const __m128 amp = _mm_set1_ps(amplitude), s = _mm_set1_ps(2.0f / 255.0f), one = _mm_set1_ps(1.f);
  for (; k + 4 <= n; k += 4) {
    const __m128i u = _mm_add_epi32(_mm_set1_epi32(u0 + k), _mm_setr_epi32(0, 1, 2, 3));
    const __m128i h = hash_finalise4(_mm_xor_si128(mullo4(u, kx), base));
    const __m128 f = _mm_cvtepi32_ps(_mm_srli_epi32(h, 24));
    _mm_storeu_ps(out + k, _mm_mul_ps(amp, _mm_sub_ps(_mm_mul_ps(f, s), one)));
  }
#endif
  for (; k < n; ++k) out[k] = sensor_noise(u0 + k, v, seed, amplitude);
}

// out[k] = to_u8((is_hit[k] ? colour[k] * d[k] : colour[k]) + noise[k]) at out[k * stride].
inline void compose(const float* colour, const float* d, const std::uint8_t* is_hit,
                    const float* noise, int n, std::uint8_t* out, int stride) {
  int k = 0;
#if defined(__SSE2__)
  for (; k + 4 <= n; k += 4) {
    std::int32_t hit_word;
    std::memcpy(&hit_word, is_hit + k, 4);
    const __m128i hit8 = _mm_cvtsi32_si128(hit_word);
    const __m128i hit32 =
        _mm_unpacklo_epi16(_mm_unpacklo_epi8(hit8, _mm_setzero_si128()), _mm_setzero_si128());
    const __m128 mask = _mm_castsi128_ps(_mm_cmpgt_epi32(hit32, _mm_setzero_si128()));
    const __m128 c = _mm_loadu_ps(colour + k);
    const __m128 v =
        _mm_add_ps(select(mask, _mm_mul_ps(c, _mm_loadu_ps(d + k)), c), _mm_loadu_ps(noise + k));
    if (stride == 1) {
      store_u8x4(v, out + k);
    } else {
      std::uint8_t b[4];
      store_u8x4(v, b);
      for (int l = 0; l < 4; ++l) out[(k + l) * stride] = b[l];
    }
  }
#endif
  for (; k < n; ++k) {
    const float c = is_hit[k] ? colour[k] * d[k] : colour[k];
    out[k * stride] = to_u8(c + noise[k]);
  }
}

}  // namespace

void Simulator::render_at(const Transform& T_W_B, std::uint64_t seq, TimeNs stamp_ns,
                          Frame& out) const {
  const RigCalibration& c = calib_;
  out.seq = seq;
  out.stamp_ns = stamp_ns;
  out.left.create(c.left.height, c.left.width, CV_8UC1);
  out.right.create(c.right.height, c.right.width, CV_8UC1);
  out.depth.create(c.left.height, c.left.width, CV_32FC1);
  out.rgb.create(c.rgb.height, c.rgb.width, CV_8UC3);
  out.labels.create(c.rgb.height, c.rgb.width, CV_8UC1);
  out.pose.stamp_ns = stamp_ns;
  out.pose.T_W_B = T_W_B;

  const Transform T_W_S = T_W_B * c.T_B_S;
  Transform T_W_R = T_W_S;
  T_W_R.translation() = T_W_S * Eigen::Vector3d(c.baseline_m, 0, 0);
  const Transform T_W_RGB = T_W_S * c.T_RGB_S.inverse();
  const CameraPose cams[3] = {to_camera_pose(T_W_S), to_camera_pose(T_W_R),
                              to_camera_pose(T_W_RGB)};
  const std::uint32_t tex_seed = static_cast<std::uint32_t>(sim::mix64(scenario_.seed + 17));
  const std::uint32_t frame_seed =
      static_cast<std::uint32_t>(sim::mix64(scenario_.seed ^ (seq + 1)));
  const float noise_amp = static_cast<float>(scenario_.image_noise);
  const sim::World& w = *world_;
  const bool avx2 = sim::World::use_avx2();

  for (int cam = 0; cam < 3; ++cam) {
    const CameraPose& cp = cams[cam];
    const PinholeCamera& pc = cam == 2 ? c.rgb : c.left;
    const float* ray = cam == 2 ? rays_rgb_.data() : rays_left_.data();
    const std::uint32_t nseed = frame_seed + 7919u * static_cast<std::uint32_t>(cam);
    const float* const ray_table = ray;
    auto world_dir = [&](int u, int v, float* d) {
      const float* r = ray_table + 2 * (static_cast<std::size_t>(v) * pc.width + u);
      d[0] = cp.R[0] * r[0] + cp.R[1] * r[1] + cp.R[2];
      d[1] = cp.R[3] * r[0] + cp.R[4] * r[1] + cp.R[5];
      d[2] = cp.R[6] * r[0] + cp.R[7] * r[1] + cp.R[8];
    };
    // Per kTile x kTile pixel tile: a bound on the heights its rays can hit (World::tile_top).
    constexpr int kTile = 8;
    std::array<float, 8192 / kTile + 1> tile_tops;
    constexpr int kPacket = sim::World::kPacket;
    sim::Hit hits[kPacket];  // outside the loops: Hit's initialisers are not free
    for (int v = 0; v < pc.height; ++v) {
      if (v % kTile == 0 && !reference_caster_) {
        const int v1 = std::min(v + kTile, pc.height) - 1;
        for (int u0 = 0; u0 < pc.width; u0 += kTile) {
          const int u1 = std::min(u0 + kTile, pc.width) - 1;
          float corners[4][3];
          world_dir(u0, v, corners[0]);
          world_dir(u1, v, corners[1]);
          world_dir(u0, v1, corners[2]);
          world_dir(u1, v1, corners[3]);
          tile_tops[u0 / kTile] = w.tile_top(cp.o, corners);
        }
      }
      std::uint8_t* grey_row = cam == 0 ? out.left.ptr<std::uint8_t>(v)
                                        : (cam == 1 ? out.right.ptr<std::uint8_t>(v) : nullptr);
      float* depth_row = cam == 0 ? out.depth.ptr<float>(v) : nullptr;
      std::uint8_t* rgb_row = cam == 2 ? out.rgb.ptr<std::uint8_t>(v) : nullptr;
      std::uint8_t* label_row = cam == 2 ? out.labels.ptr<std::uint8_t>(v) : nullptr;
      // The row in packets: directions, casts, shading, texture, sensor noise, stores.
      static_assert(kPacket % kTile == 0);
      for (int u0 = 0; u0 < pc.width; u0 += kPacket) {
        const int n = std::min(kPacket, pc.width - u0);
        float dx[kPacket], dy[kPacket], dz[kPacket], top[kPacket];
        ray_directions(cp, ray_table + 2 * (static_cast<std::size_t>(v) * pc.width + u0), n, dx, dy,
                       dz);
        std::uint8_t is_hit[kPacket];
        if (reference_caster_) {
          for (int k = 0; k < n; ++k)
            is_hit[k] = w.cast_reference(cp.o[0], cp.o[1], cp.o[2], dx[k], dy[k], dz[k], &hits[k]);
        } else {
          // u0 is a multiple of kTile: one bound per kTile rays.
          for (int k = 0; k < n; k += kTile)
            std::fill_n(top + k, std::min(kTile, n - k), tile_tops[(u0 + k) / kTile]);
          w.cast_packet(cp.o, dx, dy, dz, top, n, hits, is_hit);
        }
        // Shaded albedo of the hits (colour[c] for channel c: grey, or r, g, b), or the
        // background's final colour; hit points for the texture (0 for misses).
        float colour[3][kPacket], depth[kPacket], hx[kPacket], hy[kPacket], hz[kPacket];
        std::uint8_t cls[kPacket];
        w.shade_packet(hits, is_hit, n, cam == 2);
#if defined(__SSE2__)
        float far_x[kPacket], far_y[kPacket];
        int far_k[kPacket], far_count = 0;
#endif
        for (int k = 0; k < n; ++k) {
          sim::Hit& hit = hits[k];
          if (is_hit[k]) {
            depth[k] = hit.t;
            hx[k] = hit.x;
            hy[k] = hit.y;
            hz[k] = hit.z;
            if (cam == 2) {
              colour[0][k] = hit.r;
              colour[1][k] = hit.g;
              colour[2][k] = hit.b;
              cls[k] = static_cast<std::uint8_t>(w.vertex_class(hit.vertex));
            } else {
              colour[0][k] = hit.grey;
            }
#if defined(__SSE2__)
          } else if (dz[k] < 0.f) {
            // The far ground of background(), its noise four rays at a time below.
            const float t = -cp.o[2] / dz[k];
            const float x = cp.o[0] + t * dx[k], y = cp.o[1] + t * dy[k];
            far_x[far_count] = x * 0.5f;
            far_y[far_count] = y * 0.5f;
            far_k[far_count++] = k;
            depth[k] = t;
            hx[k] = hy[k] = hz[k] = 0.f;
#endif
          } else {
            float t = 0.f, grey = 0.f, rgb[3] = {0.f, 0.f, 0.f};
            const SemanticClass c = background(scenario_, cp.o[2], dx[k], dy[k], dz[k], cp.o[0],
                                               cp.o[1], &t, &grey, rgb);
            depth[k] = t;
            hx[k] = hy[k] = hz[k] = 0.f;
            if (cam == 2) {
              colour[0][k] = rgb[0];
              colour[1][k] = rgb[1];
              colour[2][k] = rgb[2];
              cls[k] = static_cast<std::uint8_t>(c);
            } else {
              colour[0][k] = grey;
            }
          }
        }
#if defined(__SSE2__)
        float far_noise[kPacket];
        far_ground_noises(far_x, far_y, far_count, 93u, far_noise);
        for (int f = 0; f < far_count; ++f) {  // background()'s far-ground colours
          const int k = far_k[f];
          const float nf = far_noise[f];
          const float rgb[3] = {70.f + 60.f * nf, 85.f + 60.f * nf, 55.f + 40.f * nf};
          if (cam == 2) {
            colour[0][k] = rgb[0];
            colour[1][k] = rgb[1];
            colour[2][k] = rgb[2];
            cls[k] = static_cast<std::uint8_t>(SemanticClass::kBackground);
          } else {
            colour[0][k] = 0.299f * rgb[0] + 0.587f * rgb[1] + 0.114f * rgb[2];
          }
        }
#endif
        float d[kPacket], noise[kPacket];
        details(hx, hy, hz, n, tex_seed, d, avx2);
        sensor_noises(u0, v, n, nseed, noise_amp, noise, avx2);
        if (cam == 2) {
          std::uint8_t* bgr = rgb_row + 3 * u0;
          compose(colour[2], d, is_hit, noise, n, bgr + 0, 3);  // BGR
          compose(colour[1], d, is_hit, noise, n, bgr + 1, 3);
          compose(colour[0], d, is_hit, noise, n, bgr + 2, 3);
          std::memcpy(label_row + u0, cls, static_cast<std::size_t>(n));
        } else {
          compose(colour[0], d, is_hit, noise, n, grey_row + u0, 1);
          if (depth_row) std::memcpy(depth_row + u0, depth, sizeof(float) * n);
        }
      }
    }
  }
}

}  // namespace alight::drivers
