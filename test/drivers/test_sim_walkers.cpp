// Walkers: people who move through the simulator's world (Simulator::set_time, send_walker,
// World::place_walker). A walker moved somewhere must give exactly the world built with a
// static person there, and leave exactly the world without it when it goes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include "../../drivers/sim/noise.hpp"
#include "../../drivers/sim/world.hpp"
#include "alight/drivers/simulator.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

using testing::flat_scenario;
using testing::same_bytes;

constexpr TimeNs kSec = 1'000'000'000;

// A small outdoor world with relief under the walkers' ways (rough ground, a ramp), a box,
// a rug and colour jitter, so that a walker's base height, class, tint and shading all matter.
Scenario walker_world() {
  Scenario s = flat_scenario(96, 72);
  s.name = "walkers";
  s.seed = 5;
  s.palette_seed = 77;
  s.image_noise = 2.0;
  s.world.floor_palette = Palette::kGrass;
  RoughPatch rough;
  rough.center = {5.0, 3.0};
  rough.radius_m = 1.5;
  rough.amplitude_m = 0.1;
  s.rough.push_back(rough);
  Ramp ramp;
  ramp.center = {8.0, 1.5};
  ramp.size = {2.0, 1.5};
  ramp.angle_deg = 8.0;
  s.ramps.push_back(ramp);
  Region rug;
  rug.cls = SemanticClass::kSafeLanding;
  rug.palette = Palette::kTiles;
  rug.center = {3.0, 4.5};
  rug.size = {2.0, 1.5};
  s.regions.push_back(rug);
  Obstacle box;
  box.type = ObstacleType::kBox;
  box.center = {2.0, 1.5};
  box.size = {0.6, 0.5, 0.4};
  box.yaw_deg = 20.0;
  s.obstacles.push_back(box);
  return s;
}

Obstacle person_at(double x, double y, double radius_m = 0.25, double height_m = 1.75) {
  Obstacle o;
  o.type = ObstacleType::kCylinder;
  o.cls = SemanticClass::kPeopleAnimals;
  o.center = {x, y};
  o.radius_m = radius_m;
  o.height_m = height_m;
  return o;
}

Walker walker_at(double x, double y, double radius_m = 0.25, double height_m = 1.75) {
  Walker w;
  w.start = {x, y};
  w.radius_m = radius_m;
  w.height_m = height_m;
  return w;
}

std::unique_ptr<Simulator> make(const Scenario& s) {
  std::unique_ptr<Simulator> sim;
  const Status st = Simulator::create(s, &sim);
  EXPECT_TRUE(st.is_ok()) << st.message();
  return sim;
}

// A pose above (x, y) at height z, camera down, yawed a little (rays cross cells obliquely).
Transform pose_over(double x, double y, double z) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// The five images of two renders, byte for byte.
void expect_same_render(const Simulator& a, const Simulator& b, const Transform& T,
                        const std::string& what) {
  Frame fa, fb;
  a.render_at(T, 3, 5 * kSec, fa);
  b.render_at(T, 3, 5 * kSec, fb);
  EXPECT_TRUE(same_bytes(fa.left, fb.left)) << what << ": left";
  EXPECT_TRUE(same_bytes(fa.right, fb.right)) << what << ": right";
  EXPECT_TRUE(same_bytes(fa.rgb, fb.rgb)) << what << ": rgb";
  EXPECT_TRUE(same_bytes(fa.depth, fb.depth)) << what << ": depth";
  EXPECT_TRUE(same_bytes(fa.labels, fb.labels)) << what << ": labels";
}

// Every vertex (height bits, class, flags, object) and the acceleration grids as the casters
// read them: max_height_in_box over boxes from one cell (quads and cells) to many blocks,
// block_bound_in_box (blocks), tile_top (quads, blocks, zmin, zmax) and the reference caster
// (super-blocks, zmax) over random rays.
void expect_same_world(const sim::World& a, const sim::World& b, const std::string& what) {
  ASSERT_EQ(a.nx(), b.nx());
  ASSERT_EQ(a.ny(), b.ny());
  int diff = 0;
  for (int j = 0; j < a.ny(); ++j)
    for (int i = 0; i < a.nx(); ++i) {
      const float ha = a.height(i, j), hb = b.height(i, j);
      if (std::memcmp(&ha, &hb, sizeof ha) != 0 || a.cls(i, j) != b.cls(i, j) ||
          a.obstacle(i, j) != b.obstacle(i, j) || a.object_at(i, j) != b.object_at(i, j))
        ++diff;
    }
  EXPECT_EQ(diff, 0) << what << ": vertices differ";
  EXPECT_EQ(a.zmin(), b.zmin()) << what;
  EXPECT_EQ(a.zmax(), b.zmax()) << what;
  sim::Rng rng(17);
  int box_diff = 0, block_diff = 0, tile_diff = 0, ray_diff = 0;
  for (int k = 0; k < 4000; ++k) {
    const float gx = static_cast<float>(rng.uniform(-5.0, a.nx() + 5.0));
    const float gy = static_cast<float>(rng.uniform(-5.0, a.ny() + 5.0));
    const float span = static_cast<float>(std::pow(2.0, rng.uniform(-1.0, 8.0)));
    const float sx = static_cast<float>(rng.uniform(0.0, span)), sy = span - sx;
    box_diff += a.max_height_in_box(gx, gy, gx + sx, gy + sy) !=
                b.max_height_in_box(gx, gy, gx + sx, gy + sy);
    bool ea = false, eb = false;
    block_diff += a.block_bound_in_box(gx, gy, gx + sx, gy + sy, &ea) !=
                  b.block_bound_in_box(gx, gy, gx + sx, gy + sy, &eb);
    // A camera over the map looking down with a random tilt, and its tile's four corners.
    const float o[3] = {static_cast<float>(rng.uniform(0.0, 10.0)),
                        static_cast<float>(rng.uniform(0.0, 6.0)),
                        static_cast<float>(rng.uniform(0.3, 3.0))};
    float corners[4][3];
    const float cx = static_cast<float>(rng.uniform(-0.8, 0.8));
    const float cy = static_cast<float>(rng.uniform(-0.8, 0.8));
    const float w = static_cast<float>(rng.uniform(0.002, 0.05));
    for (int c = 0; c < 4; ++c) {
      corners[c][0] = cx + ((c & 1) ? w : -w);
      corners[c][1] = cy + ((c & 2) ? w : -w);
      corners[c][2] = -1.f;
    }
    tile_diff += a.tile_top(o, corners) != b.tile_top(o, corners);
    sim::Hit ha, hb;
    const bool hit_a = a.cast_reference(o[0], o[1], o[2], cx, cy, -1.f, &ha);
    const bool hit_b = b.cast_reference(o[0], o[1], o[2], cx, cy, -1.f, &hb);
    ray_diff += hit_a != hit_b || (hit_a && (ha.t != hb.t || ha.i != hb.i || ha.j != hb.j));
  }
  EXPECT_EQ(box_diff, 0) << what << ": max_height_in_box";
  EXPECT_EQ(block_diff, 0) << what << ": block_bound_in_box";
  EXPECT_EQ(tile_diff, 0) << what << ": tile_top";
  EXPECT_EQ(ray_diff, 0) << what << ": cast_reference";
}

// ---- YAML ----

TEST(WalkerYaml, ParsesWalkersAndIntruder) {
  Scenario s;
  const Status st = parse_scenario(R"(
walkers:
  - {start: [1, 2], path: [[4, 2], [4, 5]], speed_mps: 0.9, start_s: 3, radius_m: 0.3,
     height_m: 1.6}
  - {start: [7, 1]}
intruder: {radius_m: 0.2, speed_mps: 1.5, trigger_height_m: 2.0}
)",
                                   "w.yaml", &s);
  ASSERT_TRUE(st.is_ok()) << st.message();
  ASSERT_EQ(s.walkers.size(), 2u);
  const Walker& a = s.walkers[0];
  EXPECT_EQ(a.start, (std::array<double, 2>{1, 2}));
  ASSERT_EQ(a.path.size(), 2u);
  EXPECT_EQ(a.path[1], (std::array<double, 2>{4, 5}));
  EXPECT_EQ(a.speed_mps, 0.9);
  EXPECT_EQ(a.start_s, 3.0);
  EXPECT_EQ(a.radius_m, 0.3);
  EXPECT_EQ(a.height_m, 1.6);
  const Walker& b = s.walkers[1];  // defaults
  EXPECT_TRUE(b.path.empty());
  EXPECT_EQ(b.radius_m, 0.25);
  EXPECT_EQ(b.height_m, 1.75);
  EXPECT_EQ(b.speed_mps, 1.2);
  EXPECT_EQ(b.start_s, 0.0);
  ASSERT_TRUE(s.intruder.has_value());
  EXPECT_EQ(s.intruder->radius_m, 0.2);
  EXPECT_EQ(s.intruder->height_m, 1.75);
  EXPECT_EQ(s.intruder->speed_mps, 1.5);
  EXPECT_EQ(s.intruder->start_offset_m, 3.0);
  EXPECT_EQ(s.intruder->trigger_height_m, 2.0);
  // operator== sees every walker field.
  Scenario t = s;
  EXPECT_TRUE(t == s);
  t.walkers[0].path[0][1] = 2.5;
  EXPECT_FALSE(t == s);
  t = s;
  t.intruder->start_offset_m = 2.0;
  EXPECT_FALSE(t == s);
  t.intruder.reset();
  EXPECT_FALSE(t == s);
  // No walkers: the scenario of a file without the keys.
  Scenario plain;
  ASSERT_TRUE(parse_scenario("name: x\n", "p.yaml", &plain).is_ok());
  EXPECT_TRUE(plain.walkers.empty());
  EXPECT_FALSE(plain.intruder.has_value());
}

TEST(WalkerYaml, RejectsBadValuesNamingFileLineAndKey) {
  const std::pair<const char*, const char*> cases[] = {
      {"walkers:\n  - {start: [1, 2], radius_m: 0}\n", "w.yaml:2: walkers[0].radius_m"},
      {"walkers:\n  - {start: [1, 2], height_m: -1}\n", "w.yaml:2: walkers[0].height_m"},
      {"walkers:\n  - {start: [1, 2], speed_mps: 0}\n", "w.yaml:2: walkers[0].speed_mps"},
      {"walkers:\n  - {start: [1, 2], start_s: -2}\n", "w.yaml:2: walkers[0].start_s"},
      {"walkers:\n  - {start: [1, 2]}\n  - {path: [[1, 1]]}\n", "w.yaml:3: walkers[1].start"},
      {"walkers:\n  - {start: [1]}\n", "w.yaml:2: walkers[0].start"},
      {"walkers:\n  - {start: [1, 2],\n     path: [[1, 1], [2, x]]}\n",
       "w.yaml:3: walkers[0].path[1]"},
      {"walkers:\n  - {start: [1, 2], path: [[1, 1, 1]]}\n", "w.yaml:2: walkers[0].path[0]"},
      {"walkers:\n  - {start: [1, 2], pace: 1}\n", "w.yaml:2: walkers[0].pace"},
      {"walkers: {start: [1, 2]}\n", "w.yaml:1: walkers"},
      {"intruder: {speed_mps: -1}\n", "w.yaml:1: intruder.speed_mps"},
      {"name: a\nintruder: {trigger_height_m: 0}\n", "w.yaml:2: intruder.trigger_height_m"},
      {"intruder: {start_offset: 3}\n", "w.yaml:1: intruder.start_offset"},
      {"hazard: {seed: 1, walkers: maybe}\n", "w.yaml:1: hazard.walkers"},
      {"random: {seed: 1, walkers: true}\n", "w.yaml:1: random.walkers"},
  };
  for (const auto& [yaml, where] : cases) {
    Scenario s;
    const Status st = parse_scenario(yaml, "w.yaml", &s);
    EXPECT_FALSE(st.is_ok()) << yaml;
    EXPECT_NE(std::string(st.message()).find(where), std::string::npos)
        << "'" << st.message() << "' does not name " << where;
  }
}

// ---- The world under a walker ----

// A walker moved onto (x, y) gives the bytes of a world built with a static person there (the
// person appended to the obstacles: a walker is numbered, tinted and shaded as the obstacle
// after the last one). On rough ground, so that the height it stands on matters.
TEST(SimWalkers, WalkerMovedThereRendersAsAStaticPerson) {
  const double x = 5.13, y = 3.07;
  Scenario fixed = walker_world();
  fixed.obstacles.push_back(person_at(x, y));
  Scenario moving = walker_world();
  moving.walkers.push_back(walker_at(1.0, 4.0));
  auto a = make(fixed), b = make(moving);
  ASSERT_TRUE(a && b);
  ASSERT_EQ(b->num_walkers(), 1u);
  const TimeNs t0 = b->frame_stamp_ns(0);
  // Walk there through intermediate frames (each an incremental update), then arrive.
  b->send_walker(0, x, y, t0);
  for (int f = 1; f <= 120; ++f) b->set_time(t0 + f * kSec / 20);
  EXPECT_EQ(b->walker_position(0), Eigen::Vector2d(x, y));
  for (const Transform& T :
       {pose_over(x, y, 2.5), pose_over(x - 0.4, y + 0.3, 1.2), pose_over(x + 1.0, y, 3.0)})
    expect_same_render(*a, *b, T, "walker vs static person");
  // The reference caster (super-block maxima, zmax) agrees too.
  a->set_reference_caster(true);
  b->set_reference_caster(true);
  expect_same_render(*a, *b, pose_over(x, y, 2.5), "reference caster");
  for (double dx = -0.4; dx <= 0.4; dx += 0.05) {
    EXPECT_EQ(a->height_at(x + dx, y), b->height_at(x + dx, y)) << dx;
    EXPECT_EQ(a->class_at(x + dx, y), b->class_at(x + dx, y)) << dx;
  }
  EXPECT_EQ(b->class_at(x, y), SemanticClass::kPeopleAnimals);
  EXPECT_NEAR(b->height_at(x, y) - a->height_at(x + 0.5, y), 1.75, 0.12);
}

// The same at the World level, with several walkers crossing block boundaries and each other:
// vertices and every acceleration grid equal a full build with them as static cylinders.
TEST(SimWalkers, LocalUpdateEqualsAFullBuild) {
  const Scenario base = walker_world();
  sim::World w;
  ASSERT_TRUE(w.build(base).is_ok());
  const int a = w.add_walker(0.25, 1.75), b = w.add_walker(0.3, 1.9), c = w.add_walker(0.2, 1.2);
  ASSERT_EQ(a, 0);
  ASSERT_EQ(c, 2);
  // Steps of a few centimetres (one region), jumps (two), onto the box and the ramp, across
  // block (16 cells = 0.32 m) and super-block edges, off the map and back.
  for (int k = 0; k <= 60; ++k) {
    w.place_walker(a, 4.0 + 0.047 * k, 3.0 + 0.013 * k);
    w.place_walker(b, 6.5 - 0.05 * k, 3.2);
    if (k % 10 == 0) w.place_walker(c, 0.3 * k / 10 + 1.0, 0.1 + 0.8 * (k % 20 == 0));
  }
  w.place_walker(c, -30.0, 2.0);  // off the map: covers nothing
  w.place_walker(c, 8.1, 1.6);    // onto the ramp
  w.place_walker(b, 2.1, 1.45);   // onto the box: it stands on the box's top, as a person
                                  // appended after the box would
  const double ax = 4.0 + 0.047 * 60, ay = 3.0 + 0.013 * 60;
  Scenario fixed = base;
  fixed.obstacles.push_back(person_at(ax, ay, 0.25, 1.75));
  fixed.obstacles.push_back(person_at(2.1, 1.45, 0.3, 1.9));
  fixed.obstacles.push_back(person_at(8.1, 1.6, 0.2, 1.2));
  sim::World ref;
  ASSERT_TRUE(ref.build(fixed).is_ok());
  expect_same_world(w, ref, "three walkers, one on the box");
  EXPECT_GT(w.height_bilinear(2.1, 1.45), 1.9f + 0.39f);
  // b steps off the box onto the ground: the box is whole again.
  w.place_walker(b, 6.0, 4.6);
  fixed.obstacles[2] = person_at(6.0, 4.6, 0.3, 1.9);
  sim::World ref2;
  ASSERT_TRUE(ref2.build(fixed).is_ok());
  expect_same_world(w, ref2, "three walkers");
}

// A walker that leaves restores the world: vertices, grids and renders are those of the world
// without it; the highest point of the map leaving lowers zmax again.
TEST(SimWalkers, LeavingRestoresTheWorldExactly) {
  const Scenario plain = walker_world();
  sim::World empty, w;
  ASSERT_TRUE(empty.build(plain).is_ok());
  ASSERT_TRUE(w.build(plain).is_ok());
  const int k = w.add_walker(0.25, 1.75);
  w.place_walker(k, 5.0, 3.0);
  EXPECT_GT(w.zmax(), 1.7f);  // the person is the map's highest point (the box is 0.4 m)
  for (int f = 0; f < 40; ++f) w.place_walker(k, 5.0 + 0.06 * f, 3.0 - 0.02 * f);
  w.place_walker(k, -20.0, -20.0);
  expect_same_world(w, empty, "walker gone");

  // Renders: a walker that walked from (5, 3) to (9.5, 5.5) leaves the world with a static
  // person at (9.5, 5.5) (the rays' march starts depend on the map's highest point, so the
  // bytes of a render depend on every person on the map, seen or not); one that walked off
  // the map leaves the world without it.
  Scenario with = plain;
  with.walkers.push_back(walker_at(1.0, 1.0));
  Scenario moved = plain;
  moved.obstacles.push_back(person_at(9.5, 5.5));
  auto a = make(plain), b = make(with), c = make(moved);
  ASSERT_TRUE(a && b && c);
  const TimeNs t0 = b->frame_stamp_ns(0);
  b->send_walker(0, 5.0, 3.0, t0);
  b->set_time(t0 + 10 * kSec);  // there
  Frame there;
  b->render_at(pose_over(5.0, 3.0, 2.5), 3, 5 * kSec, there);
  b->send_walker(0, 9.5, 5.5, t0 + 10 * kSec);
  for (int f = 1; f <= 200; ++f) b->set_time(t0 + 10 * kSec + f * kSec / 20);
  EXPECT_EQ(b->walker_position(0), Eigen::Vector2d(9.5, 5.5));
  for (double y = 2.5; y <= 3.5; y += 0.02)
    for (double x = 4.5; x <= 5.5; x += 0.02) {
      ASSERT_EQ(a->height_at(x, y), b->height_at(x, y)) << x << ", " << y;
      ASSERT_EQ(a->class_at(x, y), b->class_at(x, y)) << x << ", " << y;
    }
  expect_same_render(*c, *b, pose_over(5.0, 3.0, 2.5), "after the walker left");
  expect_same_render(*c, *b, pose_over(1.0, 1.0, 2.0), "where it started");
  Frame empty_frame;
  a->render_at(pose_over(5.0, 3.0, 2.5), 3, 5 * kSec, empty_frame);
  EXPECT_FALSE(same_bytes(there.labels, empty_frame.labels));  // it was there, and seen
  b->send_walker(0, 12.0, 5.5, t0 + 30 * kSec);                // off the map's edge at x = 10
  b->set_time(t0 + 40 * kSec);
  expect_same_render(*a, *b, pose_over(5.0, 3.0, 2.5), "after the walker left the map");
  expect_same_render(*a, *b, pose_over(9.0, 5.0, 2.0), "at the edge it left by");
}

// ---- Scripts ----

TEST(SimWalkers, SetTimeWalksThePathBackAndForth) {
  Scenario s = walker_world();
  Walker w = walker_at(1.0, 1.0);
  w.path = {{{4.0, 1.0}}, {{4.0, 3.0}}};  // 3 m then 2 m: 5 m each way
  w.speed_mps = 1.0;
  w.start_s = 2.0;
  s.walkers.push_back(w);
  s.walkers.push_back(walker_at(7.0, 4.0));  // no path: stands
  auto sim = make(s);
  ASSERT_TRUE(sim);
  const TimeNs t0 = sim->frame_stamp_ns(0);
  auto at = [&](double t_s) {
    sim->set_time(t0 + static_cast<TimeNs>(std::llround(t_s * 1e9)));
    return sim->walker_position(0);
  };
  const std::pair<double, Eigen::Vector2d> expected[] = {
      {0.0, {1.0, 1.0}},  {2.0, {1.0, 1.0}},  {3.0, {2.0, 1.0}},  {5.0, {4.0, 1.0}},
      {6.0, {4.0, 2.0}},  {7.0, {4.0, 3.0}},  {8.0, {4.0, 2.0}},  {9.0, {4.0, 1.0}},
      {10.0, {3.0, 1.0}}, {12.0, {1.0, 1.0}}, {13.5, {2.5, 1.0}}, {16.5, {4.0, 2.5}},
      {-1.0, {1.0, 1.0}}};  // before the first frame: at the start
  for (const auto& [t, p] : expected) {
    const Eigen::Vector2d q = at(t);
    EXPECT_NEAR((q - p).norm(), 0.0, 1e-9)
        << "t = " << t << " s: (" << q.x() << ", " << q.y() << ")";
    EXPECT_EQ(sim->walker_position(1), Eigen::Vector2d(7.0, 4.0));
  }
  // A pure function of time: the same stamp after any history gives the same world.
  at(6.0);
  Frame f1, f2;
  sim->render_at(pose_over(4.0, 2.0, 2.5), 1, 0, f1);
  at(11.3);
  at(6.0);
  sim->render_at(pose_over(4.0, 2.0, 2.5), 1, 0, f2);
  EXPECT_TRUE(same_bytes(f1.rgb, f2.rgb));
  EXPECT_EQ(sim->class_at(4.0, 2.0), SemanticClass::kPeopleAnimals);
  EXPECT_GT(sim->height_at(4.0, 2.0), 1.7);
}

TEST(SimWalkers, SendWalkerArrivesOnTimeAndStays) {
  Scenario s = walker_world();
  Walker w = walker_at(2.0, 3.0);
  w.speed_mps = 1.25;
  s.walkers.push_back(w);
  auto sim = make(s);
  ASSERT_TRUE(sim);
  const TimeNs t0 = sim->frame_stamp_ns(0), go = t0 + 2 * kSec;
  sim->send_walker(0, 7.0, 3.0, go);  // 5 m at 1.25 m/s: 4 s
  sim->set_time(go - kSec / 10);
  EXPECT_EQ(sim->walker_position(0), Eigen::Vector2d(2.0, 3.0));  // not yet
  sim->set_time(go + 2 * kSec);
  EXPECT_NEAR((sim->walker_position(0) - Eigen::Vector2d(4.5, 3.0)).norm(), 0.0, 1e-9);
  sim->set_time(go + 4 * kSec - kSec / 100);
  EXPECT_LT(sim->walker_position(0).x(), 7.0);
  EXPECT_GT(sim->walker_position(0).x(), 6.98);
  sim->set_time(go + 4 * kSec);
  EXPECT_EQ(sim->walker_position(0), Eigen::Vector2d(7.0, 3.0));
  sim->set_time(go + 60 * kSec);
  EXPECT_EQ(sim->walker_position(0), Eigen::Vector2d(7.0, 3.0));
  // A second send takes over from its own start, from where the first left it.
  sim->send_walker(0, 7.0, 5.0, go + 10 * kSec);
  sim->set_time(go + 10 * kSec + kSec);
  EXPECT_NEAR((sim->walker_position(0) - Eigen::Vector2d(7.0, 4.25)).norm(), 0.0, 1e-9);
  sim->set_time(go + 3 * kSec);  // before it: the first leg still holds
  EXPECT_NEAR((sim->walker_position(0) - Eigen::Vector2d(5.75, 3.0)).norm(), 0.0, 1e-9);
}

// The intruder: parked off the map (nowhere in the world, no person) until sent; then it
// appears start_offset_m from the site on a way clear of obstacles and walks onto it.
TEST(SimWalkers, IntruderWaitsOffTheMapThenWalksOntoTheSite) {
  Scenario s = walker_world();
  s.walkers.push_back(walker_at(9.0, 5.0));
  Intruder in;
  in.speed_mps = 1.5;
  s.intruder = in;
  // The world a parked intruder leaves: the walker at (9, 5) as a static person.
  Scenario fixed = walker_world();
  fixed.obstacles.push_back(person_at(9.0, 5.0));
  auto sim = make(s), plain = make(fixed);
  ASSERT_TRUE(sim && plain);
  ASSERT_EQ(sim->num_walkers(), 2u);
  ASSERT_EQ(sim->intruder_walker(), std::optional<std::size_t>(1));
  EXPECT_EQ(sim->scenario().intruder->trigger_height_m, 2.5);
  EXPECT_FALSE(make(walker_world())->intruder_walker().has_value());
  const Eigen::Vector2d site(6.0, 2.0);
  EXPECT_GT(sim->nearest_person_m(site.x(), site.y()), 3.0);  // only the walker at (9, 5)
  expect_same_render(*sim, *plain, pose_over(site.x(), site.y(), 2.5), "intruder parked");
  const TimeNs t0 = sim->frame_stamp_ns(0), go = t0 + 7 * kSec;
  sim->send_walker(1, site.x(), site.y(), go);
  sim->set_time(go);
  const Eigen::Vector2d entry = sim->walker_position(1);
  EXPECT_NEAR((entry - site).norm(), 3.0, 1e-9);
  EXPECT_GT(entry.x(), 0.5);  // on the map
  EXPECT_LT(entry.y(), 5.5);
  EXPECT_EQ(sim->class_at(entry.x(), entry.y()), SemanticClass::kPeopleAnimals);
  sim->set_time(go + 2 * kSec - kSec / 10);  // 3 m at 1.5 m/s: 2 s
  EXPECT_GT((sim->walker_position(1) - site).norm(), 0.1);
  sim->set_time(go + 2 * kSec);
  EXPECT_EQ(sim->walker_position(1), site);
  EXPECT_EQ(sim->nearest_person_m(site.x(), site.y()), 0.0);
  EXPECT_EQ(sim->class_at(site.x(), site.y()), SemanticClass::kPeopleAnimals);
}

// The truth follows the walkers: a landing patch is unsafe while a person stands on it, safe
// again once they have gone; the per-cell truth likewise.
TEST(SimWalkers, TruthFollowsTheWalker) {
  Scenario s = walker_world();
  s.world.floor_class = SemanticClass::kSafeLanding;
  s.walkers.push_back(walker_at(8.5, 4.5));
  auto sim = make(s);
  ASSERT_TRUE(sim);
  const double x = 6.5, y = 4.5, r = 0.25;
  auto patch = [&] { return sim->judge_patch(x - r, y - r, x + r, y + r); };
  auto cell_safe = [&] { return sim->ground_truth().is_safe_at(x + 0.05, y + 0.05); };
  ASSERT_TRUE(patch().safe);
  ASSERT_TRUE(cell_safe());
  const TimeNs t0 = sim->frame_stamp_ns(0);
  sim->send_walker(0, x, y, t0);  // 2 m at 1.2 m/s
  sim->set_time(t0 + 5 * kSec);
  const Simulator::PatchVerdict on = patch();
  EXPECT_FALSE(on.safe);
  EXPECT_FALSE(on.classes_ok);
  EXPECT_FALSE(cell_safe());
  EXPECT_FALSE(sim->judge_cell(static_cast<int>(x / 0.1), static_cast<int>(y / 0.1)).safe);
  EXPECT_LT(sim->nearest_person_m(x, y), Simulator::kPersonClearanceM);
  sim->send_walker(0, 6.5, 1.0, t0 + 5 * kSec);  // 3.5 m away
  sim->set_time(t0 + 10 * kSec);
  EXPECT_TRUE(patch().safe);
  EXPECT_TRUE(cell_safe());
  EXPECT_NEAR(sim->nearest_person_m(x, y), 3.5 - 0.25, 1e-9);
}

TEST(SimWalkers, NearestPersonMeasuresToTheEdge) {
  Scenario s = walker_world();
  EXPECT_EQ(make(s)->nearest_person_m(5.0, 3.0), std::numeric_limits<double>::infinity());
  s.obstacles.push_back(person_at(3.0, 3.0, 0.25));
  s.walkers.push_back(walker_at(8.0, 3.0, 0.3));
  auto sim = make(s);
  ASSERT_TRUE(sim);
  EXPECT_NEAR(sim->nearest_person_m(4.0, 3.0), 0.75, 1e-12);  // the static person
  EXPECT_NEAR(sim->nearest_person_m(7.0, 3.0), 0.7, 1e-12);   // the walker
  EXPECT_NEAR(sim->nearest_person_m(8.0, 5.0), 1.7, 1e-12);
  EXPECT_EQ(sim->nearest_person_m(3.1, 3.0), 0.0);  // inside
  EXPECT_EQ(sim->nearest_person_m(8.2, 3.1), 0.0);
  // The box (not a person) does not count.
  EXPECT_NEAR(sim->nearest_person_m(2.0, 1.5), std::hypot(1.0, 1.5) - 0.25, 1e-12);
}

// ---- Hazard worlds ----

TEST(HazardWalkers, PlainSeedsUnchangedAndWalkHasWalkers) {
  int with_walkers = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    HazardFamilies fp, fw;
    const Scenario plain = hazard_scenario(seed, &fp);
    const Scenario walk = hazard_scenario(seed, &fw, HazardOptions{true, false});
    EXPECT_TRUE(plain == hazard_scenario(seed, nullptr, HazardOptions{}));
    EXPECT_TRUE(plain.walkers.empty());
    EXPECT_FALSE(plain.intruder.has_value());
    EXPECT_EQ(fp.walkers, 0);
    EXPECT_EQ(fp.count, fw.count) << seed;
    EXPECT_EQ(fw.walkers, static_cast<int>(walk.walkers.size()));
    EXPECT_LE(walk.walkers.size(), 3u);
    with_walkers += !walk.walkers.empty();
    // The same world, rig and light; only the walkers, the flight's height and the name.
    Scenario same = walk;
    same.walkers.clear();
    same.path = plain.path;
    same.name = plain.name;
    EXPECT_TRUE(same == plain) << seed;
    EXPECT_GE(walk.path.altitude_m, plain.path.altitude_m);
    for (const Walker& w : walk.walkers) {
      EXPECT_EQ(w.path.size(), 1u);
      EXPECT_GE(w.radius_m, 0.22);
      EXPECT_LE(w.height_m, 1.9);
    }
    Scenario arg;
    ASSERT_TRUE(scenario_from_argument("hazard:" + std::to_string(seed) + "+walk", &arg).is_ok());
    EXPECT_TRUE(arg == walk);
  }
  EXPECT_EQ(with_walkers, 8);
}

// The flight keeps its clearance over the walkers wherever they are on their ways: each
// walker's top, at every 5 cm of its first way across, against every pose of the flight
// within kClearanceRadiusM of its edge; and Simulator::path_clearance at a few times.
TEST(HazardWalkers, FlightsClearTheWalkers) {
  int checked = 0;
  // Seeds whose flights the walkers raise (1..40: these six), and two they do not.
  for (const std::uint64_t seed : {7, 8, 16, 20, 25, 35, 1, 2}) {
    const Scenario s = hazard_scenario(seed, nullptr, HazardOptions{true, false});
    auto sim = make(s);
    ASSERT_TRUE(sim);
    const TimeNs t0 = sim->frame_stamp_ns(0);
    double end_s = 0.0;
    for (const Walker& w : s.walkers) {
      const double len = std::hypot(w.path[0][0] - w.start[0], w.path[0][1] - w.start[1]);
      end_s = std::max(end_s, w.start_s + len / w.speed_mps);
    }
    const TimeNs step = static_cast<TimeNs>(0.05 / 1.5 * 1e9);  // <= 5 cm at 1.5 m/s
    for (TimeNs t = t0; t <= t0 + static_cast<TimeNs>(end_s * 1e9) + step; t += step) {
      sim->set_time(t);
      for (std::size_t k = 0; k < sim->num_walkers(); ++k) {
        const Eigen::Vector2d p = sim->walker_position(k);
        const double top = sim->height_at(p.x(), p.y());
        const double reach = s.walkers[k].radius_m + Simulator::kClearanceRadiusM;
        for (const Pose& pose : sim->true_poses()) {
          const Eigen::Vector3d q = pose.T_W_B.translation();
          if ((q.head<2>() - p).norm() > reach) continue;
          ++checked;
          ASSERT_GE(q.z() - top, Simulator::kMinClearanceM)
              << s.name << " walker " << k << " at (" << p.x() << ", " << p.y() << ")";
        }
      }
    }
    if (seed == 8 || seed == 2)
      for (int k = 1; k <= 3; ++k) {
        sim->set_time(t0 + static_cast<TimeNs>(k * end_s / 3 * 1e9));
        const Simulator::Clearance c = sim->path_clearance(Simulator::kClearanceRadiusM);
        EXPECT_GE(c.min_m, Simulator::kMinClearanceM) << s.name;
      }
  }
  EXPECT_GT(checked, 1000);  // the walkers do cross under the flights
}

TEST(HazardWalkers, ArgumentForms) {
  Scenario s;
  ASSERT_TRUE(scenario_from_argument("hazard:3+intruder", &s).is_ok());
  EXPECT_TRUE(s.intruder.has_value());
  EXPECT_TRUE(s.walkers.empty());
  Scenario t = s;
  t.intruder.reset();
  t.name = hazard_scenario(3).name;
  EXPECT_TRUE(t == hazard_scenario(3));
  ASSERT_TRUE(scenario_from_argument("hazard:3+intruder+walk", &s).is_ok());
  EXPECT_TRUE(s.intruder.has_value());
  EXPECT_TRUE(s == hazard_scenario(3, nullptr, HazardOptions{true, true}));
  ASSERT_TRUE(scenario_from_argument("hazard:3", &s).is_ok());
  EXPECT_TRUE(s == hazard_scenario(3));
  for (const char* bad : {"hazard:3+", "hazard:3+walk+walk", "hazard:3+walkers", "hazard:+walk",
                          "hazard:3 +walk", "random:3+walk", "hazard:3+intruder+"}) {
    const Status st = scenario_from_argument(bad, &s);
    EXPECT_FALSE(st.is_ok()) << bad;
    EXPECT_NE(std::string(st.message()).find(bad[0] == 'h' ? "hazard:SEED" : "random:SEED"),
              std::string::npos)
        << st.message();
  }
  Scenario y;
  ASSERT_TRUE(parse_scenario("hazard: {seed: 3, walkers: true}\n", "h.yaml", &y).is_ok());
  EXPECT_TRUE(y == hazard_scenario(3, nullptr, HazardOptions{true, false}));
}

}  // namespace
}  // namespace alight::drivers
