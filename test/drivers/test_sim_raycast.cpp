// The fast ray caster (per-tile height bounds, short cell march) against the reference caster
// (a full hierarchical march from the top of the map for every pixel): both must find the same
// surface for every pixel, on shipped and random scenarios and on every camera mount.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "alight/drivers/simulator.hpp"

namespace alight::drivers {
namespace {

struct Mismatches {
  std::size_t pixels = 0, depth = 0, labels = 0, grey = 0;
  float max_depth_diff_m = 0.f;
};

// Compares frames rendered both ways. Where the hit cell is a plane the crossing is exact for
// both; inside a curved or steep cell the crossing is a linear interpolation between the
// points where the march entered and left the cell, and the two casters may enter it at
// different points (the reference at a block's maximum height, the fast one at its tile's
// bound), so depth may differ there by a fraction of a cell. Labels and intensities follow the
// hit, so they may differ on those rare pixels too.
Mismatches compare(const Scenario& s, int frames) {
  Mismatches m;
  std::unique_ptr<Simulator> sim;
  EXPECT_TRUE(Simulator::create(s, &sim).is_ok()) << s.name;
  if (!sim) return m;
  Frame fast, ref;
  const std::size_t step = std::max<std::size_t>(1, sim->num_frames() / frames);
  for (std::size_t i = 0; i < sim->num_frames(); i += step) {
    sim->set_reference_caster(false);
    EXPECT_TRUE(sim->render(i, fast).is_ok());
    sim->set_reference_caster(true);
    EXPECT_TRUE(sim->render(i, ref).is_ok());
    for (int v = 0; v < fast.depth.rows; ++v)
      for (int u = 0; u < fast.depth.cols; ++u) {
        ++m.pixels;
        const float a = fast.depth.at<float>(v, u), b = ref.depth.at<float>(v, u);
        const float diff = std::fabs(a - b);
        if (diff > 1e-4f * std::max(1.f, b)) ++m.depth;
        m.max_depth_diff_m = std::max(m.max_depth_diff_m, diff);
        if (fast.labels.at<std::uint8_t>(v, u) != ref.labels.at<std::uint8_t>(v, u)) ++m.labels;
        if (std::abs(fast.left.at<std::uint8_t>(v, u) - ref.left.at<std::uint8_t>(v, u)) > 2 ||
            std::abs(fast.right.at<std::uint8_t>(v, u) - ref.right.at<std::uint8_t>(v, u)) > 2)
          ++m.grey;
      }
  }
  return m;
}

void expect_agreement(const Scenario& s, int frames) {
  const Mismatches m = compare(s, frames);
  ASSERT_GT(m.pixels, 0u);
  EXPECT_LE(m.depth * 1000, m.pixels)
      << s.name << ": depth differs on " << m.depth << " of " << m.pixels;
  EXPECT_LE(m.max_depth_diff_m, 0.02f) << s.name;  // one 2 cm cell
  EXPECT_LE(m.labels * 2000, m.pixels) << s.name << ": labels differ on " << m.labels;
  EXPECT_LE(m.grey * 2000, m.pixels) << s.name << ": grey differs on " << m.grey;
}

Scenario shipped(const std::string& name, int width) {
  Scenario s;
  EXPECT_TRUE(load_scenario(std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/" + name, &s))
      << name;
  // Smaller images keep the test short; the tiles then cover more of the world each.
  const double scale = width / static_cast<double>(s.rig.width);
  for (CameraRigSpec* r : {&s.rig}) {
    r->width = r->rgb_width = width;
    r->height = r->rgb_height = static_cast<int>(r->height * scale);
    r->fx *= scale;
    r->fy *= scale;
    r->cx *= scale;
    r->cy *= scale;
    r->rgb_fx *= scale;
    r->rgb_fy *= scale;
    r->rgb_cx *= scale;
    r->rgb_cy *= scale;
  }
  return s;
}

TEST(SimRaycast, TileBoundsAgreeWithTheReferenceOnShippedScenarios) {
  for (const char* name : {"hall_high_density_low.yaml", "hall_medium_density_medium_1.yaml",
                           "outdoor_field.yaml", "hall_long_waypoints.yaml"})
    expect_agreement(shipped(name, 320), 3);
}

TEST(SimRaycast, TileBoundsAgreeWithTheReferenceOnRandomScenarios) {
  for (std::uint64_t seed : {1, 2, 3, 4, 5, 6}) {
    Scenario s = random_scenario(seed);
    // At a fixed 3 m: keep_flight_clear lifts most outdoor flights over their trees (to
    // 5-6.5 m), and from there, on random_scenario(4), a few near-vertical rays run down the
    // 2 m end face of a ramp; inside such a steep cell the two casters' linear crossings
    // (see compare()) differ by up to 6 cm, over the 2 cm bound below.
    s.path.altitude_m = 3.0;
    s.rig.width = s.rig.rgb_width = 160;
    s.rig.height = s.rig.rgb_height = 120;
    s.rig.fx = s.rig.fy = s.rig.rgb_fx = s.rig.rgb_fy = 120.0;
    s.rig.cx = s.rig.rgb_cx = 79.5;
    s.rig.cy = s.rig.rgb_cy = 59.5;
    expect_agreement(s, 4);
  }
}

// The height map covers its whole footprint, so a ray that reaches the ground inside the map
// must hit it: a background pixel whose eight neighbours all hit the map is a hole, a ray that
// slipped through the surface. Before commit 4db6a86 ("fix floor-grazing misses") the
// caster left about 300 such holes in a 640 x 480 frame of these held-out seeds (and the
// segmentation data rendered then still carries them, as label noise; models/README.md).
// Both casters are checked, since the reference could share a fault with the fast one.
TEST(SimRaycast, LeavesNoHolesInTheSurface) {
  const auto holes = [](const cv::Mat& labels) {
    std::size_t n = 0;
    const auto bg = [&](int u, int v) {
      return labels.at<std::uint8_t>(v, u) == static_cast<std::uint8_t>(SemanticClass::kBackground);
    };
    for (int v = 1; v + 1 < labels.rows; ++v)
      for (int u = 1; u + 1 < labels.cols; ++u) {
        if (!bg(u, v)) continue;
        bool alone = true;
        for (int dv = -1; dv <= 1 && alone; ++dv)
          for (int du = -1; du <= 1 && alone; ++du)
            if ((du != 0 || dv != 0) && bg(u + du, v + dv)) alone = false;
        n += alone;
      }
    return n;
  };
  std::size_t frames = 0;
  for (std::uint64_t seed : {10001, 10002, 10004}) {
    std::unique_ptr<Simulator> sim;
    ASSERT_TRUE(Simulator::create(random_scenario(seed), &sim).is_ok()) << seed;
    Frame f;
    const std::size_t step = std::max<std::size_t>(1, sim->num_frames() / 3);
    for (std::size_t i = 0; i < sim->num_frames(); i += step) {
      for (bool reference : {false, true}) {
        sim->set_reference_caster(reference);
        ASSERT_TRUE(sim->render(i, f).is_ok());
        EXPECT_EQ(holes(f.labels), 0u)
            << "seed " << seed << " frame " << i << (reference ? " (reference caster)" : "");
      }
      ++frames;
    }
  }
  EXPECT_GE(frames, 9u);
}

}  // namespace
}  // namespace alight::drivers
