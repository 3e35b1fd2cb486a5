// random_scenario(seed): varied, plausible worlds for segmentation training sets; the flight
// is fitted to the world (keep_flight_clear).
#include <algorithm>

#include "alight/drivers/scenario.hpp"
#include "noise.hpp"

namespace alight::drivers {

Scenario random_scenario(std::uint64_t seed) {
  sim::Rng rng(sim::mix64(seed * 0x2545f4914f6cdd1dULL + 0x1234ULL));
  Scenario s;
  s.name = "random_" + std::to_string(seed);
  s.seed = seed;
  s.palette_seed = static_cast<std::uint32_t>(sim::mix64(seed) | 1u);
  const bool indoor = rng.uniform() < 0.5;
  WorldSpec& w = s.world;
  w.indoor = indoor;
  w.walls = indoor;
  if (indoor) {
    w.size_m = {rng.uniform(14, 30), rng.uniform(8, 14)};
    w.ceiling_m = rng.uniform(3.5, 5.0);
    w.wall_height_m = w.ceiling_m;
    const Palette floors[] = {Palette::kConcrete, Palette::kTiles, Palette::kAsphalt};
    w.floor_palette = floors[rng.below(3)];
  } else {
    w.size_m = {rng.uniform(24, 40), rng.uniform(18, 30)};
    const Palette floors[] = {Palette::kGrass, Palette::kGrass, Palette::kSand, Palette::kAsphalt};
    w.floor_palette = floors[rng.below(4)];
  }
  const double sx = w.size_m[0], sy = w.size_m[1];
  auto somewhere = [&](double margin) {
    return std::array<double, 2>{rng.uniform(margin, sx - margin),
                                 rng.uniform(margin, sy - margin)};
  };
  // Flat surfaces: other safe materials and water.
  const int rugs = static_cast<int>(rng.below(4));
  for (int k = 0; k < rugs; ++k) {
    Region r;
    r.cls = SemanticClass::kSafeLanding;
    const Palette pals[] = {Palette::kTiles, Palette::kSand, Palette::kAsphalt, Palette::kConcrete,
                            Palette::kGrass};
    r.palette = pals[rng.below(indoor ? 4 : 5)];
    r.center = somewhere(2.0);
    r.size = {rng.uniform(2, 8), rng.uniform(1.5, 5)};
    r.yaw_deg = rng.uniform(0, 180);
    s.regions.push_back(r);
  }
  const int ponds = static_cast<int>(rng.below(indoor ? 2 : 4));
  for (int k = 0; k < ponds; ++k) {
    Region r;
    r.cls = SemanticClass::kWater;
    r.palette = Palette::kWater;
    r.center = somewhere(2.0);
    r.size = {rng.uniform(1, indoor ? 3 : 8), rng.uniform(1, indoor ? 3 : 6)};
    r.yaw_deg = rng.uniform(0, 180);
    s.regions.push_back(r);
  }
  const int ramps = static_cast<int>(rng.below(3));
  for (int k = 0; k < ramps; ++k) {
    Ramp r;
    r.center = somewhere(3.0);
    r.size = {rng.uniform(1.5, 4), rng.uniform(1, 3)};
    r.yaw_deg = rng.uniform(0, 360);
    r.angle_deg = rng.uniform(5, 30);
    r.plateau_m = rng.uniform() < 0.5 ? rng.uniform(0.5, 2) : 0.0;
    s.ramps.push_back(r);
  }
  const int rough = static_cast<int>(rng.below(indoor ? 2 : 4));
  for (int k = 0; k < rough; ++k) {
    RoughPatch r;
    r.center = somewhere(2.0);
    r.radius_m = rng.uniform(0.8, 3);
    r.amplitude_m = rng.uniform(0.03, 0.2);
    r.scale_m = rng.uniform(0.08, 0.4);
    s.rough.push_back(r);
  }
  auto gen = [&](std::vector<ObstacleType> types, double lo, double hi, double density) {
    ObstacleGenerator g;
    g.types = std::move(types);
    g.height_range_m = {lo, hi};
    g.density_per_m2 = density;
    g.min_gap_m = rng.uniform(0.2, 0.8);
    s.generators.push_back(g);
  };
  gen({ObstacleType::kBox}, 0.05, 0.3, rng.uniform(0.0, 0.12));
  gen({ObstacleType::kBox, ObstacleType::kBox, ObstacleType::kSphere}, 0.3, 1.0,
      rng.uniform(0.0, 0.08));
  gen({ObstacleType::kCylinder}, 1.5, 1.9, rng.uniform(0.0, 0.03));
  if (indoor) {
    gen({ObstacleType::kWall}, 1.0, 2.5, rng.uniform(0.0, 0.015));
    gen({ObstacleType::kBox}, 1.0, 2.2, rng.uniform(0.0, 0.02));
  } else {
    gen({ObstacleType::kCone}, 2.0, 6.0, rng.uniform(0.0, 0.03));
    gen({ObstacleType::kSphere}, 0.3, 1.2, rng.uniform(0.0, 0.04));
    gen({ObstacleType::kVehicle}, 1.4, 1.7, rng.uniform(0.0, 0.008));
  }
  Lighting& l = s.lighting;
  l.azimuth_deg = rng.uniform(0, 360);
  l.elevation_deg = rng.uniform(25, 85);
  l.ambient = rng.uniform(0.25, 0.6);
  l.brightness = rng.uniform(0.6, 1.4);
  l.tint = {rng.uniform(0.9, 1.1), rng.uniform(0.9, 1.1), rng.uniform(0.9, 1.1)};
  s.rig.pitch_deg = rng.uniform() < 0.6 ? 90.0 : 45.0;
  PathSpec& p = s.path;
  p.altitude_m = rng.uniform(1.5, 4.0);
  p.speed_mps = rng.uniform(1.0, 2.0);
  p.center = {0.5 * sx, 0.5 * sy};
  p.size = {sx - 3.0, sy - 3.0};
  p.type = rng.uniform() < 0.5 ? PathType::kLawnmower : PathType::kFigure8;
  p.spacing_m = rng.uniform(1.5, 3.0);
  p.yaw_follow = rng.uniform() < 0.5;
  p.yaw_deg = rng.uniform(0, 360);
  s.image_noise = rng.uniform(1.0, 4.0);
  // The world and the altitude above are drawn independently, so the flight could pass
  // through a tall box, a crown or a person (several seeds did): move it clear. A flight
  // that already clears the world is left as drawn (those seeds' images are unchanged).
  // It cannot fail here (the path keeps 1.5 m from the walls); if it did, the flight stays
  // where it was put and `alight sim` warns about the clearance.
  (void)keep_flight_clear(&s);
  return s;
}

}  // namespace alight::drivers
