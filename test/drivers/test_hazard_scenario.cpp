// Generated worlds: hazard_scenario's families, its determinism and its argument, pits and
// terrain obstacles in the world model, and keep_flight_clear, which keeps every generated
// flight (hazard and random) clear of what it flies over.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/simulator.hpp"

namespace alight::drivers {
namespace {

Simulator::Clearance clearance(const Scenario& s) {
  std::unique_ptr<Simulator> sim;
  EXPECT_TRUE(Simulator::create(s, &sim).is_ok()) << s.name;
  if (!sim) return {};
  return sim->path_clearance(Simulator::kClearanceRadiusM);
}

void expect_clear(const Scenario& s) {
  const Simulator::Clearance c = clearance(s);
  EXPECT_GE(c.min_m, Simulator::kMinClearanceM)
      << s.name << ": the path passes " << c.min_m << " m over the world at (" << c.at_W.x() << ", "
      << c.at_W.y() << ", " << c.at_W.z() << ")";
  if (s.world.indoor) {
    EXPECT_LE(s.path.altitude_m, s.world.ceiling_m - kCeilingMarginM + 1e-9) << s.name;
  }
}

// Seeds 1..40 of each generator, in chunks of 10 (ctest runs each chunk as its own test, so
// they run in parallel under ctest -j): a Simulator per seed, about 0.3 s each.
class GeneratedFlights : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(GeneratedFlights, HazardFlightsClearTheWorld) {
  for (std::uint64_t seed = GetParam(); seed < GetParam() + 10; ++seed)
    expect_clear(hazard_scenario(seed));
}

// random_scenario drew its altitude without looking at the world: 27 of seeds 1..40 flew
// under 0.5 m over (most of them through) a tree, a box or a person, and `alight sim
// random:SEED` warned.
TEST_P(GeneratedFlights, RandomFlightsClearTheWorld) {
  for (std::uint64_t seed = GetParam(); seed < GetParam() + 10; ++seed)
    expect_clear(random_scenario(seed));
}

INSTANTIATE_TEST_SUITE_P(Seeds, GeneratedFlights, ::testing::Values(1, 11, 21, 31),
                         [](const auto& info) { return "from" + std::to_string(info.param); });

TEST(HazardScenario, EveryWorldHoldsThreeFamiliesAndEveryFamilyOccurs) {
  int seen[kNumHazardFamilies] = {};
  int indoor = 0, tilted = 0;
  for (std::uint64_t seed = 1; seed <= 60; ++seed) {
    HazardFamilies f;
    const Scenario s = hazard_scenario(seed, &f);
    EXPECT_GE(f.distinct(), 3) << "seed " << seed;
    for (int k = 0; k < kNumHazardFamilies; ++k) seen[k] += f.count[k] > 0;
    indoor += s.world.indoor;
    tilted += s.rig.pitch_deg < 89.0;
    EXPECT_GE(s.rig.baseline_m, 0.05);
    EXPECT_LE(s.rig.baseline_m, 0.12);
    EXPECT_GE(s.path.altitude_m, 1.5);
    EXPECT_LE(s.path.altitude_m, 5.0 + 1e-9);
  }
  for (int k = 0; k < kNumHazardFamilies; ++k)
    EXPECT_GT(seen[k], 0) << hazard_family_name(static_cast<HazardFamily>(k))
                          << " never occurs in seeds 1..60";
  EXPECT_GT(indoor, 10);
  EXPECT_LT(indoor, 50);
  EXPECT_GT(tilted, 5);
}

// The families' elements are what the scenario holds: pits, ramps, water and the people
// counted are in it with the parameters the docs promise.
TEST(HazardScenario, ElementsMatchTheirFamilies) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    HazardFamilies f;
    const Scenario s = hazard_scenario(seed, &f);
    EXPECT_EQ(static_cast<int>(s.pits.size()), f.count[static_cast<int>(HazardFamily::kPit)]);
    EXPECT_EQ(static_cast<int>(s.ramps.size()), f.count[static_cast<int>(HazardFamily::kRamp)]);
    int water = 0, people = 0, steps = 0;
    for (const Region& r : s.regions) water += r.cls == SemanticClass::kWater;
    for (const Obstacle& o : s.obstacles) {
      if (o.cls == SemanticClass::kPeopleAnimals) {
        ++people;
        EXPECT_GE(o.height_m, 1.6);
        EXPECT_LE(o.height_m, 1.9);
      }
      if (o.terrain) {
        ++steps;
        EXPECT_EQ(o.cls, SemanticClass::kSafeLanding);
        EXPECT_GE(o.size[2], 0.05);
        EXPECT_LE(o.size[2], 0.25);
        EXPECT_GE(std::min(o.size[0], o.size[1]), 1.2);  // a 0.5 m patch fits on top
      }
    }
    for (const Ramp& r : s.ramps) {
      EXPECT_GE(r.angle_deg, 10.0);
      EXPECT_LE(r.angle_deg, 20.0);
    }
    for (const Pit& p : s.pits) {
      EXPECT_GE(p.depth_m, 0.05);
      EXPECT_LE(p.depth_m, 0.4);
    }
    EXPECT_EQ(water, f.count[static_cast<int>(HazardFamily::kWater)]) << seed;
    EXPECT_EQ(people, f.count[static_cast<int>(HazardFamily::kPerson)]) << seed;
    EXPECT_EQ(steps, f.count[static_cast<int>(HazardFamily::kStep)]) << seed;
  }
}

TEST(HazardScenario, IsDeterministicAndVaried) {
  for (std::uint64_t seed : {1, 7, 33}) {
    HazardFamilies fa;
    const Scenario a = hazard_scenario(seed, &fa), b = hazard_scenario(seed);
    EXPECT_TRUE(a == b) << seed;
    EXPECT_EQ(fa.count, hazard_families(seed).count) << seed;
  }
  EXPECT_FALSE(hazard_scenario(7) == hazard_scenario(8));
  EXPECT_TRUE(random_scenario(5) == random_scenario(5));
  // Not random_scenario under another name.
  EXPECT_NE(hazard_scenario(5).world.size_m, random_scenario(5).world.size_m);
}

TEST(HazardScenario, ArgumentAndYaml) {
  Scenario s;
  ASSERT_TRUE(scenario_from_argument("hazard:3", &s).is_ok());
  EXPECT_TRUE(s == hazard_scenario(3));
  EXPECT_EQ(s.name, "hazard_3");
  for (const char* bad : {"hazard:", "hazard:x", "hazard:4x", "hazard:-1", "hazard: 5", "hazard:+5",
                          "hazard:99999999999999999999999", "random:-1"}) {
    const Status st = scenario_from_argument(bad, &s);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(std::string(st.message()).find(bad[0] == 'h' ? "hazard:SEED" : "random:SEED"),
              std::string::npos)
        << st.message();
  }
  EXPECT_TRUE(is_seed_argument("hazard:1"));
  EXPECT_TRUE(is_seed_argument("random:"));
  EXPECT_FALSE(is_seed_argument("graphs/scenarios/hazard.yaml"));
  ASSERT_TRUE(parse_scenario("hazard: {seed: 4}\n", "h.yaml", &s).is_ok());
  EXPECT_TRUE(s == hazard_scenario(4));
  ASSERT_TRUE(
      parse_scenario("hazard: {seed: 4}\nrender: {image_noise: 0}\n", "h.yaml", &s).is_ok());
  EXPECT_EQ(s.image_noise, 0.0);
  EXPECT_EQ(s.obstacles, hazard_scenario(4).obstacles);
  const Status both = parse_scenario("random: {seed: 1}\nhazard: {seed: 2}\n", "b.yaml", &s);
  EXPECT_FALSE(both.is_ok());
  EXPECT_NE(std::string(both.message()).find("b.yaml:2: hazard"), std::string::npos)
      << both.message();
  EXPECT_FALSE(parse_scenario("hazard: {seed: x}\n", "h.yaml", &s).is_ok());
  EXPECT_FALSE(parse_scenario("hazard: {sed: 1}\n", "h.yaml", &s).is_ok());
}

// sim_source takes the same arguments as `alight sim`.
TEST(HazardScenario, SimSourceAcceptsGeneratedWorlds) {
  SimSourceStage stage;
  SimSourceStage::Config c;
  c.scenario = "hazard:2";
  EXPECT_TRUE(stage.configure(c).is_ok());
  SimSourceStage bad;
  c.scenario = "hazard:2x";
  const Status st = bad.configure(c);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(st.message()).find("hazard:SEED"), std::string::npos) << st.message();
}

// Pits lower the terrain below 0: a flat floor depth_m down, a vertical rim, and cells the
// truth rejects; the renderer and the world's bounds handle negative heights.
TEST(SimPits, LowerTheTerrain) {
  Scenario s;
  ASSERT_TRUE(parse_scenario(R"(
world: {size_m: [10, 6], indoor: false, walls: false}
pits:
  - {center: [3, 3], size: [1.0, 1.0], depth_m: 0.2}
  - {center: [7, 3], size: [4, 0.6], yaw_deg: 90, depth_m: 0.3, round: true}
path: {type: waypoints, points: [[1, 3, 2], [9, 3, 2]]}
)",
                             "pits.yaml", &s)
                  .is_ok());
  ASSERT_EQ(s.pits.size(), 2u);
  EXPECT_TRUE(s.pits[1].round);
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  EXPECT_NEAR(sim->height_at(3.0, 3.0), -0.2, 1e-6);
  EXPECT_NEAR(sim->height_at(3.4, 2.6), -0.2, 1e-6);
  EXPECT_NEAR(sim->height_at(3.7, 3.0), 0.0, 1e-6);
  EXPECT_NEAR(sim->height_at(7.0, 4.9), -0.3, 1e-6);  // rotated 90°: 4 m along y
  EXPECT_NEAR(sim->height_at(7.25, 4.9), 0.0, 1e-6);  // outside the ellipse, inside its box
  EXPECT_EQ(sim->class_at(3.0, 3.0), SemanticClass::kSafeLanding);  // the class stays
  const GroundTruthMap gt = sim->ground_truth();
  EXPECT_TRUE(gt.is_safe_at(3.05, 3.05));   // the pit's floor is flat ground...
  EXPECT_FALSE(gt.is_safe_at(2.55, 3.05));  // ...but its rim is a 0.2 m step
  EXPECT_TRUE(gt.is_safe_at(1.55, 3.05));
  EXPECT_FALSE(sim->judge_patch(2.3, 2.75, 2.8, 3.25).safe);  // a patch across the rim
  // The camera sees the floor of the pit: depth 2.2 m straight down, minus the rig's offset.
  Frame f;
  Transform T = Transform::Identity();
  T.translation() = Eigen::Vector3d(3.0 - 0.08, 3.0, 2.0);
  sim->render_at(T, 0, 1, f);
  EXPECT_NEAR(f.depth.at<float>(f.depth.rows / 2, f.depth.cols / 2), 2.2 - 0.05, 0.02);
}

// A terrain box is a platform: its flat top can be safe ground, its edge is a step; the same
// box as an obstacle is never ground.
TEST(SimTerrainObstacle, PlatformTopIsGround) {
  const char* yaml = R"(
world: {size_m: [10, 6], indoor: false, walls: false}
obstacles: [{type: box, center: [5, 3], size: [2, 2, 0.15], class: safe_landing_site%s}]
path: {type: waypoints, points: [[1, 3, 2], [9, 3, 2]]}
)";
  for (bool terrain : {true, false}) {
    char text[512];
    std::snprintf(text, sizeof text, yaml, terrain ? ", terrain: true" : "");
    Scenario s;
    ASSERT_TRUE(parse_scenario(text, "platform.yaml", &s).is_ok());
    EXPECT_EQ(s.obstacles[0].terrain, terrain);
    std::unique_ptr<Simulator> sim;
    ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
    EXPECT_NEAR(sim->height_at(5.0, 3.0), 0.15, 1e-6);
    const GroundTruthMap gt = sim->ground_truth();
    EXPECT_EQ(gt.is_safe_at(5.05, 3.05), terrain);
    EXPECT_FALSE(gt.is_safe_at(4.05, 3.05));  // the edge: a 15 cm step under the drone
    EXPECT_EQ(sim->judge_patch(4.75, 2.75, 5.25, 3.25).safe, terrain);
  }
}

TEST(KeepFlightClear, RaisesTheFlightOverWhatIsUnderIt) {
  Scenario s;
  ASSERT_TRUE(parse_scenario(R"(
world: {size_m: [12, 8], indoor: false, walls: false}
obstacles: [{type: cylinder, center: [6, 4], radius_m: 0.03, height_m: 1.9}]
path: {type: lawnmower, center: [6, 4], size: [9, 5], spacing_m: 2.5, altitude_m: 1.5}
)",
                             "pole.yaml", &s)
                  .is_ok());
  EXPECT_LT(clearance(s).min_m, 0.0);  // through the pole
  FlightFit fit;
  ASSERT_TRUE(keep_flight_clear(&s, &fit).is_ok());
  EXPECT_DOUBLE_EQ(fit.altitude_before_m, 1.5);
  EXPECT_DOUBLE_EQ(s.path.altitude_m, fit.altitude_after_m);
  // Just over the pole: 1.9 + 0.5 m, rounded up to 5 cm after a 2 cm margin.
  EXPECT_NEAR(s.path.altitude_m, 2.45, 1e-9);
  EXPECT_TRUE(fit.removed_obstacles.empty());
  EXPECT_GE(clearance(s).min_m, Simulator::kMinClearanceM);
  // A flight already clear is left exactly as it was.
  const Scenario before = s;
  ASSERT_TRUE(keep_flight_clear(&s, &fit).is_ok());
  EXPECT_TRUE(s == before);
  // Waypoints go up together.
  s.path.type = PathType::kWaypoints;
  s.path.points = {{{1, 4, 1.0}}, {{11, 4, 1.2}}};
  ASSERT_TRUE(keep_flight_clear(&s, &fit).is_ok());
  EXPECT_NEAR(s.path.points[1][2] - s.path.points[0][2], 0.2, 1e-9);
  EXPECT_GE(clearance(s).min_m, Simulator::kMinClearanceM);
}

// Indoors the ceiling bounds the altitude: what stands too high under the path goes, generated
// obstacles included (made explicit first, so that only those in the way are removed).
TEST(KeepFlightClear, RemovesWhatTheCeilingLeavesNoRoomFor) {
  Scenario s;
  ASSERT_TRUE(parse_scenario(R"(
seed: 3
world: {size_m: [14, 8], indoor: true, ceiling_m: 3.5, wall_height_m: 3.5}
ramps: [{center: [10, 4], size: [4, 2], angle_deg: 35, plateau_m: 1}]
obstacles:
  - {type: box, center: [7, 4], size: [1, 1, 2.8]}
  - {type: box, center: [6, 1.2], size: [0.5, 0.5, 2.8]}
generate: [{count: 12, height_range_m: [2.7, 2.9], types: [box]}]
path: {type: figure8, center: [7, 4], size: [10, 4], altitude_m: 4.2}
)",
                             "tall.yaml", &s)
                  .is_ok());
  FlightFit fit;
  ASSERT_TRUE(keep_flight_clear(&s, &fit).is_ok());
  EXPECT_DOUBLE_EQ(fit.max_altitude_m, 3.0);
  EXPECT_DOUBLE_EQ(fit.altitude_before_m, 4.2);
  EXPECT_DOUBLE_EQ(s.path.altitude_m, 3.0);  // lowered from over the ceiling to its cap
  EXPECT_TRUE(fit.froze_generators);
  EXPECT_TRUE(s.generators.empty());
  // The box at the figure-8's crossing (index 0) goes; the one by the wall, 1.7 m from the
  // path, stays, and so do the generated boxes away from the path.
  auto removed = [&](std::size_t k) {
    return std::find(fit.removed_obstacles.begin(), fit.removed_obstacles.end(), k) !=
           fit.removed_obstacles.end();
  };
  EXPECT_TRUE(removed(0));
  EXPECT_FALSE(removed(1));
  EXPECT_GE(s.obstacles.size(), 2u);
  // The 35° ramp's plateau stands 2.8 m high under the path: it goes too.
  EXPECT_EQ(fit.removed_ramps, std::vector<std::size_t>{0});
  EXPECT_TRUE(s.ramps.empty());
  EXPECT_GE(clearance(s).min_m, Simulator::kMinClearanceM);
}

// A path over a perimeter wall cannot be fitted: kFailedPrecondition, nothing hidden.
TEST(KeepFlightClear, FailsWhereNothingCanBeRemoved) {
  Scenario s;
  ASSERT_TRUE(parse_scenario(R"(
world: {size_m: [10, 6], indoor: true, ceiling_m: 3, wall_height_m: 3}
path: {type: waypoints, points: [[0.1, 3, 1.5], [9.9, 3, 1.5]]}
)",
                             "wall.yaml", &s)
                  .is_ok());
  EXPECT_EQ(keep_flight_clear(&s).code(), StatusCode::kFailedPrecondition);
}

// Making generated obstacles explicit builds the same world, byte for byte.
TEST(KeepFlightClear, FreezingGeneratorsKeepsTheWorld) {
  Scenario s = random_scenario(11);
  s.rig.width = s.rig.rgb_width = 160;
  s.rig.height = s.rig.rgb_height = 120;
  s.rig.fx = s.rig.fy = s.rig.rgb_fx = s.rig.rgb_fy = 107.5;
  s.rig.cx = s.rig.rgb_cx = 79.5;
  s.rig.cy = s.rig.rgb_cy = 59.5;
  ASSERT_FALSE(s.generators.empty());
  Scenario frozen = s;
  ASSERT_TRUE(freeze_generated_obstacles(&frozen).is_ok());
  EXPECT_TRUE(frozen.generators.empty());
  EXPECT_GT(frozen.obstacles.size(), s.obstacles.size());
  std::unique_ptr<Simulator> a, b;
  ASSERT_TRUE(Simulator::create(s, &a).is_ok());
  ASSERT_TRUE(Simulator::create(frozen, &b).is_ok());
  Frame fa, fb;
  for (std::size_t i : {std::size_t{0}, a->num_frames() / 2}) {
    ASSERT_TRUE(a->render(i, fa).is_ok());
    ASSERT_TRUE(b->render(i, fb).is_ok());
    EXPECT_EQ(cv::norm(fa.rgb, fb.rgb, cv::NORM_INF), 0.0) << i;
    EXPECT_EQ(cv::norm(fa.labels, fb.labels, cv::NORM_INF), 0.0) << i;
  }
  EXPECT_EQ(a->ground_truth().safe, b->ground_truth().safe);
}

// Renders a hazard world with pits, steps and poles with both ray casters: negative heights
// and thin poles must not open holes or make the fast caster disagree.
TEST(HazardScenario, RendersWithoutHolesOrSky) {
  int rendered = 0;
  for (std::uint64_t seed = 1; seed <= 60 && rendered < 2; ++seed) {
    HazardFamilies fam;
    Scenario s = hazard_scenario(seed, &fam);
    if (!fam.has(HazardFamily::kPit) || !fam.has(HazardFamily::kPole)) continue;
    s.rig.width = s.rig.rgb_width = 160;
    s.rig.height = s.rig.rgb_height = 120;
    s.rig.fx = s.rig.fy = s.rig.rgb_fx = s.rig.rgb_fy = 107.5;
    s.rig.cx = s.rig.rgb_cx = 79.5;
    s.rig.cy = s.rig.rgb_cy = 59.5;
    std::unique_ptr<Simulator> sim;
    ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
    Frame fast, ref;
    for (std::size_t i = 0; i < sim->num_frames(); i += sim->num_frames() / 4 + 1) {
      sim->set_reference_caster(false);
      ASSERT_TRUE(sim->render(i, fast).is_ok());
      sim->set_reference_caster(true);
      ASSERT_TRUE(sim->render(i, ref).is_ok());
      int differ = 0, sky = 0;
      for (int v = 0; v < fast.depth.rows; ++v)
        for (int u = 0; u < fast.depth.cols; ++u) {
          differ += std::fabs(fast.depth.at<float>(v, u) - ref.depth.at<float>(v, u)) > 0.02f;
          sky += fast.labels.at<std::uint8_t>(v, u) == static_cast<int>(SemanticClass::kSky);
        }
      EXPECT_LE(differ, 2) << s.name << " frame " << i;
      if (s.rig.pitch_deg > 89.0) {
        EXPECT_EQ(sky, 0) << s.name << " frame " << i;
      }
    }
    ++rendered;
  }
  EXPECT_EQ(rendered, 2);
}

}  // namespace
}  // namespace alight::drivers
