// Scenario: the description of one deterministic simulated world, camera rig and flight.
//
// A scenario is data only; Simulator::create() turns it into a world (a 2.5D height map
// with per-vertex class and colour), a trajectory and a camera rig. The same scenario
// always gives the same bytes.
//
// ==YAML schema== (graphs/scenarios/*.yaml; every key is optional unless marked; units in
// the names; angles in degrees; full description with examples in docs/simulator.md)
//
//   name: hall_high_density          # free text
//   seed: 1                          # drives obstacle generation, textures, noise
//   random: {seed: N}                # instead of everything else: random_scenario(N);
//                                    # rig/path/odometry given beside it override
//   hazard: {seed: N}                # the same with hazard_scenario(N) (not with random);
//                                    # walkers: true adds its people who walk (HazardOptions)
//   world:
//     size_m: [26, 10]               # extent in world x, y; the world spans
//     origin_m: [0, 0]               #   [origin, origin + size] (corner, metres)
//     cell_m: 0.02                   # height-map resolution
//     indoor: true                   # ceiling at ceiling_m (else: sky beyond the world)
//     ceiling_m: 4.0
//     walls: true                    # perimeter walls, class buildings
//     wall_height_m: 4.0
//     floor_class: safe_landing_site # class names as in alight::kSemanticClassNames
//     floor_palette: concrete        # concrete | grass | asphalt | tiles | sand
//   lighting: {azimuth_deg: 30, elevation_deg: 60, ambient: 0.45, brightness: 1.0,
//              tint: [1, 1, 1]}      # tint is RGB gain
//   regions:                         # flat surfaces of a class (water, rugs, gravel)
//     - {class: water, center: [x, y], size: [sx, sy], yaw_deg: 0, palette: water}
//   ramps:                           # a wedge rising along its local x
//     - {center: [x, y], size: [length, width], yaw_deg: 0, angle_deg: 10, plateau_m: 0}
//   rough:                           # bumpy ground: heights in [0, amplitude_m]
//     - {center: [x, y], radius_m: 1.5, amplitude_m: 0.08, scale_m: 0.15}
//   pits:                            # potholes, ditches: the terrain inside drops by
//     - {center: [x, y], size: [sx, sy], yaw_deg: 0, depth_m: 0.1, round: false}
//                                    # depth_m (after ramps and rough ground, before
//                                    # obstacles); round: an ellipse inside size
//   obstacles:
//     - {type: box, center: [x, y], size: [sx, sy, sz], yaw_deg: 0, class: man_made_obstacles}
//     - {type: box, ..., class: safe_landing_site, terrain: true}  # a platform, a kerb: its
//                                    # top is ground (the truth may call it safe)
//     - {type: cylinder, center: [x, y], radius_m: 0.25, height_m: 1.75}  # person
//     - {type: cone, center: [x, y], radius_m: 1, height_m: 3}            # tree
//     - {type: sphere, center: [x, y], radius_m: 0.5, center_z_m: 0.1}    # bush
//     - {type: vehicle, center: [x, y], size: [4.2, 1.8, 1.5], yaw_deg: 0}
//     - {type: wall, from: [x, y], to: [x, y], thickness_m: 0.2, height_m: 2.5}
//   walkers:                         # people who walk (Simulator::set_time moves them)
//     - {start: [x, y],              # required: where it stands until start_s
//        path: [[x, y], ...],        # walked start -> path[0] -> ... -> last and back, again
//                                    # and again; without a path it stands at start
//        speed_mps: 1.2, start_s: 0, # walking speed; seconds after the first frame
//        radius_m: 0.25, height_m: 1.75}  # a cylinder, class people_animals, an obstacle
//   intruder:                        # one more walker, parked off the map until the flight
//     {radius_m: 0.25, height_m: 1.75, speed_mps: 1.2,  # sends it onto its landing site
//      start_offset_m: 3.0,          # (Simulator::send_walker): it appears this far away
//      trigger_height_m: 2.5}        # when the vehicle descends over the site below this
//   generate:                        # obstacles drawn from the seed
//     - {count: 30} or {density_per_m2: 0.1}
//       heights: low | medium | high # 0.05-0.3 m, 0.3-1 m, 1-2.5 m; or height_range_m: [a,b]
//       types: [box, cylinder, cone, sphere, vehicle]
//       area: {center: [x, y], size: [sx, sy]}   # default: the world minus a 0.5 m margin
//       min_gap_m: 0.3               # free space kept between generated obstacles
//   rig:
//     width: 640, height: 480
//     stereo: {fx: 430, fy: 430, cx: 319.5, cy: 239.5, baseline_m: 0.05}
//     rgb: {width: 640, height: 480, fx: 470, fy: 470, cx: 322.0, cy: 236.5,
//           translation_m: [0.025, 0.003, 0.004], rpy_deg: [0.8, -0.6, 0.5]}  # T_RGB_S
//     mount: down | tilted45         # or pitch_deg: 90 (down) ... 0 (forward)
//     offset_m: [0.08, 0.0, -0.05]   # camera position in B (x fwd, y left, z up)
//   path:
//     type: figure8 | waypoints | lawnmower
//     altitude_m: 2.0, speed_mps: 1.0, camera_rate_hz: 20, pose_rate_hz: 100
//     center: [x, y], size: [sx, sy], laps: 1   # figure8, lawnmower (size = area)
//     spacing_m: 1.5                            # lawnmower line spacing
//     points: [[x, y, z], ...]                  # waypoints
//     yaw: fixed | follow, yaw_deg: 0
//   odometry: {position_noise_m: 0, yaw_noise_deg: 0, drift_m_per_sqrt_s: 0,
//              yaw_drift_deg_per_s: 0}
//   render: {image_noise: 2}         # +-grey levels of per-pixel sensor noise
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

enum class Palette : std::uint8_t {
  kDefault,  // the class's own palette
  kConcrete,
  kGrass,
  kAsphalt,
  kTiles,
  kSand,
  kWater,
};

struct Lighting {
  double azimuth_deg = 30.0;
  double elevation_deg = 60.0;
  double ambient = 0.45;    // fraction of light that does not depend on the normal
  double brightness = 1.0;  // global gain
  std::array<double, 3> tint{1.0, 1.0, 1.0};  // RGB gain
  bool operator==(const Lighting&) const = default;
};

struct WorldSpec {
  std::array<double, 2> origin_m{0.0, 0.0};
  std::array<double, 2> size_m{26.0, 10.0};
  double cell_m = 0.02;
  bool indoor = true;
  double ceiling_m = 4.0;
  bool walls = true;
  double wall_height_m = 4.0;
  SemanticClass floor_class = SemanticClass::kSafeLanding;
  Palette floor_palette = Palette::kConcrete;
  bool operator==(const WorldSpec&) const = default;
};

struct Region {
  SemanticClass cls = SemanticClass::kWater;
  std::array<double, 2> center{0, 0}, size{1, 1};
  double yaw_deg = 0.0;
  Palette palette = Palette::kDefault;
  bool operator==(const Region&) const = default;
};

struct Ramp {
  std::array<double, 2> center{0, 0}, size{3, 2};  // length along local x, width
  double yaw_deg = 0.0;
  double angle_deg = 10.0;
  double plateau_m = 0.0;  // flat top of this length after the rise
  SemanticClass cls = SemanticClass::kSafeLanding;
  bool operator==(const Ramp&) const = default;
};

struct RoughPatch {
  std::array<double, 2> center{0, 0};
  double radius_m = 1.5;
  double amplitude_m = 0.08;
  double scale_m = 0.15;  // horizontal feature size
  bool operator==(const RoughPatch&) const = default;
};

enum class ObstacleType : std::uint8_t { kBox, kCylinder, kCone, kSphere, kVehicle, kWall };

struct Obstacle {
  ObstacleType type = ObstacleType::kBox;
  std::array<double, 2> center{0, 0};
  std::array<double, 3> size{0.5, 0.5, 0.5};  // box/vehicle: sx sy sz
  double yaw_deg = 0.0;
  double radius_m = 0.3;                       // cylinder, cone, sphere
  double height_m = 1.0;                       // cylinder, cone, wall
  double center_z_m = 0.0;                     // sphere
  std::array<double, 2> from{0, 0}, to{1, 0};  // wall
  double thickness_m = 0.2;                    // wall
  SemanticClass cls = SemanticClass::kManMadeObstacles;
  // The obstacle's top is ground, not an object on it: a platform, a step, a kerb. Its
  // vertices are terrain for the ground truth (so with a safe class its flat top can be a
  // landing site, and its edge fails the roughness test as a step in the ground does).
  bool terrain = false;
  bool operator==(const Obstacle&) const = default;
};

// A pothole or a ditch: inside the footprint the terrain drops by depth_m, so its floor
// follows the ground it is cut into and its rim is a vertical step. The class is left as it
// is (a hole in concrete is concrete): the truth rejects it by its geometry.
struct Pit {
  std::array<double, 2> center{0, 0}, size{1, 1};  // extent along local x, y
  double yaw_deg = 0.0;
  double depth_m = 0.1;
  bool round = false;  // an ellipse inscribed in size instead of a rectangle
  bool operator==(const Pit&) const = default;
};

struct ObstacleGenerator {
  int count = -1;  // exact count, or -1 to use density
  double density_per_m2 = 0.1;
  std::array<double, 2> height_range_m{0.05, 0.3};
  std::vector<ObstacleType> types{ObstacleType::kBox};
  bool has_area = false;
  std::array<double, 2> area_center{0, 0}, area_size{0, 0};
  double min_gap_m = 0.3;
  bool operator==(const ObstacleGenerator&) const = default;
};

// A person who walks (Simulator::set_time): a cylinder of class people_animals, an obstacle
// for the truth, coloured like a static person. It stands at `start` until start_s seconds
// after the first frame, then walks the polyline start, path[0], ..., path.back() and back
// again at speed_mps, over and over; with no path it stands at start.
struct Walker {
  double radius_m = 0.25;
  double height_m = 1.75;
  std::array<double, 2> start{0, 0};
  std::vector<std::array<double, 2>> path;
  double speed_mps = 1.2;
  double start_s = 0.0;
  bool operator==(const Walker&) const = default;
};

// A person who walks onto the landing site during the descent: one more walker, parked off
// the map until the flight (sim_flight) sees the vehicle descend over a site below
// trigger_height_m and calls Simulator::send_walker; it then appears start_offset_m from the
// site and walks straight onto it at speed_mps, and stays there.
struct Intruder {
  double radius_m = 0.25;
  double height_m = 1.75;
  double speed_mps = 1.2;
  double start_offset_m = 3.0;
  double trigger_height_m = 2.5;
  bool operator==(const Intruder&) const = default;
};

struct CameraRigSpec {
  int width = 640, height = 480;
  double fx = 430.0, fy = 430.0, cx = 319.5, cy = 239.5;
  double baseline_m = 0.05;
  int rgb_width = 640, rgb_height = 480;
  double rgb_fx = 470.0, rgb_fy = 470.0, rgb_cx = 322.0, rgb_cy = 236.5;
  std::array<double, 3> rgb_translation_m{0.025, 0.003, 0.004};  // of T_RGB_S
  std::array<double, 3> rgb_rpy_deg{0.8, -0.6, 0.5};             // of T_RGB_S
  double pitch_deg = 90.0;  // 90 looks straight down, 45 is the tilted mount
  std::array<double, 3> offset_m{0.08, 0.0, -0.05};  // camera position in B
  bool operator==(const CameraRigSpec&) const = default;
};

enum class PathType : std::uint8_t { kFigure8, kWaypoints, kLawnmower };

struct PathSpec {
  PathType type = PathType::kFigure8;
  double altitude_m = 2.0;
  double speed_mps = 1.0;
  double camera_rate_hz = 20.0;
  double pose_rate_hz = 100.0;
  std::array<double, 2> center{13.0, 5.0}, size{20.0, 7.0};
  int laps = 1;
  double spacing_m = 1.5;
  std::vector<std::array<double, 3>> points;
  bool yaw_follow = false;
  double yaw_deg = 0.0;
  bool operator==(const PathSpec&) const = default;
};

struct OdometryNoise {
  double position_noise_m = 0.0;     // white noise per pose, std dev
  double yaw_noise_deg = 0.0;        // white noise per pose, std dev
  double drift_m_per_sqrt_s = 0.0;   // random walk of the position
  double yaw_drift_deg_per_s = 0.0;  // random walk of the yaw, per sqrt(s)
  bool operator==(const OdometryNoise&) const = default;
};

struct Scenario {
  std::string name = "unnamed";
  std::uint64_t seed = 1;
  WorldSpec world;
  Lighting lighting;
  std::vector<Region> regions;
  std::vector<Ramp> ramps;
  std::vector<RoughPatch> rough;
  std::vector<Pit> pits;
  std::vector<Obstacle> obstacles;
  std::vector<ObstacleGenerator> generators;
  std::vector<Walker> walkers;
  std::optional<Intruder> intruder;
  CameraRigSpec rig;
  PathSpec path;
  OdometryNoise odometry;
  double image_noise = 2.0;        // +- grey levels, uniform, hashed per pixel and frame
  std::uint32_t palette_seed = 0;  // varies the class colours (random scenarios)
  // Field by field, as every struct above (the determinism tests compare whole scenarios).
  bool operator==(const Scenario&) const = default;
};

// Parses a scenario file. Errors name "file:line: key: what" (yaml-cpp marks).
Status load_scenario(const std::string& yaml_path, Scenario* out);
// Same, from YAML text; `source_name` stands in for the file name in errors.
Status parse_scenario(const std::string& yaml_text, const std::string& source_name, Scenario* out);

// A varied world drawn from a seed: indoor halls and outdoor fields, mixed floors, water,
// ramps, rough ground, people, trees, bushes, vehicles, walls, random lighting, palette and
// mount; a lawnmower or figure-8 path. Used to render training sets for segmentation.
// Its flight is fitted to the world (keep_flight_clear).
Scenario random_scenario(std::uint64_t seed);

// Hazard worlds: for judging a landing map on worlds no parameter was tuned on. Each seed
// draws an indoor hall or an outdoor field, a rig (down or 45° mount, 0.05-0.12 m baseline,
// 1.5-5 m altitude), lighting, image noise and a lawnmower or figure-8 path, and places 3 to 6
// of the hazard families below (parameter ranges in docs/simulator.md, "Hazard worlds"), most
// of them near the path so that the camera sees them. The flight is fitted to the world
// (keep_flight_clear).
enum class HazardFamily : std::uint8_t {
  kStep,         // raised flat platforms and kerbs, 5-25 cm, landable on top
  kLowWall,      // 10-40 cm high, long and thin
  kPole,         // 2-5 cm radius, 0.5-2 m high
  kPit,          // potholes and ditches
  kRamp,         // 10-20° slopes
  kSmallObject,  // boxes and stones 5-15 cm high
  kWater,        // flat but unsafe ground
  kGap,          // clusters of boxes with gaps barely wider than the 0.5 m landing patch
  kPerson,       // cylinders 0.22-0.28 m radius, 1.6-1.9 m high
  kVehicle,
};
inline constexpr int kNumHazardFamilies = 10;
const char* hazard_family_name(HazardFamily f);
// What hazard_scenario(seed) placed: per family, the number of scenario elements (obstacles,
// ramps, regions, pits) of that family left after the flight was fitted to the world.
struct HazardFamilies {
  std::array<int, kNumHazardFamilies> count{};
  int walkers = 0;       // people who walk (HazardOptions::walkers): not a family of the draw
  int distinct() const;  // families with at least one element
  bool has(HazardFamily f) const { return count[static_cast<int>(f)] > 0; }
};
// Extras on top of a seed's world, each drawn from its own stream so that the world, the rig,
// the light and the hazards are those of the plain seed: walkers adds 1 to 3 people who walk
// straight across the flight area (0.8-1.5 m/s, starting 0-5 s in, on ground clear of
// obstacles), and raises the flight, as keep_flight_clear does for static people, until it
// keeps Simulator::kMinClearanceM over them anywhere on their paths (a walker whose path the
// cap does not allow that over is left out); intruder adds an Intruder with its defaults.
struct HazardOptions {
  bool walkers = false;
  bool intruder = false;
};
// `families`, when given, receives hazard_families(seed) from the same draw.
Scenario hazard_scenario(std::uint64_t seed, HazardFamilies* families = nullptr,
                         const HazardOptions& options = {});
HazardFamilies hazard_families(std::uint64_t seed, const HazardOptions& options = {});

// Fits a generated flight to its world, so that it keeps Simulator::kMinClearanceM above
// everything within Simulator::kClearanceRadiusM of every pose (Simulator::path_clearance):
// builds the world's height map, raises the path (altitude_m, or every waypoint) just enough
// over the highest vertex near it, and never above the cap: indoors the ceiling less
// kCeilingMarginM, outdoors kMaxOutdoorAltitudeM (a path already higher is lowered to it).
// When that is not enough, it makes the generated obstacles explicit
// (freeze_generated_obstacles), removes the obstacles and ramps that stand too high under the
// path, and tries again. A flight that already clears its world is left exactly as it is.
// Deterministic. kFailedPrecondition if the path still cannot clear the world (e.g. a
// perimeter wall under it); the scenario then holds the last attempt.
inline constexpr double kCeilingMarginM = 0.5;
inline constexpr double kMaxOutdoorAltitudeM = 8.0;
struct FlightFit {
  double altitude_before_m = 0.0, altitude_after_m = 0.0;  // the path's highest point
  double max_altitude_m = 0.0;                             // the cap
  bool froze_generators = false;                           // generated obstacles were made explicit
  // Indices into the scenario's obstacles (as they were after freezing) and ramps.
  std::vector<std::size_t> removed_obstacles, removed_ramps;
};
Status keep_flight_clear(Scenario* scenario, FlightFit* fit = nullptr);

// Replaces the scenario's generators by the obstacles they place (World::build's own draw),
// appended to its explicit obstacles in the order the world rasterizes them: the same world,
// byte for byte, in which single generated obstacles can be edited or removed.
Status freeze_generated_obstacles(Scenario* scenario);

// A command-line scenario argument: "random:SEED" (random_scenario), "hazard:SEED"
// (hazard_scenario; "hazard:SEED+walk" with HazardOptions::walkers, "hazard:SEED+intruder"
// with HazardOptions::intruder, both in either order) or a scenario file (load_scenario).
// kInvalidArgument names a malformed seed.
Status scenario_from_argument(const std::string& arg, Scenario* out);
// True for "random:..." and "hazard:..." (a malformed one is a usage error, not a bad file).
bool is_seed_argument(const std::string& arg);

// Lower-case names used in YAML and in dataset metadata.
bool parse_class_name(const std::string& name, SemanticClass* out);

}  // namespace alight::drivers
