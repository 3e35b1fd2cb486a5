// Scenario YAML parsing (schema in include/alight/drivers/scenario.hpp, docs/simulator.md).
// Errors name "file:line: key: what"; yaml-cpp lines are 0-based, reported 1-based.
#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "alight/drivers/scenario.hpp"

namespace alight::drivers {
namespace {

class Parser {
 public:
  explicit Parser(const std::string& file) : file_(file) {}

  Status error(const YAML::Node& n, const std::string& key, const std::string& what) const {
    const int line = n.IsDefined() ? n.Mark().line + 1 : 0;
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s: %s", file_.c_str(), line,
                        key.c_str(), what.c_str());
  }

  // Reads an optional scalar; a present but malformed value is an error.
  template <class T>
  Status get(const YAML::Node& map, const std::string& key, const std::string& path, T* out) {
    const YAML::Node n = map[key];
    if (!n) return Status::ok();
    if (!n.IsScalar()) return error(n, path + key, "expected a scalar");
    try {
      *out = n.as<T>();
    } catch (const YAML::Exception&) {
      return error(n, path + key, "cannot read '" + n.Scalar() + "'");
    }
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(*out)) return error(n, path + key, "not a finite number");
    }
    return Status::ok();
  }

  template <std::size_t N>
  Status get_array(const YAML::Node& map, const std::string& key, const std::string& path,
                   std::array<double, N>* out) {
    const YAML::Node n = map[key];
    if (!n) return Status::ok();
    if (!n.IsSequence() || n.size() != N)
      return error(n, path + key, "expected a list of " + std::to_string(N) + " numbers");
    for (std::size_t i = 0; i < N; ++i) {
      try {
        (*out)[i] = n[i].as<double>();
      } catch (const YAML::Exception&) {
        return error(n[i], path + key, "cannot read '" + n[i].Scalar() + "' as a number");
      }
      if (!std::isfinite((*out)[i])) return error(n[i], path + key, "not a finite number");
    }
    return Status::ok();
  }

  Status get_class(const YAML::Node& map, const std::string& key, const std::string& path,
                   SemanticClass* out) {
    const YAML::Node n = map[key];
    if (!n) return Status::ok();
    if (!n.IsScalar() || !parse_class_name(n.Scalar(), out))
      return error(n, path + key, "unknown class '" + (n.IsScalar() ? n.Scalar() : "") + "'");
    return Status::ok();
  }

  Status get_palette(const YAML::Node& map, const std::string& key, const std::string& path,
                     Palette* out) {
    const YAML::Node n = map[key];
    if (!n) return Status::ok();
    static const std::pair<const char*, Palette> kNames[] = {
        {"default", Palette::kDefault}, {"concrete", Palette::kConcrete},
        {"grass", Palette::kGrass},     {"asphalt", Palette::kAsphalt},
        {"tiles", Palette::kTiles},     {"sand", Palette::kSand},
        {"water", Palette::kWater}};
    if (n.IsScalar())
      for (const auto& [name, p] : kNames)
        if (n.Scalar() == name) {
          *out = p;
          return Status::ok();
        }
    return error(n, path + key, "unknown palette (concrete, grass, asphalt, tiles, sand, water)");
  }

  // Rejects keys that the schema does not know: a typo must not pass silently.
  Status known_keys(const YAML::Node& map, const std::string& path,
                    std::initializer_list<const char*> keys) {
    if (!map.IsMap()) return error(map, path.empty() ? "document" : path, "expected a mapping");
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      bool ok = false;
      for (const char* known : keys) ok |= (k == known);
      if (!ok) return error(kv.first, path + k, "unknown key");
    }
    return Status::ok();
  }

  Status parse(const YAML::Node& root, Scenario* s);

 private:
  Status parse_obstacle(const YAML::Node& n, const std::string& path, Obstacle* o);
  std::string file_;
};

Status Parser::parse_obstacle(const YAML::Node& n, const std::string& p, Obstacle* o) {
  ALIGHT_RETURN_IF_ERROR(
      known_keys(n, p,
                 {"type", "center", "size", "yaw_deg", "radius_m", "height_m", "center_z_m", "from",
                  "to", "thickness_m", "class", "terrain"}));
  std::string type = "box";
  ALIGHT_RETURN_IF_ERROR(get(n, "type", p, &type));
  static const std::pair<const char*, std::pair<ObstacleType, SemanticClass>> kTypes[] = {
      {"box", {ObstacleType::kBox, SemanticClass::kManMadeObstacles}},
      {"cylinder", {ObstacleType::kCylinder, SemanticClass::kPeopleAnimals}},
      {"person", {ObstacleType::kCylinder, SemanticClass::kPeopleAnimals}},
      {"cone", {ObstacleType::kCone, SemanticClass::kTrees}},
      {"tree", {ObstacleType::kCone, SemanticClass::kTrees}},
      {"sphere", {ObstacleType::kSphere, SemanticClass::kNatureObstacles}},
      {"bush", {ObstacleType::kSphere, SemanticClass::kNatureObstacles}},
      {"vehicle", {ObstacleType::kVehicle, SemanticClass::kVehicles}},
      {"wall", {ObstacleType::kWall, SemanticClass::kBuildings}}};
  bool found = false;
  for (const auto& [name, tc] : kTypes)
    if (type == name) {
      o->type = tc.first;
      o->cls = tc.second;
      found = true;
    }
  if (!found)
    return error(n["type"], p + "type",
                 "unknown obstacle type '" + type +
                     "' (box, cylinder/person, cone/tree, sphere/bush, vehicle, wall)");
  if (o->type == ObstacleType::kVehicle) o->size = {4.2, 1.8, 1.5};
  ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &o->center));
  ALIGHT_RETURN_IF_ERROR(get_array(n, "size", p, &o->size));
  ALIGHT_RETURN_IF_ERROR(get(n, "yaw_deg", p, &o->yaw_deg));
  ALIGHT_RETURN_IF_ERROR(get(n, "radius_m", p, &o->radius_m));
  ALIGHT_RETURN_IF_ERROR(get(n, "height_m", p, &o->height_m));
  ALIGHT_RETURN_IF_ERROR(get(n, "center_z_m", p, &o->center_z_m));
  ALIGHT_RETURN_IF_ERROR(get_array(n, "from", p, &o->from));
  ALIGHT_RETURN_IF_ERROR(get_array(n, "to", p, &o->to));
  ALIGHT_RETURN_IF_ERROR(get(n, "thickness_m", p, &o->thickness_m));
  ALIGHT_RETURN_IF_ERROR(get_class(n, "class", p, &o->cls));
  ALIGHT_RETURN_IF_ERROR(get(n, "terrain", p, &o->terrain));
  if (o->size[0] <= 0 || o->size[1] <= 0 || o->size[2] <= 0 || o->radius_m <= 0 ||
      o->height_m <= 0 || o->thickness_m <= 0)
    return error(n, p, "sizes, radius_m, height_m and thickness_m must be > 0");
  return Status::ok();
}

Status Parser::parse(const YAML::Node& root, Scenario* s) {
  ALIGHT_RETURN_IF_ERROR(
      known_keys(root, "",
                 {"name", "description", "seed", "random", "hazard", "world", "lighting", "regions",
                  "ramps", "rough", "pits", "obstacles", "generate", "walkers", "intruder", "rig",
                  "path", "odometry", "render"}));
  if (root["random"] && root["hazard"])
    return error(root["hazard"], "hazard", "give random or hazard, not both");
  // A generated world to start from; the keys below override parts of it.
  for (const char* key : {"random", "hazard"}) {
    const YAML::Node r = root[key];
    if (!r) continue;
    const std::string p = std::string(key) + ".";
    const bool hazard = key[0] == 'h';
    if (hazard)
      ALIGHT_RETURN_IF_ERROR(known_keys(r, p, {"seed", "walkers"}));
    else
      ALIGHT_RETURN_IF_ERROR(known_keys(r, p, {"seed"}));
    std::uint64_t seed = 1;
    ALIGHT_RETURN_IF_ERROR(get(r, "seed", p, &seed));
    HazardOptions options;
    if (hazard) ALIGHT_RETURN_IF_ERROR(get(r, "walkers", p, &options.walkers));
    *s = hazard ? hazard_scenario(seed, nullptr, options) : random_scenario(seed);
  }
  ALIGHT_RETURN_IF_ERROR(get(root, "name", "", &s->name));
  ALIGHT_RETURN_IF_ERROR(get(root, "seed", "", &s->seed));
  if (const YAML::Node w = root["world"]) {
    const std::string p = "world.";
    ALIGHT_RETURN_IF_ERROR(known_keys(w, p,
                                      {"size_m", "origin_m", "cell_m", "indoor", "ceiling_m",
                                       "walls", "wall_height_m", "floor_class", "floor_palette"}));
    ALIGHT_RETURN_IF_ERROR(get_array(w, "size_m", p, &s->world.size_m));
    ALIGHT_RETURN_IF_ERROR(get_array(w, "origin_m", p, &s->world.origin_m));
    ALIGHT_RETURN_IF_ERROR(get(w, "cell_m", p, &s->world.cell_m));
    ALIGHT_RETURN_IF_ERROR(get(w, "indoor", p, &s->world.indoor));
    ALIGHT_RETURN_IF_ERROR(get(w, "ceiling_m", p, &s->world.ceiling_m));
    ALIGHT_RETURN_IF_ERROR(get(w, "walls", p, &s->world.walls));
    ALIGHT_RETURN_IF_ERROR(get(w, "wall_height_m", p, &s->world.wall_height_m));
    ALIGHT_RETURN_IF_ERROR(get_class(w, "floor_class", p, &s->world.floor_class));
    ALIGHT_RETURN_IF_ERROR(get_palette(w, "floor_palette", p, &s->world.floor_palette));
    if (!(s->world.cell_m >= 0.005 && s->world.cell_m <= 0.2))
      return error(w["cell_m"], p + "cell_m", "must be in [0.005, 0.2]");
    if (!(s->world.size_m[0] > 0.5 && s->world.size_m[1] > 0.5))
      return error(w["size_m"], p + "size_m", "must be > 0.5 m");
  }
  if (const YAML::Node l = root["lighting"]) {
    const std::string p = "lighting.";
    ALIGHT_RETURN_IF_ERROR(
        known_keys(l, p, {"azimuth_deg", "elevation_deg", "ambient", "brightness", "tint"}));
    ALIGHT_RETURN_IF_ERROR(get(l, "azimuth_deg", p, &s->lighting.azimuth_deg));
    ALIGHT_RETURN_IF_ERROR(get(l, "elevation_deg", p, &s->lighting.elevation_deg));
    ALIGHT_RETURN_IF_ERROR(get(l, "ambient", p, &s->lighting.ambient));
    ALIGHT_RETURN_IF_ERROR(get(l, "brightness", p, &s->lighting.brightness));
    ALIGHT_RETURN_IF_ERROR(get_array(l, "tint", p, &s->lighting.tint));
  }
  auto each = [&](const char* key, auto fn) -> Status {
    const YAML::Node list = root[key];
    if (!list) return Status::ok();
    if (!list.IsSequence()) return error(list, key, "expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string p = std::string(key) + "[" + std::to_string(i) + "].";
      ALIGHT_RETURN_IF_ERROR(fn(list[i], p));
    }
    return Status::ok();
  };
  ALIGHT_RETURN_IF_ERROR(each("regions", [&](const YAML::Node& n, const std::string& p) {
    Region r;
    ALIGHT_RETURN_IF_ERROR(known_keys(n, p, {"class", "center", "size", "yaw_deg", "palette"}));
    ALIGHT_RETURN_IF_ERROR(get_class(n, "class", p, &r.cls));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &r.center));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "size", p, &r.size));
    ALIGHT_RETURN_IF_ERROR(get(n, "yaw_deg", p, &r.yaw_deg));
    ALIGHT_RETURN_IF_ERROR(get_palette(n, "palette", p, &r.palette));
    s->regions.push_back(r);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("ramps", [&](const YAML::Node& n, const std::string& p) {
    Ramp r;
    ALIGHT_RETURN_IF_ERROR(
        known_keys(n, p, {"center", "size", "yaw_deg", "angle_deg", "plateau_m", "class"}));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &r.center));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "size", p, &r.size));
    ALIGHT_RETURN_IF_ERROR(get(n, "yaw_deg", p, &r.yaw_deg));
    ALIGHT_RETURN_IF_ERROR(get(n, "angle_deg", p, &r.angle_deg));
    ALIGHT_RETURN_IF_ERROR(get(n, "plateau_m", p, &r.plateau_m));
    ALIGHT_RETURN_IF_ERROR(get_class(n, "class", p, &r.cls));
    if (!(r.angle_deg >= 0 && r.angle_deg < 80))
      return error(n["angle_deg"], p + "angle_deg", "must be in [0, 80)");
    s->ramps.push_back(r);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("rough", [&](const YAML::Node& n, const std::string& p) {
    RoughPatch r;
    ALIGHT_RETURN_IF_ERROR(known_keys(n, p, {"center", "radius_m", "amplitude_m", "scale_m"}));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &r.center));
    ALIGHT_RETURN_IF_ERROR(get(n, "radius_m", p, &r.radius_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "amplitude_m", p, &r.amplitude_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "scale_m", p, &r.scale_m));
    s->rough.push_back(r);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("pits", [&](const YAML::Node& n, const std::string& p) {
    Pit r;
    ALIGHT_RETURN_IF_ERROR(known_keys(n, p, {"center", "size", "yaw_deg", "depth_m", "round"}));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &r.center));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "size", p, &r.size));
    ALIGHT_RETURN_IF_ERROR(get(n, "yaw_deg", p, &r.yaw_deg));
    ALIGHT_RETURN_IF_ERROR(get(n, "depth_m", p, &r.depth_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "round", p, &r.round));
    if (!(r.size[0] > 0 && r.size[1] > 0)) return error(n, p + "size", "must be > 0");
    if (!(r.depth_m > 0 && r.depth_m <= 10))
      return error(n["depth_m"], p + "depth_m", "must be in (0, 10]");
    s->pits.push_back(r);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("obstacles", [&](const YAML::Node& n, const std::string& p) {
    Obstacle o;
    ALIGHT_RETURN_IF_ERROR(parse_obstacle(n, p, &o));
    s->obstacles.push_back(o);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("generate", [&](const YAML::Node& n, const std::string& p) {
    ObstacleGenerator g;
    ALIGHT_RETURN_IF_ERROR(known_keys(
        n, p,
        {"count", "density_per_m2", "heights", "height_range_m", "types", "area", "min_gap_m"}));
    ALIGHT_RETURN_IF_ERROR(get(n, "count", p, &g.count));
    ALIGHT_RETURN_IF_ERROR(get(n, "density_per_m2", p, &g.density_per_m2));
    if (const YAML::Node h = n["heights"]) {
      const std::string v = h.IsScalar() ? h.Scalar() : "";
      if (v == "low")
        g.height_range_m = {0.05, 0.3};
      else if (v == "medium")
        g.height_range_m = {0.3, 1.0};
      else if (v == "high")
        g.height_range_m = {1.0, 2.5};
      else
        return error(h, p + "heights", "expected low, medium or high");
    }
    ALIGHT_RETURN_IF_ERROR(get_array(n, "height_range_m", p, &g.height_range_m));
    if (!(g.height_range_m[0] > 0 && g.height_range_m[1] >= g.height_range_m[0]))
      return error(n, p + "height_range_m", "need 0 < min <= max");
    if (const YAML::Node t = n["types"]) {
      if (!t.IsSequence()) return error(t, p + "types", "expected a list");
      g.types.clear();
      for (std::size_t k = 0; k < t.size(); ++k) {
        Obstacle probe;
        YAML::Node tmp;
        tmp["type"] = t[k].IsScalar() ? t[k].Scalar() : std::string("?");
        if (!parse_obstacle(tmp, p + "types.", &probe))
          return error(t[k], p + "types", "unknown obstacle type");
        g.types.push_back(probe.type);
      }
    }
    if (const YAML::Node a = n["area"]) {
      ALIGHT_RETURN_IF_ERROR(known_keys(a, p + "area.", {"center", "size"}));
      g.has_area = true;
      g.area_center = {s->world.origin_m[0] + 0.5 * s->world.size_m[0],
                       s->world.origin_m[1] + 0.5 * s->world.size_m[1]};
      g.area_size = s->world.size_m;
      ALIGHT_RETURN_IF_ERROR(get_array(a, "center", p + "area.", &g.area_center));
      ALIGHT_RETURN_IF_ERROR(get_array(a, "size", p + "area.", &g.area_size));
    }
    ALIGHT_RETURN_IF_ERROR(get(n, "min_gap_m", p, &g.min_gap_m));
    if (g.count > 100000 || g.density_per_m2 < 0 || g.density_per_m2 > 10)
      return error(n, p, "count <= 100000 and density_per_m2 in [0, 10]");
    s->generators.push_back(g);
    return Status::ok();
  }));
  ALIGHT_RETURN_IF_ERROR(each("walkers", [&](const YAML::Node& n, const std::string& p) {
    Walker w;
    ALIGHT_RETURN_IF_ERROR(
        known_keys(n, p, {"radius_m", "height_m", "start", "path", "speed_mps", "start_s"}));
    if (!n["start"]) return error(n, p + "start", "missing (where the walker stands at first)");
    ALIGHT_RETURN_IF_ERROR(get(n, "radius_m", p, &w.radius_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "height_m", p, &w.height_m));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "start", p, &w.start));
    ALIGHT_RETURN_IF_ERROR(get(n, "speed_mps", p, &w.speed_mps));
    ALIGHT_RETURN_IF_ERROR(get(n, "start_s", p, &w.start_s));
    if (const YAML::Node pts = n["path"]) {
      if (!pts.IsSequence()) return error(pts, p + "path", "expected a list of [x, y]");
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const std::string q = p + "path[" + std::to_string(i) + "]";
        if (!pts[i].IsSequence() || pts[i].size() != 2) return error(pts[i], q, "expected [x, y]");
        YAML::Node holder;
        holder["p"] = pts[i];
        std::array<double, 2> xy{};
        if (!get_array(holder, "p", q, &xy)) return error(pts[i], q, "expected [x, y]");
        w.path.push_back(xy);
      }
    }
    if (!(w.radius_m > 0 && w.radius_m <= 5))
      return error(n["radius_m"], p + "radius_m", "must be in (0, 5]");
    if (!(w.height_m > 0 && w.height_m <= 10))
      return error(n["height_m"], p + "height_m", "must be in (0, 10]");
    if (!(w.speed_mps > 0 && w.speed_mps <= 20))
      return error(n["speed_mps"], p + "speed_mps", "must be in (0, 20]");
    if (!(w.start_s >= 0)) return error(n["start_s"], p + "start_s", "must be >= 0");
    s->walkers.push_back(w);
    return Status::ok();
  }));
  if (const YAML::Node n = root["intruder"]) {
    const std::string p = "intruder.";
    Intruder in;
    ALIGHT_RETURN_IF_ERROR(known_keys(
        n, p, {"radius_m", "height_m", "speed_mps", "start_offset_m", "trigger_height_m"}));
    ALIGHT_RETURN_IF_ERROR(get(n, "radius_m", p, &in.radius_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "height_m", p, &in.height_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "speed_mps", p, &in.speed_mps));
    ALIGHT_RETURN_IF_ERROR(get(n, "start_offset_m", p, &in.start_offset_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "trigger_height_m", p, &in.trigger_height_m));
    if (!(in.radius_m > 0 && in.radius_m <= 5))
      return error(n["radius_m"], p + "radius_m", "must be in (0, 5]");
    if (!(in.height_m > 0 && in.height_m <= 10))
      return error(n["height_m"], p + "height_m", "must be in (0, 10]");
    if (!(in.speed_mps > 0 && in.speed_mps <= 20))
      return error(n["speed_mps"], p + "speed_mps", "must be in (0, 20]");
    if (!(in.start_offset_m >= 0 && in.start_offset_m <= 100))
      return error(n["start_offset_m"], p + "start_offset_m", "must be in [0, 100]");
    if (!(in.trigger_height_m > 0 && in.trigger_height_m <= 100))
      return error(n["trigger_height_m"], p + "trigger_height_m", "must be in (0, 100]");
    s->intruder = in;
  }
  if (const YAML::Node r = root["rig"]) {
    const std::string p = "rig.";
    ALIGHT_RETURN_IF_ERROR(
        known_keys(r, p, {"width", "height", "stereo", "rgb", "mount", "pitch_deg", "offset_m"}));
    ALIGHT_RETURN_IF_ERROR(get(r, "width", p, &s->rig.width));
    ALIGHT_RETURN_IF_ERROR(get(r, "height", p, &s->rig.height));
    s->rig.rgb_width = s->rig.width;
    s->rig.rgb_height = s->rig.height;
    if (const YAML::Node st = r["stereo"]) {
      const std::string q = p + "stereo.";
      ALIGHT_RETURN_IF_ERROR(known_keys(st, q, {"fx", "fy", "cx", "cy", "baseline_m"}));
      ALIGHT_RETURN_IF_ERROR(get(st, "fx", q, &s->rig.fx));
      ALIGHT_RETURN_IF_ERROR(get(st, "fy", q, &s->rig.fy));
      ALIGHT_RETURN_IF_ERROR(get(st, "cx", q, &s->rig.cx));
      ALIGHT_RETURN_IF_ERROR(get(st, "cy", q, &s->rig.cy));
      ALIGHT_RETURN_IF_ERROR(get(st, "baseline_m", q, &s->rig.baseline_m));
    }
    if (const YAML::Node c = r["rgb"]) {
      const std::string q = p + "rgb.";
      ALIGHT_RETURN_IF_ERROR(known_keys(
          c, q, {"width", "height", "fx", "fy", "cx", "cy", "translation_m", "rpy_deg"}));
      ALIGHT_RETURN_IF_ERROR(get(c, "width", q, &s->rig.rgb_width));
      ALIGHT_RETURN_IF_ERROR(get(c, "height", q, &s->rig.rgb_height));
      ALIGHT_RETURN_IF_ERROR(get(c, "fx", q, &s->rig.rgb_fx));
      ALIGHT_RETURN_IF_ERROR(get(c, "fy", q, &s->rig.rgb_fy));
      ALIGHT_RETURN_IF_ERROR(get(c, "cx", q, &s->rig.rgb_cx));
      ALIGHT_RETURN_IF_ERROR(get(c, "cy", q, &s->rig.rgb_cy));
      ALIGHT_RETURN_IF_ERROR(get_array(c, "translation_m", q, &s->rig.rgb_translation_m));
      ALIGHT_RETURN_IF_ERROR(get_array(c, "rpy_deg", q, &s->rig.rgb_rpy_deg));
    }
    if (const YAML::Node m = r["mount"]) {
      const std::string v = m.IsScalar() ? m.Scalar() : "";
      if (v == "down")
        s->rig.pitch_deg = 90.0;
      else if (v == "tilted45")
        s->rig.pitch_deg = 45.0;
      else
        return error(m, p + "mount", "expected down or tilted45");
    }
    ALIGHT_RETURN_IF_ERROR(get(r, "pitch_deg", p, &s->rig.pitch_deg));
    ALIGHT_RETURN_IF_ERROR(get_array(r, "offset_m", p, &s->rig.offset_m));
    if (s->rig.width < 8 || s->rig.height < 8 || s->rig.width > 8192 || s->rig.height > 8192)
      return error(r, p + "width", "image size must be in [8, 8192]");
    if (!(s->rig.fx > 0 && s->rig.fy > 0 && s->rig.baseline_m > 0))
      return error(r, p + "stereo", "fx, fy and baseline_m must be > 0");
  }
  if (const YAML::Node n = root["path"]) {
    const std::string p = "path.";
    ALIGHT_RETURN_IF_ERROR(
        known_keys(n, p,
                   {"type", "altitude_m", "speed_mps", "camera_rate_hz", "pose_rate_hz", "center",
                    "size", "laps", "spacing_m", "points", "yaw", "yaw_deg"}));
    if (const YAML::Node t = n["type"]) {
      const std::string v = t.IsScalar() ? t.Scalar() : "";
      if (v == "figure8")
        s->path.type = PathType::kFigure8;
      else if (v == "waypoints")
        s->path.type = PathType::kWaypoints;
      else if (v == "lawnmower")
        s->path.type = PathType::kLawnmower;
      else
        return error(t, p + "type", "expected figure8, waypoints or lawnmower");
    }
    ALIGHT_RETURN_IF_ERROR(get(n, "altitude_m", p, &s->path.altitude_m));
    ALIGHT_RETURN_IF_ERROR(get(n, "speed_mps", p, &s->path.speed_mps));
    ALIGHT_RETURN_IF_ERROR(get(n, "camera_rate_hz", p, &s->path.camera_rate_hz));
    ALIGHT_RETURN_IF_ERROR(get(n, "pose_rate_hz", p, &s->path.pose_rate_hz));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "center", p, &s->path.center));
    ALIGHT_RETURN_IF_ERROR(get_array(n, "size", p, &s->path.size));
    ALIGHT_RETURN_IF_ERROR(get(n, "laps", p, &s->path.laps));
    ALIGHT_RETURN_IF_ERROR(get(n, "spacing_m", p, &s->path.spacing_m));
    if (const YAML::Node pts = n["points"]) {
      if (!pts.IsSequence()) return error(pts, p + "points", "expected a list of [x, y, z]");
      s->path.points.clear();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        std::array<double, 3> w{};
        YAML::Node holder;
        holder["p"] = pts[i];
        const Status st = get_array(holder, "p", p + "points[" + std::to_string(i) + "]", &w);
        if (!st)
          return error(pts[i], p + "points[" + std::to_string(i) + "]", "expected [x, y, z]");
        s->path.points.push_back(w);
      }
    }
    if (const YAML::Node y = n["yaw"]) {
      const std::string v = y.IsScalar() ? y.Scalar() : "";
      if (v == "fixed")
        s->path.yaw_follow = false;
      else if (v == "follow")
        s->path.yaw_follow = true;
      else
        return error(y, p + "yaw", "expected fixed or follow");
    }
    ALIGHT_RETURN_IF_ERROR(get(n, "yaw_deg", p, &s->path.yaw_deg));
    if (!(s->path.speed_mps > 0)) return error(n["speed_mps"], p + "speed_mps", "must be > 0");
    if (!(s->path.camera_rate_hz > 0 && s->path.pose_rate_hz >= s->path.camera_rate_hz &&
          s->path.pose_rate_hz <= 10000))
      return error(n, p + "camera_rate_hz", "need 0 < camera_rate_hz <= pose_rate_hz <= 10000");
    if (s->path.type == PathType::kWaypoints && s->path.points.size() < 2)
      return error(n, p + "points", "waypoints need at least 2 points");
  }
  if (const YAML::Node o = root["odometry"]) {
    const std::string p = "odometry.";
    ALIGHT_RETURN_IF_ERROR(known_keys(
        o, p, {"position_noise_m", "yaw_noise_deg", "drift_m_per_sqrt_s", "yaw_drift_deg_per_s"}));
    ALIGHT_RETURN_IF_ERROR(get(o, "position_noise_m", p, &s->odometry.position_noise_m));
    ALIGHT_RETURN_IF_ERROR(get(o, "yaw_noise_deg", p, &s->odometry.yaw_noise_deg));
    ALIGHT_RETURN_IF_ERROR(get(o, "drift_m_per_sqrt_s", p, &s->odometry.drift_m_per_sqrt_s));
    ALIGHT_RETURN_IF_ERROR(get(o, "yaw_drift_deg_per_s", p, &s->odometry.yaw_drift_deg_per_s));
  }
  if (const YAML::Node r = root["render"]) {
    ALIGHT_RETURN_IF_ERROR(known_keys(r, "render.", {"image_noise"}));
    ALIGHT_RETURN_IF_ERROR(get(r, "image_noise", "render.", &s->image_noise));
  }
  return Status::ok();
}

}  // namespace

bool parse_class_name(const std::string& name, SemanticClass* out) {
  for (int i = 0; i < kNumSemanticClasses; ++i)
    if (name == kSemanticClassNames[i]) {
      *out = static_cast<SemanticClass>(i);
      return true;
    }
  return false;
}

Status parse_scenario(const std::string& text, const std::string& source, Scenario* out) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: yaml: %s", source.c_str(),
                        e.mark.line + 1, e.msg.c_str());
  }
  Scenario s;
  Parser parser(source);
  try {
    ALIGHT_RETURN_IF_ERROR(parser.parse(root, &s));
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", source.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
  *out = std::move(s);
  return Status::ok();
}

Status load_scenario(const std::string& path, Scenario* out) {
  std::ifstream in(path);
  if (!in) return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scenario(ss.str(), path, out);
}

bool is_seed_argument(const std::string& arg) {
  return arg.rfind("random:", 0) == 0 || arg.rfind("hazard:", 0) == 0;
}

Status scenario_from_argument(const std::string& arg, Scenario* out) {
  if (!is_seed_argument(arg)) return load_scenario(arg, out);
  const bool hazard = arg[0] == 'h';
  const char* digits = arg.c_str() + 7;  // both prefixes are 7 characters
  char* end = nullptr;
  // strtoull accepts leading blanks and a sign ("-1" wraps): a seed is plain digits only.
  const bool digits_only = *digits >= '0' && *digits <= '9';
  errno = 0;
  const unsigned long long seed = std::strtoull(digits, &end, 10);
  bool ok = digits_only && end != digits && errno != ERANGE;
  // hazard:SEED, then +walk and +intruder, each at most once, in either order.
  HazardOptions options;
  std::string rest = ok ? std::string(end) : std::string();
  while (ok && hazard && !rest.empty()) {
    if (rest.rfind("+walk", 0) == 0 && !options.walkers) {
      options.walkers = true;
      rest.erase(0, 5);
    } else if (rest.rfind("+intruder", 0) == 0 && !options.intruder) {
      options.intruder = true;
      rest.erase(0, 9);
    } else {
      ok = false;
    }
  }
  if (!ok || !rest.empty())
    return Status::make(
        StatusCode::kInvalidArgument, "'%s': expected %s", arg.c_str(),
        hazard ? "hazard:SEED, hazard:SEED+walk or hazard:SEED+intruder" : "random:SEED");
  *out = hazard ? hazard_scenario(seed, nullptr, options) : random_scenario(seed);
  return Status::ok();
}

}  // namespace alight::drivers
