// keep_flight_clear: fits a generated flight to its world (see scenario.hpp).
//
// Generators draw the world and the flight independently, so a drawn altitude can pass
// through a tall box, a tree crown or a person. Instead of redrawing (which would make every
// seed's world depend on its path), the flight is moved: raised just enough over the highest
// height-map vertex near it, as a pilot would set a survey altitude. Indoors the ceiling
// bounds that, so obstacles standing too high under the path are removed instead.
#include <algorithm>
#include <cmath>
#include <limits>

#include "alight/drivers/scenario.hpp"
#include "alight/drivers/simulator.hpp"
#include "world.hpp"

namespace alight::drivers {
namespace {

// Kept above Simulator::kMinClearanceM, so that the measured clearance never lands exactly
// on the limit through float rounding.
constexpr double kExtraMarginM = 0.02;
constexpr double kAltitudeStepM = 0.05;  // raised altitudes are rounded up to this
constexpr int kMaxRounds = 8;            // rebuilds after removing obstacles

// One point of the flight and the highest vertex near it: `top` is exact once `exact`,
// before that an upper bound (the block maxima around it).
struct Sample {
  Eigen::Vector3d at;
  double top = -std::numeric_limits<double>::infinity();
  bool exact = false;
};

// The highest vertex within radius_m (horizontally) of `at`.
double highest_vertex(const sim::World& w, const Eigen::Vector3d& at, double radius_m) {
  const double cell = w.cell_m();
  const int n = static_cast<int>(std::ceil(radius_m / cell));
  const double gx = (at.x() - w.x0()) / cell, gy = (at.y() - w.y0()) / cell;
  const int ci = static_cast<int>(std::lround(gx)), cj = static_cast<int>(std::lround(gy));
  double top = -std::numeric_limits<double>::infinity();
  for (int j = std::max(0, cj - n); j <= std::min(w.ny() - 1, cj + n); ++j)
    for (int i = std::max(0, ci - n); i <= std::min(w.nx() - 1, ci + n); ++i) {
      const double dx = (i - gx) * cell, dy = (j - gy) * cell;
      if (dx * dx + dy * dy <= radius_m * radius_m)
        top = std::max(top, static_cast<double>(w.height(i, j)));
    }
  return top;
}

void make_exact(const sim::World& w, double radius_m, Sample* s) {
  if (s->exact) return;
  s->top = highest_vertex(w, s->at, radius_m);
  s->exact = true;
}

// Points every height-map cell along the flight's polyline, each with a bound on the highest
// vertex within `radius_m`. The simulator's poses lie on the polyline, each within half a
// cell of a sample, and Simulator::path_clearance reads bilinear heights (never above the
// highest of the four vertices around them, within sqrt(2) cells): a radius of
// kClearanceRadiusM + 2 cells covers everything path_clearance can see, and then some.
std::vector<Sample> sample_flight(const sim::World& w, const PathSpec& path, double radius_m) {
  const std::vector<Eigen::Vector3d> pts = sim::path_polyline(path);
  const double cell = w.cell_m();
  std::vector<Sample> out;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const Eigen::Vector3d a = pts[k], b = k + 1 < pts.size() ? pts[k + 1] : pts[k];
    const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / cell)));
    const int last = k + 1 < pts.size() ? steps - 1 : 0;  // the next segment starts at b
    for (int s = 0; s <= last; ++s) out.push_back({a + (b - a) * (double(s) / steps)});
  }
  const float r = static_cast<float>(radius_m / cell) + 1.f;
  for (Sample& s : out) {
    const float gx = static_cast<float>((s.at.x() - w.x0()) / cell);
    const float gy = static_cast<float>((s.at.y() - w.y0()) / cell);
    s.top = w.max_height_in_box(gx - r, gy - r, gx + r, gy + r);
  }
  return out;
}

// max over the samples of (top - z), exact: the bounds are visited from the highest down
// and the search stops where no bound can beat the best exact value (on a flat floor with a
// few tall objects only the samples near those are read vertex by vertex).
double highest_over_path(const sim::World& w, double radius_m, std::vector<Sample>* samples) {
  std::vector<std::size_t> order(samples->size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  auto key = [&](std::size_t k) { return (*samples)[k].top - (*samples)[k].at.z(); };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key(a) > key(b); });
  double best = -std::numeric_limits<double>::infinity();
  for (std::size_t k : order) {
    if (key(k) <= best) break;
    make_exact(w, radius_m, &(*samples)[k]);
    best = std::max(best, key(k));
  }
  return best;
}

double highest_point(const PathSpec& p) {
  if (p.type != PathType::kWaypoints) return p.altitude_m;
  double z = -std::numeric_limits<double>::infinity();
  for (const auto& w : p.points) z = std::max(z, w[2]);
  return z;
}

void shift_path(PathSpec* p, double dz) {
  if (p->type != PathType::kWaypoints) {
    p->altitude_m += dz;
    return;
  }
  for (auto& w : p->points) w[2] += dz;
}

bool ramp_contains(const Ramp& r, double x, double y) {
  constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
  const double c = std::cos(r.yaw_deg * kDegToRad), sn = std::sin(r.yaw_deg * kDegToRad);
  const double dx = x - r.center[0], dy = y - r.center[1];
  const double lx = c * dx + sn * dy + 0.5 * r.size[0], ly = -sn * dx + c * dy;
  return lx >= 0 && lx <= r.size[0] + r.plateau_m && std::abs(ly) <= 0.5 * r.size[1];
}

// World::build's obstacles are the explicit ones, then the generated ones, then the four
// perimeter walls (which the world adds itself).
void freeze(const sim::World& w, Scenario* s) {
  const std::size_t walls = s->world.walls ? 4 : 0;
  const std::vector<Obstacle>& all = w.obstacles();
  for (std::size_t k = s->obstacles.size(); k + walls < all.size(); ++k)
    s->obstacles.push_back(all[k]);
  s->generators.clear();
}

}  // namespace

Status freeze_generated_obstacles(Scenario* s) {
  if (s->generators.empty()) return Status::ok();
  sim::World w;
  ALIGHT_RETURN_IF_ERROR(w.build(*s, /*colours=*/false));
  freeze(w, s);
  return Status::ok();
}

Status keep_flight_clear(Scenario* s, FlightFit* fit) {
  FlightFit f;
  const double cap = s->world.indoor ? s->world.ceiling_m - kCeilingMarginM : kMaxOutdoorAltitudeM;
  f.max_altitude_m = cap;
  f.altitude_before_m = highest_point(s->path);
  const double need = Simulator::kMinClearanceM + kExtraMarginM;
  // Original index of each current obstacle and ramp, for FlightFit's removal lists.
  std::vector<std::size_t> obstacle_index(s->obstacles.size()), ramp_index(s->ramps.size());
  for (std::size_t k = 0; k < obstacle_index.size(); ++k) obstacle_index[k] = k;
  for (std::size_t k = 0; k < ramp_index.size(); ++k) ramp_index[k] = k;
  for (int round = 0;; ++round) {
    sim::World w;
    ALIGHT_RETURN_IF_ERROR(w.build(*s, /*colours=*/false));
    const double radius = Simulator::kClearanceRadiusM + 2.0 * w.cell_m();
    std::vector<Sample> samples = sample_flight(w, s->path, radius);
    // The path may move by dz with lo <= dz <= hi: lo keeps every sample `need` over the
    // world, hi keeps the highest point under the cap.
    const double lo = highest_over_path(w, radius, &samples) + need;
    const double hi = cap - highest_point(s->path);
    if (lo <= hi) {
      double dz = 0.0;  // a flight that already clears the world and the cap is left alone
      if (lo > 0.0) dz = lo;
      if (hi < 0.0) dz = hi;
      if (dz != 0.0 && s->path.type != PathType::kWaypoints) {
        // A round altitude, still within [lo, hi].
        const double alt =
            std::ceil((s->path.altitude_m + dz) / kAltitudeStepM - 1e-9) * kAltitudeStepM;
        dz = std::min(alt - s->path.altitude_m, hi);
      }
      shift_path(&s->path, dz);
      f.altitude_after_m = highest_point(s->path);
      if (fit) *fit = std::move(f);
      return Status::ok();
    }
    if (round + 1 >= kMaxRounds) break;
    // Too tall for the cap: with the path at the cap, every vertex above (pose height -
    // need) near it is in the way. Generated obstacles first become explicit (the same world:
    // World::build appends generated obstacles after the explicit ones, in order), so that
    // single ones can go.
    if (!s->generators.empty()) {
      const std::size_t explicit_obstacles = s->obstacles.size();
      freeze(w, s);
      for (std::size_t k = explicit_obstacles; k < s->obstacles.size(); ++k)
        obstacle_index.push_back(k);
      f.froze_generators = true;
    }
    std::vector<char> drop_obstacle(s->obstacles.size(), 0), drop_ramp(s->ramps.size(), 0);
    bool any = false;
    const double cell = w.cell_m();
    const int n = static_cast<int>(std::ceil(radius / cell));
    for (Sample& p : samples) {
      const double limit = p.at.z() + hi - need;
      if (p.top <= limit) continue;
      make_exact(w, radius, &p);
      if (p.top <= limit) continue;
      const double gx = (p.at.x() - w.x0()) / cell, gy = (p.at.y() - w.y0()) / cell;
      const int ci = static_cast<int>(std::lround(gx)), cj = static_cast<int>(std::lround(gy));
      for (int j = std::max(0, cj - n); j <= std::min(w.ny() - 1, cj + n); ++j)
        for (int i = std::max(0, ci - n); i <= std::min(w.nx() - 1, ci + n); ++i) {
          const double dx = (i - gx) * cell, dy = (j - gy) * cell;
          if (dx * dx + dy * dy > radius * radius || w.height(i, j) <= limit) continue;
          const int id = w.object_at(i, j);
          if (id > 0 && static_cast<std::size_t>(id) <= s->obstacles.size()) {
            any |= !drop_obstacle[id - 1];
            drop_obstacle[id - 1] = 1;
          } else if (id == 0) {  // terrain: a ramp rising too high (rough ground cannot)
            const double x = w.x0() + i * cell, y = w.y0() + j * cell;
            for (std::size_t r = 0; r < s->ramps.size(); ++r)
              if (!drop_ramp[r] && ramp_contains(s->ramps[r], x, y)) {
                drop_ramp[r] = 1;
                any = true;
              }
          }
        }
    }
    if (!any) break;  // a perimeter wall, or terrain no ramp explains
    std::size_t keep = 0;
    for (std::size_t k = 0; k < s->obstacles.size(); ++k) {
      if (drop_obstacle[k]) {
        f.removed_obstacles.push_back(obstacle_index[k]);
        continue;
      }
      s->obstacles[keep] = s->obstacles[k];
      obstacle_index[keep++] = obstacle_index[k];
    }
    s->obstacles.resize(keep);
    obstacle_index.resize(keep);
    keep = 0;
    for (std::size_t k = 0; k < s->ramps.size(); ++k) {
      if (drop_ramp[k]) {
        f.removed_ramps.push_back(ramp_index[k]);
        continue;
      }
      s->ramps[keep] = s->ramps[k];
      ramp_index[keep++] = ramp_index[k];
    }
    s->ramps.resize(keep);
    ramp_index.resize(keep);
  }
  f.altitude_after_m = highest_point(s->path);
  if (fit) *fit = std::move(f);
  return Status::make(StatusCode::kFailedPrecondition,
                      "%s: the flight cannot keep %.2f m over the world under %.2f m",
                      s->name.c_str(), Simulator::kMinClearanceM, cap);
}

}  // namespace alight::drivers
