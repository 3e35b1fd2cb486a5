// Builds the simulator's height map from a Scenario (see world.hpp).
#include "world.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "noise.hpp"

namespace alight::drivers::sim {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

float clamp01(float v) {
  return v < 0.f ? 0.f : (v > 1.f ? 1.f : v);
}

// Bounding radius of an obstacle's footprint, for spacing generated obstacles.
double footprint_radius(const Obstacle& o) {
  switch (o.type) {
    case ObstacleType::kBox:
    case ObstacleType::kVehicle:
      return 0.5 * std::sqrt(o.size[0] * o.size[0] + o.size[1] * o.size[1]);
    case ObstacleType::kWall: {
      const double dx = o.to[0] - o.from[0], dy = o.to[1] - o.from[1];
      return 0.5 * std::sqrt(dx * dx + dy * dy) + o.thickness_m;
    }
    default:
      return o.radius_m;
  }
}

// The point an obstacle stands on: its centre, or a wall's midpoint.
std::array<double, 2> anchor(const Obstacle& o) {
  if (o.type == ObstacleType::kWall)
    return {0.5 * (o.from[0] + o.to[0]), 0.5 * (o.from[1] + o.to[1])};
  return o.center;
}

// The colour gain of obstacle k (index into the obstacles, walkers numbered after them).
std::array<float, 3> object_tint(std::uint64_t seed, std::size_t k, SemanticClass c) {
  Rng rng(mix64(seed ^ (0x51ed27ULL * (k + 7))));
  const bool vivid = c == SemanticClass::kManMadeObstacles || c == SemanticClass::kVehicles ||
                     c == SemanticClass::kPeopleAnimals;
  const double spread = vivid ? 0.35 : 0.12;
  std::array<float, 3> t;
  for (int ch = 0; ch < 3; ++ch)
    t[ch] = static_cast<float>(1.0 + spread * (2.0 * rng.uniform() - 1.0));
  return t;
}

}  // namespace

Palette default_palette(SemanticClass c) {
  switch (c) {
    case SemanticClass::kWater:
      return Palette::kWater;
    case SemanticClass::kSafeLanding:
      return Palette::kConcrete;
    default:
      return Palette::kDefault;
  }
}

PaletteColours palette_colours(Palette p, SemanticClass c) {
  switch (p) {
    case Palette::kConcrete:
      return {{0.56f, 0.56f, 0.54f}, {0.40f, 0.40f, 0.39f}};
    case Palette::kGrass:
      return {{0.22f, 0.42f, 0.13f}, {0.36f, 0.52f, 0.20f}};
    case Palette::kAsphalt:
      return {{0.20f, 0.20f, 0.22f}, {0.33f, 0.32f, 0.31f}};
    case Palette::kTiles:
      return {{0.72f, 0.63f, 0.50f}, {0.56f, 0.46f, 0.38f}};
    case Palette::kSand:
      return {{0.78f, 0.69f, 0.50f}, {0.64f, 0.56f, 0.40f}};
    case Palette::kWater:
      return {{0.08f, 0.22f, 0.36f}, {0.14f, 0.33f, 0.46f}};
    case Palette::kDefault:
      break;
  }
  switch (c) {
    case SemanticClass::kPeopleAnimals:
      return {{0.62f, 0.25f, 0.22f}, {0.22f, 0.24f, 0.50f}};
    case SemanticClass::kSky:
      return {{0.55f, 0.70f, 0.92f}, {0.75f, 0.82f, 0.95f}};
    case SemanticClass::kTrees:
      return {{0.08f, 0.26f, 0.08f}, {0.20f, 0.38f, 0.10f}};
    case SemanticClass::kManMadeObstacles:
      return {{0.58f, 0.42f, 0.26f}, {0.42f, 0.30f, 0.18f}};
    case SemanticClass::kNatureObstacles:
      return {{0.30f, 0.36f, 0.16f}, {0.46f, 0.42f, 0.34f}};
    case SemanticClass::kLight:
      return {{1.00f, 1.00f, 0.96f}, {0.95f, 0.95f, 0.90f}};
    case SemanticClass::kVehicles:
      return {{0.70f, 0.12f, 0.10f}, {0.55f, 0.08f, 0.08f}};
    case SemanticClass::kBackground:
      return {{0.36f, 0.38f, 0.28f}, {0.46f, 0.42f, 0.34f}};
    case SemanticClass::kBuildings:
      return {{0.78f, 0.75f, 0.70f}, {0.64f, 0.62f, 0.60f}};
    case SemanticClass::kWater:
      return palette_colours(Palette::kWater, c);
    default:
      return palette_colours(Palette::kConcrete, c);
  }
}

float World::height_bilinear(double x, double y) const {
  double gx = (x - x0_) / cell_, gy = (y - y0_) / cell_;
  gx = std::clamp(gx, 0.0, static_cast<double>(nx_ - 1));
  gy = std::clamp(gy, 0.0, static_cast<double>(ny_ - 1));
  const int i = std::min(static_cast<int>(gx), nx_ - 2),
            j = std::min(static_cast<int>(gy), ny_ - 2);
  const float fx = static_cast<float>(gx - i), fy = static_cast<float>(gy - j);
  const float a = h_[index(i, j)] + (h_[index(i + 1, j)] - h_[index(i, j)]) * fx;
  const float b = h_[index(i, j + 1)] + (h_[index(i + 1, j + 1)] - h_[index(i, j + 1)]) * fx;
  return a + (b - a) * fy;
}

World::VertexBox World::footprint_box(double cx, double cy, double r) const {
  // Clamped before the cast (a walker parked far away, or sent anywhere, stays in int range).
  auto to_int = [](double v, int n) {
    return static_cast<int>(std::clamp(v, -1.0, static_cast<double>(n)));
  };
  VertexBox b;
  b.i0 = std::max(0, to_int(std::floor((cx - r - x0_) / cell_), nx_));
  b.i1 = std::min(nx_ - 1, to_int(std::ceil((cx + r - x0_) / cell_), nx_));
  b.j0 = std::max(0, to_int(std::floor((cy - r - y0_) / cell_), ny_));
  b.j1 = std::min(ny_ - 1, to_int(std::ceil((cy + r - y0_) / cell_), ny_));
  return b;
}

void World::rasterize_obstacle(const Obstacle& o, int object_id, float base,
                               const VertexBox& clip) {
  const double r = footprint_radius(o) + cell_;
  const auto [cxm, cym] = anchor(o);
  const double c = std::cos(o.yaw_deg * kDegToRad), s = std::sin(o.yaw_deg * kDegToRad);
  const VertexBox fb = footprint_box(cxm, cym, r);
  const int i0 = std::max(fb.i0, clip.i0), i1 = std::min(fb.i1, clip.i1);
  const int j0 = std::max(fb.j0, clip.j0), j1 = std::min(fb.j1, clip.j1);
  double wall_dx = o.to[0] - o.from[0], wall_dy = o.to[1] - o.from[1];
  const double wall_len2 = std::max(1e-12, wall_dx * wall_dx + wall_dy * wall_dy);
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const double x = x0_ + i * cell_, y = y0_ + j * cell_;
      const double dx = x - cxm, dy = y - cym;
      const double lx = c * dx + s * dy, ly = -s * dx + c * dy;  // obstacle-local
      const double rr = std::sqrt(dx * dx + dy * dy);
      double top = -1e9;
      switch (o.type) {
        case ObstacleType::kBox:
          if (std::abs(lx) <= 0.5 * o.size[0] && std::abs(ly) <= 0.5 * o.size[1])
            top = base + o.size[2];
          break;
        case ObstacleType::kVehicle:
          if (std::abs(lx) <= 0.5 * o.size[0] && std::abs(ly) <= 0.5 * o.size[1]) {
            const bool cabin = std::abs(lx + 0.05 * o.size[0]) <= 0.27 * o.size[0] &&
                               std::abs(ly) <= 0.42 * o.size[1];
            top = base + (cabin ? o.size[2] : 0.58 * o.size[2]);
          }
          break;
        case ObstacleType::kCylinder:
          if (rr <= o.radius_m) top = base + o.height_m;
          break;
        case ObstacleType::kCone:
          if (rr <= o.radius_m) top = base + o.height_m * (1.0 - rr / o.radius_m);
          break;
        case ObstacleType::kSphere:
          if (rr <= o.radius_m)
            top = base + o.center_z_m + std::sqrt(o.radius_m * o.radius_m - rr * rr);
          break;
        case ObstacleType::kWall: {
          const double px = x - o.from[0], py = y - o.from[1];
          const double u = std::clamp((px * wall_dx + py * wall_dy) / wall_len2, 0.0, 1.0);
          const double ex = px - u * wall_dx, ey = py - u * wall_dy;
          if (ex * ex + ey * ey <= 0.25 * o.thickness_m * o.thickness_m) top = base + o.height_m;
          break;
        }
      }
      const int v = index(i, j);
      if (top > h_[v] + 1e-4) {
        h_[v] = static_cast<float>(top);
        cls_[v] = static_cast<std::uint8_t>(o.cls);
        flags_[v] = o.terrain ? kTerrain : kObstacle;  // a platform's top is ground
        palette_[v] = static_cast<std::uint8_t>(Palette::kDefault);
        object_[v] = static_cast<std::uint16_t>(object_id);
      }
    }
  }
}

void World::expand_generators(const Scenario& s) {
  std::vector<std::pair<std::array<double, 2>, double>> placed;  // centre, radius
  for (const auto& o : obstacles_) placed.push_back({o.center, footprint_radius(o)});
  for (std::size_t gi = 0; gi < s.generators.size(); ++gi) {
    const ObstacleGenerator& g = s.generators[gi];
    Rng rng(mix64(s.seed * 0x9e3779b97f4a7c15ULL + gi + 1));
    std::array<double, 2> ac = g.area_center, as = g.area_size;
    if (!g.has_area) {
      ac = {s.world.origin_m[0] + 0.5 * s.world.size_m[0],
            s.world.origin_m[1] + 0.5 * s.world.size_m[1]};
      as = {s.world.size_m[0] - 1.0, s.world.size_m[1] - 1.0};
    }
    const int count =
        g.count >= 0 ? g.count : static_cast<int>(g.density_per_m2 * as[0] * as[1] + 0.5);
    for (int k = 0; k < count; ++k) {
      Obstacle o;
      o.type = g.types.empty() ? ObstacleType::kBox : g.types[rng.below(g.types.size())];
      const double hgt = rng.uniform(g.height_range_m[0], g.height_range_m[1]);
      o.yaw_deg = rng.uniform(0.0, 180.0);
      switch (o.type) {
        case ObstacleType::kBox:
          o.size = {rng.uniform(0.3, 1.2), rng.uniform(0.3, 1.2), hgt};
          o.cls = SemanticClass::kManMadeObstacles;
          break;
        case ObstacleType::kCylinder:
          o.radius_m = rng.uniform(0.18, 0.3);
          o.height_m = hgt;
          o.cls = SemanticClass::kPeopleAnimals;
          break;
        case ObstacleType::kCone:
          o.radius_m = rng.uniform(0.4, 1.2);
          o.height_m = hgt;
          o.cls = SemanticClass::kTrees;
          break;
        case ObstacleType::kSphere:
          o.radius_m = std::max(0.1, std::min(hgt, rng.uniform(0.2, 0.8)));
          o.center_z_m = hgt - o.radius_m;
          o.cls = SemanticClass::kNatureObstacles;
          break;
        case ObstacleType::kVehicle:
          o.size = {rng.uniform(3.8, 4.6), rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.7)};
          o.cls = SemanticClass::kVehicles;
          break;
        case ObstacleType::kWall:
          o.height_m = hgt;
          o.thickness_m = 0.2;
          o.cls = SemanticClass::kBuildings;
          break;
      }
      const double rad = footprint_radius(o);
      for (int tries = 0; tries < 60; ++tries) {
        o.center = {ac[0] + rng.uniform(-0.5, 0.5) * std::max(0.0, as[0] - 2 * rad),
                    ac[1] + rng.uniform(-0.5, 0.5) * std::max(0.0, as[1] - 2 * rad)};
        if (o.type == ObstacleType::kWall) {
          const double len = rng.uniform(1.0, 4.0), a = rng.uniform(0.0, 3.14159265);
          o.from = {o.center[0] - 0.5 * len * std::cos(a), o.center[1] - 0.5 * len * std::sin(a)};
          o.to = {o.center[0] + 0.5 * len * std::cos(a), o.center[1] + 0.5 * len * std::sin(a)};
        }
        bool free = true;
        for (const auto& [c, r] : placed) {
          const double dx = c[0] - o.center[0], dy = c[1] - o.center[1];
          const double need = r + rad + g.min_gap_m;
          if (dx * dx + dy * dy < need * need) {
            free = false;
            break;
          }
        }
        if (free) {
          placed.push_back({o.center, rad});
          obstacles_.push_back(o);
          break;
        }
      }
    }
  }
}

void World::bake_colours(const Scenario& s) {
  object_tint_.assign(obstacles_.size() + 1, {1.f, 1.f, 1.f});
  for (std::size_t k = 0; k < obstacles_.size(); ++k)
    object_tint_[k + 1] = object_tint(s.seed, k, obstacles_[k].cls);
  // Scenario-wide palette jitter (random scenarios vary their colours).
  {
    Rng rng(mix64(s.palette_seed + 0x77ULL));
    for (auto& j : shade_.jitter)
      for (float& ch : j)
        ch = s.palette_seed ? static_cast<float>(1.0 + 0.12 * (2.0 * rng.uniform() - 1.0)) : 1.f;
  }
  const double az = s.lighting.azimuth_deg * kDegToRad, el = s.lighting.elevation_deg * kDegToRad;
  shade_.lx = static_cast<float>(std::cos(el) * std::cos(az));
  shade_.ly = static_cast<float>(std::cos(el) * std::sin(az));
  shade_.lz = static_cast<float>(std::sin(el));
  shade_.ambient = static_cast<float>(s.lighting.ambient);
  for (int ch = 0; ch < 3; ++ch)
    shade_.gain[ch] = static_cast<float>(s.lighting.brightness * s.lighting.tint[ch]);
  shade_.noise_seed = static_cast<std::uint32_t>(mix64(s.seed));
  shade_.inv2c = 0.5f / cell_;
  colour_.assign(static_cast<std::size_t>(nx_) * ny_ * 4, 0);
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) bake_vertex(i, j);
  shade_.baked = true;
}

// A vertex's colour depends on its own class, palette and object and on its four neighbours'
// heights (the normal): a walker re-shades the vertices it covered and a ring of one around.
void World::bake_vertex(int i, int j) {
  const int v = index(i, j);
  const float x = static_cast<float>(x0_ + i * cell_), y = static_cast<float>(y0_ + j * cell_);
  const auto cls = static_cast<SemanticClass>(cls_[v]);
  const auto pal = static_cast<Palette>(palette_[v]);
  const PaletteColours pc = palette_colours(pal, cls);
  const std::uint32_t oseed = shade_.noise_seed + 131u * object_[v];
  float n = 0.65f * fbm(x * 1.6f, y * 1.6f, 3, oseed) +
            0.35f * value_noise(x * 12.f, y * 12.f, oseed + 5u);
  if (cls == SemanticClass::kTrees || cls == SemanticClass::kNatureObstacles)
    n = 0.4f * n + 0.6f * value_noise(x * 20.f, y * 20.f, oseed + 9u);  // leafy
  n = clamp01((n - 0.5f) * 1.6f + 0.5f);
  float grout = 1.f;
  if (pal == Palette::kTiles) {
    const float tx = x * (1.f / 0.3f) - static_cast<float>(floor_to_int(x * (1.f / 0.3f)));
    const float ty = y * (1.f / 0.3f) - static_cast<float>(floor_to_int(y * (1.f / 0.3f)));
    if (tx < 0.06f || ty < 0.06f) grout = 0.55f;
  }
  // Lambert shading from the height-map normal.
  const int il = std::max(0, i - 1), ir = std::min(nx_ - 1, i + 1);
  const int jd = std::max(0, j - 1), ju = std::min(ny_ - 1, j + 1);
  const float gx = (h_[index(ir, j)] - h_[index(il, j)]) * shade_.inv2c;
  const float gy = (h_[index(i, ju)] - h_[index(i, jd)]) * shade_.inv2c;
  const float inv_len = 1.0f / std::sqrt(gx * gx + gy * gy + 1.0f);
  float lambert = (-gx * shade_.lx - gy * shade_.ly + shade_.lz) * inv_len;
  lambert = shade_.ambient + (1.f - shade_.ambient) * (lambert > 0.f ? lambert : 0.f);
  if (cls == SemanticClass::kLight) lambert = 1.25f;
  const auto& tint = object_tint_[object_[v]];
  const int jc = static_cast<int>(cls_[v]) % (kNumSemanticClasses + 8);
  float out[3];
  for (int ch = 0; ch < 3; ++ch) {
    const float albedo = (pc.a[ch] + (pc.b[ch] - pc.a[ch]) * n) * tint[ch] * shade_.jitter[jc][ch];
    out[ch] = clamp01(albedo * grout * lambert * shade_.gain[ch]);
  }
  std::uint8_t* px = &colour_[4 * static_cast<std::size_t>(v)];
  for (int ch = 0; ch < 3; ++ch) px[ch] = static_cast<std::uint8_t>(out[ch] * 255.f + 0.5f);
  px[3] = static_cast<std::uint8_t>(
      clamp01(0.299f * out[0] + 0.587f * out[1] + 0.114f * out[2]) * 255.f + 0.5f);
}

Status World::build(const Scenario& s, bool colours) {
  const WorldSpec& w = s.world;
  if (!(w.cell_m >= 0.005 && w.cell_m <= 0.2))
    return Status::make(StatusCode::kOutOfRange, "world.cell_m: %g outside [0.005, 0.2]", w.cell_m);
  if (!(w.size_m[0] > 0.5 && w.size_m[1] > 0.5 && w.size_m[0] <= 500 && w.size_m[1] <= 500))
    return Status::make(StatusCode::kOutOfRange, "world.size_m: [%g, %g] outside (0.5, 500]",
                        w.size_m[0], w.size_m[1]);
  cell_ = static_cast<float>(w.cell_m);
  inv_cell_ = 1.0f / cell_;
  x0_ = w.origin_m[0];
  y0_ = w.origin_m[1];
  x0f_ = static_cast<float>(x0_);
  y0f_ = static_cast<float>(y0_);
  nx_ = static_cast<int>(std::ceil(w.size_m[0] / w.cell_m)) + 1;
  ny_ = static_cast<int>(std::ceil(w.size_m[1] / w.cell_m)) + 1;
  const std::size_t n = static_cast<std::size_t>(nx_) * ny_;
  if (n > 60'000'000)
    return Status::make(StatusCode::kResourceExhausted,
                        "world: %d x %d height-map vertices is too many; raise world.cell_m", nx_,
                        ny_);
  h_.assign(n, 0.f);
  cls_.assign(n, static_cast<std::uint8_t>(w.floor_class));
  flags_.assign(n, kTerrain);
  palette_.assign(n, static_cast<std::uint8_t>(w.floor_palette));
  object_.assign(n, 0);

  for (const Region& r : s.regions) {
    const double c = std::cos(r.yaw_deg * kDegToRad), sn = std::sin(r.yaw_deg * kDegToRad);
    const Palette pal = r.palette == Palette::kDefault ? default_palette(r.cls) : r.palette;
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const double dx = x0_ + i * cell_ - r.center[0], dy = y0_ + j * cell_ - r.center[1];
        const double lx = c * dx + sn * dy, ly = -sn * dx + c * dy;
        if (std::abs(lx) <= 0.5 * r.size[0] && std::abs(ly) <= 0.5 * r.size[1]) {
          cls_[index(i, j)] = static_cast<std::uint8_t>(r.cls);
          palette_[index(i, j)] = static_cast<std::uint8_t>(pal);
        }
      }
  }
  for (const Ramp& r : s.ramps) {
    const double c = std::cos(r.yaw_deg * kDegToRad), sn = std::sin(r.yaw_deg * kDegToRad);
    const double slope = std::tan(r.angle_deg * kDegToRad);
    const double total = r.size[0] + r.plateau_m;
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const double dx = x0_ + i * cell_ - r.center[0], dy = y0_ + j * cell_ - r.center[1];
        const double lx = c * dx + sn * dy + 0.5 * r.size[0], ly = -sn * dx + c * dy;
        if (lx >= 0 && lx <= total && std::abs(ly) <= 0.5 * r.size[1]) {
          const double hgt = slope * std::min(lx, r.size[0]);
          const int v = index(i, j);
          if (hgt > h_[v]) h_[v] = static_cast<float>(hgt);
          cls_[v] = static_cast<std::uint8_t>(r.cls);
        }
      }
  }
  const std::uint32_t rough_seed = static_cast<std::uint32_t>(mix64(s.seed + 0xabcULL));
  for (const RoughPatch& r : s.rough) {
    const float inv_scale = static_cast<float>(1.0 / std::max(0.02, r.scale_m));
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const double x = x0_ + i * cell_, y = y0_ + j * cell_;
        const double dx = x - r.center[0], dy = y - r.center[1];
        const double rr = std::sqrt(dx * dx + dy * dy);
        if (rr > r.radius_m) continue;
        const double falloff = std::min(1.0, (r.radius_m - rr) / (0.2 * r.radius_m + 1e-9));
        const float nse = fbm(static_cast<float>(x) * inv_scale, static_cast<float>(y) * inv_scale,
                              2, rough_seed);
        h_[index(i, j)] += static_cast<float>(r.amplitude_m * falloff * nse);
      }
  }
  // Pits after the ramps and rough ground, so that a ditch across a ramp follows it down;
  // before the obstacles, which stand on whatever floor is under their centre.
  for (const Pit& p : s.pits) {
    const double c = std::cos(p.yaw_deg * kDegToRad), sn = std::sin(p.yaw_deg * kDegToRad);
    const double hx = 0.5 * p.size[0], hy = 0.5 * p.size[1];
    const double reach = std::sqrt(hx * hx + hy * hy) + cell_;
    const int i0 = std::max(0, static_cast<int>(std::floor((p.center[0] - reach - x0_) / cell_)));
    const int i1 =
        std::min(nx_ - 1, static_cast<int>(std::ceil((p.center[0] + reach - x0_) / cell_)));
    const int j0 = std::max(0, static_cast<int>(std::floor((p.center[1] - reach - y0_) / cell_)));
    const int j1 =
        std::min(ny_ - 1, static_cast<int>(std::ceil((p.center[1] + reach - y0_) / cell_)));
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const double dx = x0_ + i * cell_ - p.center[0], dy = y0_ + j * cell_ - p.center[1];
        const double lx = c * dx + sn * dy, ly = -sn * dx + c * dy;
        const bool inside = p.round ? (lx * lx) / (hx * hx) + (ly * ly) / (hy * hy) <= 1.0
                                    : std::abs(lx) <= hx && std::abs(ly) <= hy;
        if (inside) h_[index(i, j)] -= static_cast<float>(p.depth_m);
      }
  }
  obstacles_ = s.obstacles;
  expand_generators(s);
  if (w.walls) {
    const double x1 = x0_ + w.size_m[0], y1 = y0_ + w.size_m[1], t = 0.2;
    auto wall = [&](double ax, double ay, double bx, double by) {
      Obstacle o;
      o.type = ObstacleType::kWall;
      o.from = {ax, ay};
      o.to = {bx, by};
      o.thickness_m = 2 * t;  // centred on the boundary: t inside the world
      o.height_m = w.wall_height_m;
      o.cls = SemanticClass::kBuildings;
      obstacles_.push_back(o);
    };
    wall(x0_, y0_, x1, y0_);
    wall(x0_, y1, x1, y1);
    wall(x0_, y0_, x0_, y1);
    wall(x1, y0_, x1, y1);
  }
  if (obstacles_.size() > 65000)
    return Status(StatusCode::kResourceExhausted, "obstacles: more than 65000");
  const VertexBox whole{0, nx_ - 1, 0, ny_ - 1};
  for (std::size_t k = 0; k < obstacles_.size(); ++k) {
    const auto [ax, ay] = anchor(obstacles_[k]);
    rasterize_obstacle(obstacles_[k], static_cast<int>(k + 1), height_bilinear(ax, ay), whole);
  }
  walkers_.clear();
  base_tile_.clear();
  base_.clear();
  shade_ = Shade{};
  shade_.seed = s.seed;
  object_tint_.clear();
  if (colours) bake_colours(s);

  // Acceleration: per-cell and per-block maximum heights.
  cell_max_.assign(static_cast<std::size_t>(nx_ - 1) * (ny_ - 1), 0.f);
  bnx_ = (nx_ - 2) / kBlock + 1;
  bny_ = (ny_ - 2) / kBlock + 1;
  block_max_.assign(static_cast<std::size_t>(bnx_) * bny_, -1e30f);
  block_min_.assign(static_cast<std::size_t>(bnx_) * bny_, 1e30f);
  zmin_ = 1e30f;
  zmax_ = -1e30f;
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) {
      const float m = std::max(std::max(h_[index(i, j)], h_[index(i + 1, j)]),
                               std::max(h_[index(i, j + 1)], h_[index(i + 1, j + 1)]));
      const float lo = std::min(std::min(h_[index(i, j)], h_[index(i + 1, j)]),
                                std::min(h_[index(i, j + 1)], h_[index(i + 1, j + 1)]));
      cell_max_[static_cast<std::size_t>(j) * (nx_ - 1) + i] = m;
      const std::size_t bk = static_cast<std::size_t>(j / kBlock) * bnx_ + i / kBlock;
      block_max_[bk] = std::max(block_max_[bk], m);
      block_min_[bk] = std::min(block_min_[bk], lo);
      zmin_ = std::min(zmin_, lo);
      zmax_ = std::max(zmax_, m);
    }
  snx_ = (bnx_ - 1) / kSuper + 1;
  sny_ = (bny_ - 1) / kSuper + 1;
  super_max_.assign(static_cast<std::size_t>(snx_) * sny_, -1e30f);
  for (int j = 0; j < bny_; ++j)
    for (int i = 0; i < bnx_; ++i) {
      float& m = super_max_[static_cast<std::size_t>(j / kSuper) * snx_ + i / kSuper];
      m = std::max(m, block_max_[static_cast<std::size_t>(j) * bnx_ + i]);
    }
  qnx_ = (nx_ - 2) / kQuad + 1;
  qny_ = (ny_ - 2) / kQuad + 1;
  quad_max_.assign(static_cast<std::size_t>(qnx_) * qny_, -1e30f);
  for (int j = 0; j + 1 < ny_; ++j)
    for (int i = 0; i + 1 < nx_; ++i) {
      float& m = quad_max_[static_cast<std::size_t>(j / kQuad) * qnx_ + i / kQuad];
      m = std::max(m, cell_max_[static_cast<std::size_t>(j) * (nx_ - 1) + i]);
    }
  return Status::ok();
}

// ---- Walkers ----

int World::add_walker(double radius_m, double height_m) {
  const std::size_t object_index = obstacles_.size() + walkers_.size();
  if (object_index + 1 > 65000 || !(radius_m > 0) || !(height_m > 0)) return -1;
  WalkerBody w;
  w.shape.type = ObstacleType::kCylinder;
  w.shape.radius_m = radius_m;
  w.shape.height_m = height_m;
  w.shape.cls = SemanticClass::kPeopleAnimals;
  walkers_.push_back(w);
  if (shade_.baked) object_tint_.push_back(object_tint(shade_.seed, object_index, w.shape.cls));
  if (base_tile_.empty()) {
    tnx_ = (nx_ + kBaseTile - 1) / kBaseTile;
    tny_ = (ny_ + kBaseTile - 1) / kBaseTile;
    base_tile_.assign(static_cast<std::size_t>(tnx_) * tny_, -1);
  }
  return static_cast<int>(walkers_.size()) - 1;
}

const World::BaseVertex* World::base_vertex(int i, int j) const {
  if (base_tile_.empty()) return nullptr;
  const int t = base_tile_[static_cast<std::size_t>(j / kBaseTile) * tnx_ + i / kBaseTile];
  if (t < 0) return nullptr;
  return &base_[t][(j % kBaseTile) * kBaseTile + i % kBaseTile];
}

// A tile no walker has touched holds the static world itself.
float World::static_height(int i, int j) const {
  const BaseVertex* b = base_vertex(i, j);
  return b ? b->h : h_[index(i, j)];
}

bool World::static_obstacle(int i, int j) const {
  const BaseVertex* b = base_vertex(i, j);
  return (b ? b->flags : flags_[index(i, j)]) & kObstacle;
}

// height_bilinear of the static world, with the same float operations.
float World::static_height_bilinear(double x, double y) const {
  double gx = (x - x0_) / cell_, gy = (y - y0_) / cell_;
  gx = std::clamp(gx, 0.0, static_cast<double>(nx_ - 1));
  gy = std::clamp(gy, 0.0, static_cast<double>(ny_ - 1));
  const int i = std::min(static_cast<int>(gx), nx_ - 2),
            j = std::min(static_cast<int>(gy), ny_ - 2);
  const float fx = static_cast<float>(gx - i), fy = static_cast<float>(gy - j);
  const float h00 = static_height(i, j), h10 = static_height(i + 1, j);
  const float h01 = static_height(i, j + 1), h11 = static_height(i + 1, j + 1);
  const float a = h00 + (h10 - h00) * fx;
  const float b = h01 + (h11 - h01) * fx;
  return a + (b - a) * fy;
}

void World::snapshot_base(const VertexBox& b) {
  for (int tj = b.j0 / kBaseTile; tj <= b.j1 / kBaseTile; ++tj)
    for (int ti = b.i0 / kBaseTile; ti <= b.i1 / kBaseTile; ++ti) {
      int& t = base_tile_[static_cast<std::size_t>(tj) * tnx_ + ti];
      if (t >= 0) continue;
      std::vector<BaseVertex> tile(kBaseTile * kBaseTile, BaseVertex{0.f, 0, 0, 0, 0});
      for (int j = tj * kBaseTile; j < std::min(ny_, (tj + 1) * kBaseTile); ++j)
        for (int i = ti * kBaseTile; i < std::min(nx_, (ti + 1) * kBaseTile); ++i) {
          const int v = index(i, j);
          tile[(j % kBaseTile) * kBaseTile + i % kBaseTile] = {h_[v], object_[v], cls_[v],
                                                               flags_[v], palette_[v]};
        }
      t = static_cast<int>(base_.size());
      base_.push_back(std::move(tile));
    }
}

void World::place_walker(int k, double x, double y) {
  WalkerBody& w = walkers_[static_cast<std::size_t>(k)];
  const VertexBox old = w.placed ? w.box : VertexBox{};
  w.shape.center = {x, y};
  w.placed = std::isfinite(x) && std::isfinite(y);
  w.box = w.placed ? footprint_box(x, y, w.shape.radius_m + cell_) : VertexBox{};
  const VertexBox& now = w.box;
  if (old.empty() || now.empty()) {
    refresh_region(old);
    refresh_region(now);
    return;
  }
  // A step of a few centimetres: one region over both footprints; a jump: each on its own.
  const VertexBox u{std::min(old.i0, now.i0), std::max(old.i1, now.i1), std::min(old.j0, now.j0),
                    std::max(old.j1, now.j1)};
  auto area = [](const VertexBox& b) {
    return static_cast<long>(b.i1 - b.i0 + 1) * (b.j1 - b.j0 + 1);
  };
  if (area(u) <= area(old) + area(now)) {
    refresh_region(u);
  } else {
    refresh_region(old);
    refresh_region(now);
  }
}

// The region's vertices become the static world's again, then every walker over it is
// rasterized into it (in walker order, as a build appends obstacles), then it is re-shaded
// and its acceleration grids recomputed. Walkers outside the region are not touched, and
// their vertices inside it come out as they were: the update is exact, not incremental.
void World::refresh_region(const VertexBox& b) {
  if (b.empty()) return;
  snapshot_base(b);
  // What the region holds now, to find what the update changes: a vertex's colour is redone
  // only where its inputs changed, the grids only over the heights that changed.
  const int bw = b.i1 - b.i0 + 1, bh = b.j1 - b.j0 + 1;
  auto key = [&](int v) {
    return static_cast<std::uint32_t>(object_[v]) << 16 | static_cast<std::uint32_t>(cls_[v]) << 8 |
           palette_[v];
  };
  was_h_.resize(static_cast<std::size_t>(bw) * bh);
  was_key_.resize(was_h_.size());
  for (int j = b.j0; j <= b.j1; ++j)
    for (int i = b.i0; i <= b.i1; ++i) {
      const int v = index(i, j);
      const std::size_t r = static_cast<std::size_t>(j - b.j0) * bw + (i - b.i0);
      was_h_[r] = h_[v];
      was_key_[r] = key(v);
      const BaseVertex& s = *base_vertex(i, j);
      h_[v] = s.h;
      object_[v] = s.object;
      cls_[v] = s.cls;
      flags_[v] = s.flags;
      palette_[v] = s.palette;
    }
  for (std::size_t m = 0; m < walkers_.size(); ++m) {
    const WalkerBody& w = walkers_[m];
    if (!w.placed || w.box.empty()) continue;
    const VertexBox clip{std::max(b.i0, w.box.i0), std::min(b.i1, w.box.i1),
                         std::max(b.j0, w.box.j0), std::min(b.j1, w.box.j1)};
    if (clip.empty()) continue;
    const float base = static_height_bilinear(w.shape.center[0], w.shape.center[1]);
    rasterize_obstacle(w.shape, static_cast<int>(obstacles_.size() + m + 1), base, clip);
  }
  // changed_: 1 the height changed (bit for bit), 2 the class, palette or object did.
  changed_.assign(was_h_.size(), 0);
  VertexBox moved;  // the vertices whose height changed
  moved.i0 = nx_;
  moved.j0 = ny_;
  for (int j = b.j0; j <= b.j1; ++j)
    for (int i = b.i0; i <= b.i1; ++i) {
      const int v = index(i, j);
      const std::size_t r = static_cast<std::size_t>(j - b.j0) * bw + (i - b.i0);
      const bool dh = std::memcmp(&was_h_[r], &h_[v], sizeof(float)) != 0;
      changed_[r] = static_cast<std::uint8_t>((dh ? 1 : 0) | (was_key_[r] != key(v) ? 2 : 0));
      if (dh) {
        moved.i0 = std::min(moved.i0, i);
        moved.i1 = std::max(moved.i1, i);
        moved.j0 = std::min(moved.j0, j);
        moved.j1 = std::max(moved.j1, j);
      }
    }
  auto changed = [&](int i, int j, std::uint8_t bits) {
    if (i < b.i0 || i > b.i1 || j < b.j0 || j > b.j1) return false;
    return (changed_[static_cast<std::size_t>(j - b.j0) * bw + (i - b.i0)] & bits) != 0;
  };
  if (shade_.baked)
    for (int j = std::max(0, b.j0 - 1); j <= std::min(ny_ - 1, b.j1 + 1); ++j)
      for (int i = std::max(0, b.i0 - 1); i <= std::min(nx_ - 1, b.i1 + 1); ++i)
        if (changed(i, j, 3) || changed(i - 1, j, 1) || changed(i + 1, j, 1) ||
            changed(i, j - 1, 1) || changed(i, j + 1, 1))
          bake_vertex(i, j);
  // The cells with a corner whose height changed.
  if (!moved.empty())
    update_bounds({std::max(0, moved.i0 - 1), std::min(nx_ - 2, moved.i1),
                   std::max(0, moved.j0 - 1), std::min(ny_ - 2, moved.j1)});
}

// build()'s acceleration grids over the given cells and the blocks, quads and super-blocks
// that hold them, each recomputed from the heights (max and min are exact in any order, so
// the values are a full build's).
void World::update_bounds(const VertexBox& c) {
  if (c.empty()) return;
  const int ncx = nx_ - 1, ncy = ny_ - 1;
  auto cell_lo = [&](int i, int j) {
    return std::min(std::min(h_[index(i, j)], h_[index(i + 1, j)]),
                    std::min(h_[index(i, j + 1)], h_[index(i + 1, j + 1)]));
  };
  for (int j = c.j0; j <= c.j1; ++j)
    for (int i = c.i0; i <= c.i1; ++i)
      cell_max_[static_cast<std::size_t>(j) * ncx + i] =
          std::max(std::max(h_[index(i, j)], h_[index(i + 1, j)]),
                   std::max(h_[index(i, j + 1)], h_[index(i + 1, j + 1)]));
  for (int bj = c.j0 / kBlock; bj <= c.j1 / kBlock; ++bj)
    for (int bi = c.i0 / kBlock; bi <= c.i1 / kBlock; ++bi) {
      float hi = -1e30f, lo = 1e30f;
      for (int j = bj * kBlock; j < std::min(ncy, (bj + 1) * kBlock); ++j)
        for (int i = bi * kBlock; i < std::min(ncx, (bi + 1) * kBlock); ++i) {
          hi = std::max(hi, cell_max_[static_cast<std::size_t>(j) * ncx + i]);
          lo = std::min(lo, cell_lo(i, j));
        }
      block_max_[static_cast<std::size_t>(bj) * bnx_ + bi] = hi;
      block_min_[static_cast<std::size_t>(bj) * bnx_ + bi] = lo;
    }
  for (int qj = c.j0 / kQuad; qj <= c.j1 / kQuad; ++qj)
    for (int qi = c.i0 / kQuad; qi <= c.i1 / kQuad; ++qi) {
      float m = -1e30f;
      for (int j = qj * kQuad; j < std::min(ncy, (qj + 1) * kQuad); ++j)
        for (int i = qi * kQuad; i < std::min(ncx, (qi + 1) * kQuad); ++i)
          m = std::max(m, cell_max_[static_cast<std::size_t>(j) * ncx + i]);
      quad_max_[static_cast<std::size_t>(qj) * qnx_ + qi] = m;
    }
  const int bi0 = c.i0 / kBlock, bi1 = c.i1 / kBlock, bj0 = c.j0 / kBlock, bj1 = c.j1 / kBlock;
  for (int sj = bj0 / kSuper; sj <= bj1 / kSuper; ++sj)
    for (int si = bi0 / kSuper; si <= bi1 / kSuper; ++si) {
      float m = -1e30f;
      for (int j = sj * kSuper; j < std::min(bny_, (sj + 1) * kSuper); ++j)
        for (int i = si * kSuper; i < std::min(bnx_, (si + 1) * kSuper); ++i)
          m = std::max(m, block_max_[static_cast<std::size_t>(j) * bnx_ + i]);
      super_max_[static_cast<std::size_t>(sj) * snx_ + si] = m;
    }
  // The map's extremes: a walker leaving the highest point lowers zmax (and the rays' start).
  zmax_ = *std::max_element(super_max_.begin(), super_max_.end());
  zmin_ = *std::min_element(block_min_.begin(), block_min_.end());
}

}  // namespace alight::drivers::sim
