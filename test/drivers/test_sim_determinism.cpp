// Determinism: the same scenario renders the same bytes, run after run and machine after
// machine (integer hashing, own PRNG, no FMA contraction).
#include <gtest/gtest.h>

#include <cstdio>

#include "alight/drivers/simulator.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

// Golden hash of the sequence rendered below. Update it when the renderer, the world builder,
// the trajectory or the scenario defaults change intentionally (the failure message prints
// the new value); never to silence an unexplained change.
constexpr std::uint64_t kGoldenSequenceHash = 0xee861ebf951337f5ULL;

Scenario golden_scenario() {
  Scenario s = testing::flat_scenario(96, 72);
  s.seed = 11;
  s.world.indoor = true;
  s.world.walls = true;
  s.image_noise = 2.0;
  s.odometry.position_noise_m = 0.01;
  ObstacleGenerator g;
  g.count = 12;
  g.height_range_m = {0.05, 1.0};
  g.types = {ObstacleType::kBox, ObstacleType::kCylinder, ObstacleType::kCone,
             ObstacleType::kSphere};
  s.generators.push_back(g);
  Region water;
  water.center = {4.0, 3.0};
  s.regions.push_back(water);
  s.path.type = PathType::kFigure8;
  s.path.center = {5.0, 3.0};
  s.path.size = {7.0, 4.0};
  return s;
}

std::uint64_t render_sequence(const Scenario& s) {
  std::unique_ptr<Simulator> sim;
  EXPECT_TRUE(Simulator::create(s, &sim).is_ok());
  if (!sim) return 0;
  Frame f;
  std::uint64_t h = 1469598103934665603ULL;
  for (std::size_t i = 0; i < sim->num_frames(); i += sim->num_frames() / 4) {
    EXPECT_TRUE(sim->render(i, f).is_ok());
    h = testing::hash_frame(f, h);
  }
  const GroundTruthMap gt = sim->ground_truth();
  return testing::fnv1a(gt.safe.data(), gt.safe.size(), h);
}

TEST(SimDeterminism, SameScenarioSameBytes) {
  const std::uint64_t a = render_sequence(golden_scenario());
  const std::uint64_t b = render_sequence(golden_scenario());
  EXPECT_EQ(a, b);
  Scenario other = golden_scenario();
  other.seed = 12;
  EXPECT_NE(render_sequence(other), a);
}

TEST(SimDeterminism, GoldenHash) {
  const std::uint64_t h = render_sequence(golden_scenario());
  EXPECT_EQ(h, kGoldenSequenceHash) << "new hash: 0x" << std::hex << h
                                    << " (update kGoldenSequenceHash only for an intended "
                                       "renderer change)";
}

// Golden hash of an outdoor sequence seen through a shallow camera (20 degrees below the
// horizon), so that many rays leave the map and see the far ground and the sky: the renderer's
// vectorised far-ground pass must give the bits of the scalar background() it replaced.
constexpr std::uint64_t kGoldenOutdoorHash = 0xbfbe5ff96bf84158ULL;

TEST(SimDeterminism, OutdoorGoldenHash) {
  Scenario s = testing::flat_scenario(96, 72);
  s.seed = 13;
  s.image_noise = 2.0;
  s.rig.pitch_deg = 20.0;
  ObstacleGenerator g;
  g.count = 8;
  g.height_range_m = {0.2, 1.5};
  g.types = {ObstacleType::kBox, ObstacleType::kCylinder};
  s.generators.push_back(g);
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  Frame f;
  std::uint64_t h = 1469598103934665603ULL;
  std::size_t far_ground = 0;
  for (std::size_t i = 0; i < sim->num_frames(); i += sim->num_frames() / 4) {
    ASSERT_TRUE(sim->render(i, f).is_ok());
    h = testing::hash_frame(f, h);
    far_ground += static_cast<std::size_t>(
        cv::countNonZero(f.labels == static_cast<int>(SemanticClass::kBackground)));
  }
  EXPECT_GT(far_ground, 1000u);  // the far-ground pass is exercised
  EXPECT_EQ(h, kGoldenOutdoorHash) << "new hash: 0x" << std::hex << h
                                   << " (update kGoldenOutdoorHash only for an intended "
                                      "renderer change)";
}

TEST(SimDeterminism, RandomScenariosAreReproducibleAndVaried) {
  const Scenario a = random_scenario(7), b = random_scenario(7), c = random_scenario(8);
  EXPECT_EQ(a.world.size_m, b.world.size_m);
  EXPECT_EQ(a.lighting.brightness, b.lighting.brightness);
  EXPECT_EQ(a.generators.size(), b.generators.size());
  EXPECT_NE(a.lighting.brightness, c.lighting.brightness);
  // Over a handful of seeds: both indoor and outdoor worlds, several lighting levels.
  int indoor = 0;
  double lo = 10, hi = 0;
  for (std::uint64_t seed = 1; seed <= 16; ++seed) {
    const Scenario s = random_scenario(seed);
    indoor += s.world.indoor;
    lo = std::min(lo, s.lighting.brightness);
    hi = std::max(hi, s.lighting.brightness);
  }
  EXPECT_GT(indoor, 0);
  EXPECT_LT(indoor, 16);
  EXPECT_GT(hi - lo, 0.3);
}

TEST(SimDeterminism, RandomScenarioRendersSeveralClasses) {
  Scenario s = random_scenario(3);
  s.rig = testing::flat_scenario(64, 48).rig;
  s.rig.pitch_deg = 60.0;
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  Frame f;
  bool seen[256] = {};
  for (std::size_t i = 0; i < sim->num_frames(); i += sim->num_frames() / 10 + 1) {
    ASSERT_TRUE(sim->render(i, f).is_ok());
    for (int v = 0; v < f.labels.rows; ++v)
      for (int u = 0; u < f.labels.cols; ++u) seen[f.labels.at<std::uint8_t>(v, u)] = true;
  }
  int classes = 0;
  for (int k = 0; k < kNumSemanticClasses; ++k) classes += seen[k];
  EXPECT_GE(classes, 3);
  EXPECT_FALSE(seen[static_cast<int>(SemanticClass::kUnknown)]);
}

}  // namespace
}  // namespace alight::drivers
