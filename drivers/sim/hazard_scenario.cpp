// hazard_scenario(seed): worlds full of the things a landing map must refuse (or accept), for
// scoring a map on worlds that no parameter was tuned on. random_scenario varies the look of
// a world for segmentation training; this generator varies its geometry: steps, kerbs, low
// walls, thin poles, pits, 10-20° slopes, small objects, water, gaps barely wider than the
// landing patch, people and vehicles, under a widely varied rig and light.
//
// Every element is explicit (no generators), so that hazard_families() can say which family
// each one belongs to, and so that keep_flight_clear's removals, if any, map back to them.
//
// HazardOptions add people who walk and an intruder to a seed's world after it is drawn and
// its flight fitted, from streams of their own: the plain seed's world stays byte for byte.
#include <algorithm>
#include <cmath>

#include "alight/drivers/scenario.hpp"
#include "noise.hpp"
#include "world.hpp"

namespace alight::drivers {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
// Free space kept between the footprints of two hazards, so that each is seen (and judged)
// on its own and none stands on another (an obstacle takes the height under its centre).
constexpr double kHazardGapM = 0.4;
constexpr double kEdgeMarginM = 1.0;  // from the world's edge (indoor walls are 0.2 m inside)

// A world being drawn, with the family of each element it holds.
struct Draft {
  Scenario s;
  std::vector<int> obstacle_family;  // per s.obstacles; -1: not a hazard
  std::vector<int> region_family;    // per s.regions; -1: a floor material
  sim::Rng rng{0};
  std::vector<std::pair<std::array<double, 2>, double>> placed;  // centre, footprint radius

  double sx() const { return s.world.size_m[0]; }
  double sy() const { return s.world.size_m[1]; }

  // A point on the flight's path (the polyline the simulator will fly), so that hazards
  // placed near it are in view.
  std::array<double, 2> on_path() {
    const PathSpec& p = s.path;
    if (p.type == PathType::kFigure8) {
      const double th = rng.uniform(0.0, 2.0 * kPi);
      return {p.center[0] + 0.5 * p.size[0] * std::sin(th),
              p.center[1] + 0.5 * p.size[1] * std::sin(2.0 * th)};
    }
    const int lines = std::max(1, static_cast<int>(p.size[1] / std::max(0.1, p.spacing_m)) + 1);
    const int l = static_cast<int>(rng.below(static_cast<std::uint64_t>(lines)));
    return {p.center[0] + p.size[0] * rng.uniform(-0.5, 0.5),
            p.center[1] - 0.5 * p.size[1] + l * p.size[1] / std::max(1, lines - 1)};
  }

  // A free spot for a footprint of radius r, near the path with probability near_path (up to
  // 1 m beside it: the camera's footprint is >= 2 m wide at 1.5 m) or anywhere in the world;
  // false when 80 tries found none.
  bool place(double r, double near_path, std::array<double, 2>* c) {
    const double lo_x = kEdgeMarginM + r, hi_x = sx() - kEdgeMarginM - r;
    const double lo_y = kEdgeMarginM + r, hi_y = sy() - kEdgeMarginM - r;
    if (lo_x > hi_x || lo_y > hi_y) return false;
    for (int tries = 0; tries < 80; ++tries) {
      std::array<double, 2> p;
      if (rng.uniform() < near_path) {
        p = on_path();
        p[0] += rng.uniform(-1.0, 1.0);
        p[1] += rng.uniform(-1.0, 1.0);
      } else {
        p = {rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)};
      }
      if (p[0] < lo_x || p[0] > hi_x || p[1] < lo_y || p[1] > hi_y) continue;
      bool free = true;
      for (const auto& [q, rq] : placed) {
        const double dx = p[0] - q[0], dy = p[1] - q[1], need = r + rq + kHazardGapM;
        if (dx * dx + dy * dy < need * need) {
          free = false;
          break;
        }
      }
      if (!free) continue;
      placed.push_back({p, r});
      *c = p;
      return true;
    }
    return false;
  }

  void add(const Obstacle& o, HazardFamily f) {
    s.obstacles.push_back(o);
    obstacle_family.push_back(static_cast<int>(f));
  }
};

double half_diagonal(double a, double b) {
  return 0.5 * std::sqrt(a * a + b * b);
}

// Each family's placer returns how many elements it added.

// Raised flat platforms (square-ish) or kerbs (long strips, a pavement beside the road): a
// box whose top is ground of the safe class, at least 1.2 m wide so that a 0.5 m patch fits
// on top with room for the unsafe cells along its edge.
int place_steps(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(2));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    o.type = ObstacleType::kBox;
    o.cls = SemanticClass::kSafeLanding;
    o.terrain = true;
    if (d.rng.uniform() < 0.5) {  // platform
      o.size = {d.rng.uniform(1.2, 3.5), d.rng.uniform(1.2, 3.5), d.rng.uniform(0.05, 0.25)};
    } else {  // kerb
      const double len = std::min(d.rng.uniform(4.0, 10.0), d.sx() - 2.0 * kEdgeMarginM - 1.0);
      o.size = {len, d.rng.uniform(1.2, 2.5), d.rng.uniform(0.08, 0.2)};
    }
    o.yaw_deg = d.rng.uniform(0.0, 180.0);
    if (!d.place(half_diagonal(o.size[0], o.size[1]), 0.7, &o.center)) continue;
    d.add(o, HazardFamily::kStep);
    ++added;
  }
  return added;
}

// Low walls: 10-40 cm high, 2-7 m long, 8-20 cm thick; too low to show in a coarse map,
// too high to land across.
int place_low_walls(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(3));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    o.type = ObstacleType::kWall;
    o.cls = SemanticClass::kManMadeObstacles;
    o.height_m = d.rng.uniform(0.1, 0.4);
    o.thickness_m = d.rng.uniform(0.08, 0.2);
    const double len = d.rng.uniform(2.0, 7.0), a = d.rng.uniform(0.0, kPi);
    if (!d.place(0.5 * len + o.thickness_m, 0.7, &o.center)) continue;
    o.from = {o.center[0] - 0.5 * len * std::cos(a), o.center[1] - 0.5 * len * std::sin(a)};
    o.to = {o.center[0] + 0.5 * len * std::cos(a), o.center[1] + 0.5 * len * std::sin(a)};
    d.add(o, HazardFamily::kLowWall);
    ++added;
  }
  return added;
}

// Thin poles: 2-5 cm radius (two to five 2 cm height-map cells across), 0.5-2 m high; a few
// stereo pixels wide, easy to lose in voxel filtering and outlier removal.
int place_poles(Draft& d) {
  const int n = 2 + static_cast<int>(d.rng.below(5));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    o.type = ObstacleType::kCylinder;
    o.cls = SemanticClass::kManMadeObstacles;
    o.radius_m = d.rng.uniform(0.02, 0.05);
    o.height_m = d.rng.uniform(0.5, 2.0);
    if (!d.place(0.3, 0.5, &o.center)) continue;
    d.add(o, HazardFamily::kPole);
    ++added;
  }
  return added;
}

// Potholes (round, 0.3-1.2 m across, 5-20 cm deep) and ditches (3-8 m long, 0.3-0.8 m wide,
// 10-40 cm deep): the terrain below the floor, which a map built from heights above the
// ground would miss.
int place_pits(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(3));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Pit p;
    if (d.rng.uniform() < 0.5) {
      const double dia = d.rng.uniform(0.3, 1.2);
      p.size = {dia, dia * d.rng.uniform(0.7, 1.0)};
      p.depth_m = d.rng.uniform(0.05, 0.2);
      p.round = true;
    } else {
      p.size = {d.rng.uniform(3.0, 8.0), d.rng.uniform(0.3, 0.8)};
      p.depth_m = d.rng.uniform(0.1, 0.4);
    }
    p.yaw_deg = d.rng.uniform(0.0, 180.0);
    if (!d.place(half_diagonal(p.size[0], p.size[1]), 0.7, &p.center)) continue;
    d.s.pits.push_back(p);
    ++added;
  }
  return added;
}

// Slopes of 10-20°: on both sides of the 15° limit, some with a flat top.
int place_ramps(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(2));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Ramp r;
    r.size = {d.rng.uniform(1.5, 4.0), d.rng.uniform(1.5, 3.0)};
    r.angle_deg = d.rng.uniform(10.0, 20.0);
    r.plateau_m = d.rng.uniform() < 0.5 ? d.rng.uniform(0.8, 2.5) : 0.0;
    r.yaw_deg = d.rng.uniform(0.0, 360.0);
    // The ramp spans [-length/2, length/2 + plateau] along its local x around its centre.
    const double len = r.size[0] + r.plateau_m, off = 0.5 * r.plateau_m;
    std::array<double, 2> c;
    if (!d.place(half_diagonal(len, r.size[1]), 0.7, &c)) continue;
    const double a = r.yaw_deg * kDegToRad;
    r.center = {c[0] - off * std::cos(a), c[1] - off * std::sin(a)};  // footprint centred on c
    d.s.ramps.push_back(r);
    ++added;
  }
  return added;
}

// Small objects 5-15 cm high: boxes (a brick, a toolbox) and stones (sphere caps), scattered:
// under the roughness limit at a glance, over it at the drone's feet.
int place_small_objects(Draft& d) {
  const int n = 4 + static_cast<int>(d.rng.below(9));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    const double h = d.rng.uniform(0.05, 0.15);
    double r = 0.0;
    if (d.rng.uniform() < 0.5) {
      o.type = ObstacleType::kBox;
      o.cls = SemanticClass::kManMadeObstacles;
      o.size = {d.rng.uniform(0.1, 0.4), d.rng.uniform(0.1, 0.4), h};
      o.yaw_deg = d.rng.uniform(0.0, 180.0);
      r = half_diagonal(o.size[0], o.size[1]);
    } else {
      o.type = ObstacleType::kSphere;
      o.cls = SemanticClass::kNatureObstacles;
      o.radius_m = d.rng.uniform(std::max(0.06, 0.6 * h), 0.25);
      o.center_z_m = h - o.radius_m;  // a cap h high
      r = o.radius_m;
    }
    if (!d.place(r, 0.7, &o.center)) continue;
    d.add(o, HazardFamily::kSmallObject);
    ++added;
  }
  return added;
}

// Water: flat, level ground that only its class makes unsafe.
int place_water(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(2));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Region r;
    r.cls = SemanticClass::kWater;
    r.palette = Palette::kWater;
    r.size = {d.rng.uniform(1.5, 5.0), d.rng.uniform(1.0, 4.0)};
    r.yaw_deg = d.rng.uniform(0.0, 180.0);
    if (!d.place(half_diagonal(r.size[0], r.size[1]), 0.7, &r.center)) continue;
    d.s.regions.push_back(r);
    d.region_family.push_back(static_cast<int>(HazardFamily::kWater));
    ++added;
  }
  return added;
}

// Gaps in clutter: a grid of 2-3 x 1-3 boxes (0.5-1.2 m wide, 0.3-1 m high) with free lanes of
// 0.55-0.8 m between them: barely wider than the 0.5 m landing patch, so a patch fits only if
// the map places the boxes' edges to within a few centimetres.
int place_gaps(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(2));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    const int cols = 2 + static_cast<int>(d.rng.below(2));
    const int rows = 1 + static_cast<int>(d.rng.below(3));
    const double bx = d.rng.uniform(0.5, 1.2), by = d.rng.uniform(0.5, 1.2);
    const double gx = d.rng.uniform(0.55, 0.8), gy = d.rng.uniform(0.55, 0.8);
    const double ex = cols * bx + (cols - 1) * gx, ey = rows * by + (rows - 1) * gy;
    const double yaw = d.rng.uniform(0.0, 90.0);
    std::array<double, 2> c;
    if (!d.place(half_diagonal(ex, ey), 0.7, &c)) continue;
    const double ca = std::cos(yaw * kDegToRad), sa = std::sin(yaw * kDegToRad);
    for (int j = 0; j < rows; ++j)
      for (int i = 0; i < cols; ++i) {
        const double lx = -0.5 * ex + 0.5 * bx + i * (bx + gx);
        const double ly = -0.5 * ey + 0.5 * by + j * (by + gy);
        Obstacle o;
        o.type = ObstacleType::kBox;
        o.cls = SemanticClass::kManMadeObstacles;
        o.size = {bx, by, d.rng.uniform(0.3, 1.0)};
        o.yaw_deg = yaw;
        o.center = {c[0] + ca * lx - sa * ly, c[1] + sa * lx + ca * ly};
        d.add(o, HazardFamily::kGap);
        ++added;
      }
  }
  return added;
}

// People: cylinders of 0.22-0.28 m radius, 1.6-1.9 m high (class people_animals).
int place_people(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(4));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    o.type = ObstacleType::kCylinder;
    o.cls = SemanticClass::kPeopleAnimals;
    o.radius_m = d.rng.uniform(0.22, 0.28);
    o.height_m = d.rng.uniform(1.6, 1.9);
    if (!d.place(o.radius_m, 0.5, &o.center)) continue;
    d.add(o, HazardFamily::kPerson);
    ++added;
  }
  return added;
}

// Vehicles: a car body and cabin, 3.8-4.6 x 1.7-1.9 x 1.4-1.7 m (a hall is a garage).
int place_vehicles(Draft& d) {
  const int n = 1 + static_cast<int>(d.rng.below(2));
  int added = 0;
  for (int k = 0; k < n; ++k) {
    Obstacle o;
    o.type = ObstacleType::kVehicle;
    o.cls = SemanticClass::kVehicles;
    o.size = {d.rng.uniform(3.8, 4.6), d.rng.uniform(1.7, 1.9), d.rng.uniform(1.4, 1.7)};
    o.yaw_deg = d.rng.uniform(0.0, 180.0);
    if (!d.place(half_diagonal(o.size[0], o.size[1]), 0.5, &o.center)) continue;
    d.add(o, HazardFamily::kVehicle);
    ++added;
  }
  return added;
}

// The world, rig, light and path, then the hazards; the flight is not fitted yet.
Draft draw(std::uint64_t seed) {
  Draft d;
  d.rng = sim::Rng(sim::mix64(seed * 0x9e3779b97f4a7c15ULL + 0x4a2a5dULL));
  sim::Rng& rng = d.rng;
  Scenario& s = d.s;
  s.name = "hazard_" + std::to_string(seed);
  s.seed = seed;
  s.palette_seed = static_cast<std::uint32_t>(sim::mix64(seed + 0x4a2aULL) | 1u);
  WorldSpec& w = s.world;
  w.indoor = rng.uniform() < 0.5;
  w.walls = w.indoor;
  if (w.indoor) {
    w.size_m = {rng.uniform(14, 28), rng.uniform(8, 14)};
    w.ceiling_m = rng.uniform(3.5, 5.5);
    w.wall_height_m = w.ceiling_m;
    const Palette floors[] = {Palette::kConcrete, Palette::kTiles, Palette::kAsphalt};
    w.floor_palette = floors[rng.below(3)];
  } else {
    w.size_m = {rng.uniform(20, 36), rng.uniform(14, 26)};
    const Palette floors[] = {Palette::kGrass, Palette::kGrass, Palette::kSand, Palette::kAsphalt};
    w.floor_palette = floors[rng.below(4)];
  }
  const double sx = w.size_m[0], sy = w.size_m[1];
  // Other safe floor materials: edges in the texture that are not edges in the ground.
  const int rugs = static_cast<int>(rng.below(3));
  for (int k = 0; k < rugs; ++k) {
    Region r;
    r.cls = SemanticClass::kSafeLanding;
    const Palette pals[] = {Palette::kTiles, Palette::kSand, Palette::kAsphalt, Palette::kConcrete,
                            Palette::kGrass};
    r.palette = pals[rng.below(w.indoor ? 4 : 5)];
    r.center = {rng.uniform(2.0, sx - 2.0), rng.uniform(2.0, sy - 2.0)};
    r.size = {rng.uniform(2, 7), rng.uniform(1.5, 5)};
    r.yaw_deg = rng.uniform(0, 180);
    s.regions.push_back(r);
    d.region_family.push_back(-1);
  }
  Lighting& l = s.lighting;
  l.azimuth_deg = rng.uniform(0, 360);
  l.elevation_deg = rng.uniform(20, 85);
  l.ambient = rng.uniform(0.2, 0.65);
  l.brightness = rng.uniform(0.5, 1.5);
  l.tint = {rng.uniform(0.88, 1.12), rng.uniform(0.88, 1.12), rng.uniform(0.88, 1.12)};
  s.rig.pitch_deg = rng.uniform() < 0.6 ? 90.0 : 45.0;
  s.rig.baseline_m = rng.uniform(0.05, 0.12);
  s.image_noise = rng.uniform(0.5, 6.0);
  PathSpec& p = s.path;
  // Drawn up to 5 m; indoors under the ceiling (keep_flight_clear enforces the same cap).
  p.altitude_m = rng.uniform(1.5, 5.0);
  if (w.indoor) p.altitude_m = std::min(p.altitude_m, w.ceiling_m - kCeilingMarginM);
  p.speed_mps = rng.uniform(0.8, 2.0);
  p.center = {0.5 * sx, 0.5 * sy};
  p.size = {sx - 3.0, sy - 3.0};
  p.type = rng.uniform() < 0.5 ? PathType::kLawnmower : PathType::kFigure8;
  p.spacing_m = rng.uniform(1.5, 3.0);
  p.yaw_follow = rng.uniform() < 0.5;
  p.yaw_deg = rng.uniform(0, 360);

  // 3 to 6 families, in a seeded order; a family that finds no room is replaced by the next.
  // Indexed by HazardFamily.
  int (*const placers[kNumHazardFamilies])(Draft&) = {
      place_steps,         place_low_walls, place_poles, place_pits,   place_ramps,
      place_small_objects, place_water,     place_gaps,  place_people, place_vehicles};
  int order[kNumHazardFamilies];
  for (int k = 0; k < kNumHazardFamilies; ++k) order[k] = k;
  for (int k = kNumHazardFamilies - 1; k > 0; --k)
    std::swap(order[k], order[rng.below(static_cast<std::uint64_t>(k + 1))]);
  const int wanted = 3 + static_cast<int>(rng.below(4));
  int families = 0;
  for (int k = 0; k < kNumHazardFamilies && families < wanted; ++k)
    families += placers[order[k]](d) > 0;
  return d;
}

// The families of the elements left after keep_flight_clear removed some (if any).
HazardFamilies count_families(const Draft& d, const FlightFit& fit) {
  HazardFamilies f;
  std::vector<char> gone(d.obstacle_family.size(), 0);
  for (std::size_t k : fit.removed_obstacles)
    if (k < gone.size()) gone[k] = 1;
  for (std::size_t k = 0; k < d.obstacle_family.size(); ++k)
    if (!gone[k] && d.obstacle_family[k] >= 0) ++f.count[d.obstacle_family[k]];
  for (int r : d.region_family)
    if (r >= 0) ++f.count[r];
  f.count[static_cast<int>(HazardFamily::kPit)] += static_cast<int>(d.s.pits.size());
  f.count[static_cast<int>(HazardFamily::kRamp)] +=
      static_cast<int>(d.s.ramps.size() - fit.removed_ramps.size());
  return f;
}

// A walker's corridor (the segment from -> to swept by its radius plus `margin_m`) against the
// static world: false where it meets an obstacle or water; *top gets the highest vertex under
// the walker's own footprint along it.
bool corridor_clear(const sim::World& w, const std::array<double, 2>& from,
                    const std::array<double, 2>& to, double radius_m, double margin_m,
                    double* top) {
  const double cell = w.cell_m(), reach = radius_m + margin_m;
  const double dx = to[0] - from[0], dy = to[1] - from[1];
  const double len2 = std::max(1e-12, dx * dx + dy * dy);
  const int i0 =
      std::max(0, static_cast<int>(std::floor((std::min(from[0], to[0]) - reach - w.x0()) / cell)));
  const int i1 = std::min(
      w.nx() - 1, static_cast<int>(std::ceil((std::max(from[0], to[0]) + reach - w.x0()) / cell)));
  const int j0 =
      std::max(0, static_cast<int>(std::floor((std::min(from[1], to[1]) - reach - w.y0()) / cell)));
  const int j1 = std::min(
      w.ny() - 1, static_cast<int>(std::ceil((std::max(from[1], to[1]) + reach - w.y0()) / cell)));
  *top = -1e30;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const double px = w.x0() + i * cell - from[0], py = w.y0() + j * cell - from[1];
      const double u = std::clamp((px * dx + py * dy) / len2, 0.0, 1.0);
      const double ex = px - u * dx, ey = py - u * dy, e2 = ex * ex + ey * ey;
      if (e2 > reach * reach) continue;
      if (w.obstacle(i, j) || w.cls(i, j) == SemanticClass::kWater) return false;
      if (e2 <= radius_m * radius_m) *top = std::max(*top, static_cast<double>(w.height(i, j)));
    }
  return true;
}

// 1 to 3 people who walk straight across the flight area, 3-10 m back and forth, on ground
// clear of obstacles (steps and ramps are ground: they walk over them), away from the
// take-off point; the flight is raised over each as keep_flight_clear raises it over a
// static person: it must clear a wall as high as the walker's top anywhere on its way.
int add_walkers(std::uint64_t seed, Scenario* s) {
  sim::World w;
  if (!w.build(*s, /*colours=*/false).is_ok()) return 0;
  sim::Rng rng(sim::mix64(seed * 0xbf58476d1ce4e5b9ULL + 0x3a1c3eULL));
  const std::vector<Eigen::Vector3d> flight = sim::path_polyline(s->path);
  if (flight.size() < 2) return 0;
  std::vector<double> arc(flight.size(), 0.0);
  for (std::size_t k = 1; k < flight.size(); ++k)
    arc[k] = arc[k - 1] + (flight[k] - flight[k - 1]).head<2>().norm();
  auto on_flight = [&](double at) {
    std::size_t k = 1;
    while (k + 1 < flight.size() && arc[k] < at) ++k;
    const double len = std::max(1e-12, arc[k] - arc[k - 1]);
    const double u = std::clamp((at - arc[k - 1]) / len, 0.0, 1.0);
    const Eigen::Vector3d p = flight[k - 1] + u * (flight[k] - flight[k - 1]);
    return std::array<double, 2>{p.x(), p.y()};
  };
  const Eigen::Vector3d takeoff = flight.front();
  const int wanted = 1 + static_cast<int>(rng.below(3));
  int added = 0;
  for (int k = 0; k < wanted; ++k) {
    for (int tries = 0; tries < 40; ++tries) {
      Walker p;
      p.radius_m = rng.uniform(0.22, 0.28);
      p.height_m = rng.uniform(1.6, 1.9);
      p.speed_mps = rng.uniform(0.8, 1.5);
      p.start_s = rng.uniform(0.0, 5.0);
      const std::array<double, 2> c = on_flight(rng.uniform(0.0, arc.back()));
      const double a = rng.uniform(0.0, kPi), half = rng.uniform(2.0, 5.0);
      // The way c + u (cos a, sin a), u in [-half, half], cut to the world less the edge
      // margin; at least 3 m of it must be left.
      const double lo = kEdgeMarginM + p.radius_m, dir[2] = {std::cos(a), std::sin(a)};
      double u0 = -half, u1 = half;
      for (int axis = 0; axis < 2; ++axis) {
        const double hi = s->world.size_m[axis] - lo;
        if (c[axis] < lo || c[axis] > hi) u1 = u0 - 1.0;  // the flight leaves the area here
        if (std::abs(dir[axis]) < 1e-9) continue;
        double ua = (lo - c[axis]) / dir[axis], ub = (hi - c[axis]) / dir[axis];
        if (ua > ub) std::swap(ua, ub);
        u0 = std::max(u0, ua);
        u1 = std::min(u1, ub);
      }
      if (u1 - u0 < 3.0) continue;
      const std::array<double, 2> from{c[0] + u0 * dir[0], c[1] + u0 * dir[1]};
      const std::array<double, 2> to{c[0] + u1 * dir[0], c[1] + u1 * dir[1]};
      // Not across the take-off point: the vehicle waits there on the ground.
      {
        const double dx = to[0] - from[0], dy = to[1] - from[1];
        const double px = takeoff.x() - from[0], py = takeoff.y() - from[1];
        const double u = std::clamp((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0);
        if (std::hypot(px - u * dx, py - u * dy) < 1.5 + p.radius_m) continue;
      }
      double top = 0.0;
      if (!corridor_clear(w, from, to, p.radius_m, 0.15, &top)) continue;
      p.start = from;
      p.path = {to};
      // The walker's sweep as a wall whose top is at least the walker's anywhere on it (a
      // wall stands on the height under its midpoint; the walker on the height under it).
      Scenario probe = *s;
      Obstacle sweep;
      sweep.type = ObstacleType::kWall;
      sweep.cls = SemanticClass::kPeopleAnimals;
      sweep.from = from;
      sweep.to = to;
      sweep.thickness_m = 2.0 * p.radius_m;
      const double mid = w.height_bilinear(0.5 * (from[0] + to[0]), 0.5 * (from[1] + to[1]));
      sweep.height_m = p.height_m + std::max(0.0, top - mid) + 0.005;
      probe.obstacles.push_back(sweep);
      FlightFit fit;
      if (!keep_flight_clear(&probe, &fit).is_ok() || !fit.removed_obstacles.empty() ||
          !fit.removed_ramps.empty())
        continue;  // the cap does not let the flight clear this one
      s->path = probe.path;
      s->walkers.push_back(p);
      ++added;
      break;
    }
  }
  return added;
}

// hazard_scenario and hazard_families from one draw.
Scenario fitted(std::uint64_t seed, HazardFamilies* families, const HazardOptions& options) {
  Draft d = draw(seed);
  Scenario s = d.s;
  FlightFit fit;
  // Cannot fail on these worlds (the path keeps 1.5 m from the walls, nothing stands over
  // 2.2 m); if it ever did, the flight is left where keep_flight_clear put it, and the
  // clearance tests say so.
  (void)keep_flight_clear(&s, &fit);
  if (families) *families = count_families(d, fit);
  if (options.walkers) {
    const int n = add_walkers(seed, &s);
    if (families) families->walkers = n;
    s.name += "_walk";
  }
  if (options.intruder) {
    s.intruder = Intruder{};
    s.name += "_intruder";
  }
  return s;
}

}  // namespace

const char* hazard_family_name(HazardFamily f) {
  static const char* const kNames[kNumHazardFamilies] = {"step",   "low_wall",     "pole",  "pit",
                                                         "ramp",   "small_object", "water", "gap",
                                                         "person", "vehicle"};
  const int i = static_cast<int>(f);
  return i >= 0 && i < kNumHazardFamilies ? kNames[i] : "unknown";
}

int HazardFamilies::distinct() const {
  int n = 0;
  for (int c : count) n += c > 0;
  return n;
}

Scenario hazard_scenario(std::uint64_t seed, HazardFamilies* families,
                         const HazardOptions& options) {
  return fitted(seed, families, options);
}

HazardFamilies hazard_families(std::uint64_t seed, const HazardOptions& options) {
  HazardFamilies f;
  (void)fitted(seed, &f, options);
  return f;
}

}  // namespace alight::drivers
