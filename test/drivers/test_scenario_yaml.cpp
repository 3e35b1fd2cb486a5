// Scenario YAML: the shipped scenarios load and build; errors name file, line and key.
#include <gtest/gtest.h>

#include <filesystem>

#include "alight/drivers/simulator.hpp"

namespace alight::drivers {
namespace {

TEST(ScenarioYaml, ShippedScenariosLoad) {
  const std::filesystem::path dir = std::filesystem::path(ALIGHT_SOURCE_DIR) / "graphs/scenarios";
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".yaml") continue;
    Scenario s;
    const Status st = load_scenario(e.path().string(), &s);
    EXPECT_TRUE(st.is_ok()) << st.message();
    ++n;
  }
  EXPECT_GE(n, 6);
}

// A shipped flight must be one a pilot would plan: at least 0.5 m above everything within
// 0.5 m of the drone (the paper's hall flights pass 0.5 m over their tallest boxes).
// outdoor_field once flew at 4 m through the crowns of trees up to 6 m tall: its camera saw
// them nearer than the 64-pixel stereo search reaches, and their points landed on the grass
// around them. random.yaml is included: generated flights are fitted to their worlds
// (keep_flight_clear; test_hazard_scenario.cpp checks 40 seeds of each generator).
TEST(ScenarioYaml, ShippedFlightsClearTheWorld) {
  const std::filesystem::path dir = std::filesystem::path(ALIGHT_SOURCE_DIR) / "graphs/scenarios";
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".yaml") continue;
    Scenario s;
    ASSERT_TRUE(load_scenario(e.path().string(), &s).is_ok()) << e.path();
    std::unique_ptr<Simulator> sim;
    ASSERT_TRUE(Simulator::create(s, &sim).is_ok()) << e.path();
    const Simulator::Clearance c = sim->path_clearance(Simulator::kClearanceRadiusM);
    EXPECT_GE(c.min_m, Simulator::kMinClearanceM)
        << e.path().filename() << ": the path passes " << c.min_m << " m over the world at ("
        << c.at_W.x() << ", " << c.at_W.y() << ", " << c.at_W.z() << ")";
    ++n;
  }
  EXPECT_GE(n, 6);
}

TEST(SimClearance, MeasuresTheClosestApproachToAnObstacle) {
  Scenario s;
  ASSERT_TRUE(parse_scenario(R"(
name: clearance
world: {size_m: [10, 6], indoor: false, walls: false, floor_palette: grass}
obstacles: [{type: box, center: [5, 3], size: [1, 1, 1.5]}]
path: {type: waypoints, points: [[1, 3, 2], [9, 3, 2]], speed_mps: 2}
)",
                             "inline.yaml", &s)
                  .is_ok());
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  const Simulator::Clearance c = sim->path_clearance(0.5);
  EXPECT_NEAR(c.min_m, 0.5, 0.05);  // 2 m flight over a 1.5 m box
  EXPECT_NEAR(c.at_W.y(), 3.0, 1e-6);
  EXPECT_GE(c.at_W.x(), 3.95);  // the first pose within 0.5 m of the box's west face
  EXPECT_LT(c.at_W.x(), 6.0);
}

TEST(ScenarioYaml, ParsesTheSchema) {
  Scenario s;
  const Status st = parse_scenario(R"(
name: t
seed: 9
world: {size_m: [8, 5], indoor: false, walls: false, floor_palette: grass}
regions: [{class: water, center: [2, 2], size: [1, 1]}]
obstacles:
  - {type: person, center: [3, 3], radius_m: 0.25, height_m: 1.8}
  - {type: vehicle, center: [6, 2]}
generate: [{count: 5, heights: medium, types: [box, bush]}]
rig: {width: 320, height: 240, mount: tilted45, stereo: {fx: 200, fy: 200, cx: 160, cy: 120, baseline_m: 0.1}}
path: {type: waypoints, points: [[1, 1, 2], [7, 4, 2]], speed_mps: 2}
odometry: {position_noise_m: 0.01}
)",
                                   "inline.yaml", &s);
  ASSERT_TRUE(st.is_ok()) << st.message();
  EXPECT_EQ(s.seed, 9u);
  EXPECT_FALSE(s.world.indoor);
  ASSERT_EQ(s.obstacles.size(), 2u);
  EXPECT_EQ(s.obstacles[0].cls, SemanticClass::kPeopleAnimals);
  EXPECT_EQ(s.obstacles[1].type, ObstacleType::kVehicle);
  EXPECT_EQ(s.generators[0].height_range_m[1], 1.0);
  EXPECT_EQ(s.rig.pitch_deg, 45.0);
  EXPECT_EQ(s.rig.rgb_width, 320);
  EXPECT_EQ(s.path.points.size(), 2u);
  std::unique_ptr<Simulator> sim;
  EXPECT_TRUE(Simulator::create(s, &sim).is_ok());
}

void expect_error(const std::string& yaml, const std::string& where, const std::string& key) {
  Scenario s;
  const Status st = parse_scenario(yaml, "bad.yaml", &s);
  ASSERT_FALSE(st.is_ok()) << yaml;
  const std::string m = st.message();
  EXPECT_NE(m.find(where), std::string::npos) << m;
  EXPECT_NE(m.find(key), std::string::npos) << m;
}

TEST(ScenarioYaml, ErrorsNameFileLineAndKey) {
  expect_error("name: x\nworld:\n  size_m: [1, 2, 3]\n", "bad.yaml:3", "world.size_m");
  expect_error("name: x\nworld:\n  cel_m: 0.02\n", "bad.yaml:3", "world.cel_m: unknown key");
  expect_error("obstacles:\n  - {type: box}\n  - {type: dragon}\n", "bad.yaml:3",
               "obstacles[1].type");
  expect_error("regions:\n  - {class: lava}\n", "bad.yaml:2", "regions[0].class");
  expect_error("path:\n  speed_mps: fast\n", "bad.yaml:2", "path.speed_mps");
  expect_error("world: [1\n", "bad.yaml:", "yaml");
  Scenario s;
  EXPECT_EQ(load_scenario("/nonexistent/x.yaml", &s).code(), StatusCode::kNotFound);
}

TEST(ScenarioYaml, RandomKeyUsesTheGenerator) {
  Scenario s;
  ASSERT_TRUE(parse_scenario("random: {seed: 5}\npath: {altitude_m: 3.5}\n", "r.yaml", &s).is_ok());
  const Scenario r = random_scenario(5);
  EXPECT_EQ(s.world.size_m, r.world.size_m);
  EXPECT_EQ(s.path.altitude_m, 3.5);
}

TEST(ScenarioArgument, ReadsRandomSeedsAndFiles) {
  Scenario s;
  ASSERT_TRUE(scenario_from_argument("random:42", &s).is_ok());
  EXPECT_EQ(s.name, random_scenario(42).name);
  EXPECT_EQ(s.seed, 42u);
  for (const char* bad : {"random:", "random:x", "random:4x"}) {
    const Status st = scenario_from_argument(bad, &s);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(std::string(st.message()).find(bad), std::string::npos) << st.message();
  }
  ASSERT_TRUE(scenario_from_argument(
                  std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/outdoor_field.yaml", &s)
                  .is_ok());
  EXPECT_EQ(s.name, "outdoor_field");
  EXPECT_EQ(scenario_from_argument("/nonexistent.yaml", &s).code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace alight::drivers
