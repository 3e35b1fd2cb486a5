// The packet caster (SSE2 set-up and lockstep march, World::cast_packet) against the scalar
// caster (World::cast), ray by ray: the hit flag and every field of the hit must be the same
// bits, for packet sizes that are and are not multiples of four, for rays along the grid axes,
// level and rising rays, and for height bounds above, inside and below the map; with the march
// forced to four SSE2 lanes and with the default (eight AVX2 lanes where the CPU has them).
// Also the grouped tile bound (World::tile_top) against its slice-by-slice reference.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

#include "../../drivers/sim/noise.hpp"
#include "../../drivers/sim/world.hpp"
#include "alight/drivers/simulator.hpp"

namespace alight::drivers {
namespace {

bool same_bits(float a, float b) {
  return std::memcmp(&a, &b, sizeof(float)) == 0;
}

// Casts `packets` random packets from random origins over the map both ways; returns the
// number of rays compared and counts the hits in *hits_out.
std::size_t compare_packets(const Scenario& s, std::uint64_t seed, int packets,
                            std::size_t* hits_out) {
  sim::World w;
  EXPECT_TRUE(w.build(s).is_ok()) << s.name;
  sim::Rng rng(seed);
  constexpr int kN = sim::World::kPacket;
  const float x0 = static_cast<float>(w.x0()), y0 = static_cast<float>(w.y0());
  const float ex = w.cell_m() * static_cast<float>(w.nx() - 1);
  const float ey = w.cell_m() * static_cast<float>(w.ny() - 1);
  std::size_t rays = 0, hits = 0;
  for (int p = 0; p < packets; ++p) {
    const int n = 1 + static_cast<int>(rng.below(kN));
    const float o[3] = {x0 + ex * static_cast<float>(rng.uniform()),
                        y0 + ey * static_cast<float>(rng.uniform()),
                        w.zmax() + 0.05f + 3.f * static_cast<float>(rng.uniform())};
    float dx[kN], dy[kN], dz[kN], top[kN];
    for (int k = 0; k < n; ++k) {
      dx[k] = static_cast<float>(rng.uniform(-1.5, 1.5));
      dy[k] = static_cast<float>(rng.uniform(-1.5, 1.5));
      dz[k] = static_cast<float>(rng.uniform(-1.0, -0.05));
      switch (rng.below(12)) {  // the special cases
        case 0:
          dx[k] = 0.f;
          break;
        case 1:
          dy[k] = 0.f;
          break;
        case 2:
          dz[k] = 0.f;
          break;
        case 3:
          dz[k] = 0.3f;
          break;
        case 4:
          dx[k] = dy[k] = 0.f;
          break;
        default:
          break;
      }
      switch (rng.below(4)) {
        case 0:
          top[k] = w.zmax();
          break;
        case 1:
          top[k] = w.zmin() - 1.f;
          break;  // the tile misses the map
        default:
          top[k] = w.zmin() + (w.zmax() - w.zmin()) * static_cast<float>(rng.uniform());
      }
    }
    sim::Hit packet_hits[kN];
    std::uint8_t is_hit[kN];
    w.cast_packet(o, dx, dy, dz, top, n, packet_hits, is_hit);
    for (int k = 0; k < n; ++k) {
      sim::Hit h;
      const bool hit = w.cast(o[0], o[1], o[2], dx[k], dy[k], dz[k], top[k], &h);
      ++rays;
      EXPECT_EQ(is_hit[k] != 0, hit) << s.name << " packet " << p << " ray " << k;
      if (!hit || !is_hit[k]) continue;
      ++hits;
      const sim::Hit& q = packet_hits[k];
      EXPECT_TRUE(same_bits(q.t, h.t) && same_bits(q.x, h.x) && same_bits(q.y, h.y) &&
                  same_bits(q.z, h.z) && same_bits(q.fx, h.fx) && same_bits(q.fy, h.fy) &&
                  q.i == h.i && q.j == h.j)
          << s.name << " packet " << p << " ray " << k << ": t " << q.t << " vs " << h.t;
    }
  }
  *hits_out = hits;
  return rays;
}

// Restores the default march width when a test ends, however it ends.
struct MarchWidthGuard {
  ~MarchWidthGuard() { sim::World::set_march_width(0); }
};

// Both packet march widths: four SSE2 lanes (forced) and the default (eight AVX2 lanes where the
// CPU has them, else four again).
TEST(SimPacket, PacketCastIsBitIdenticalToScalarCast) {
  Scenario hall;
  ASSERT_TRUE(
      load_scenario(std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/hall_high_density_low.yaml",
                    &hall)
          .is_ok());
  // The outdoor field's hills: long, grazing marches, many of them past kShortCells cells
  // (the eight-lane march refills its lanes most there).
  Scenario outdoor;
  ASSERT_TRUE(load_scenario(std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/outdoor_field.yaml",
                            &outdoor)
                  .is_ok());
  MarchWidthGuard guard;
  for (const int width : {4, 0}) {
    sim::World::set_march_width(width);
    if (width == 4) {
      EXPECT_FALSE(sim::World::use_avx2());
    }
    for (const Scenario& s : {hall, outdoor, random_scenario(1), random_scenario(4)}) {
      std::size_t hits = 0;
      const std::size_t rays = compare_packets(s, 77, 400, &hits);
      EXPECT_GT(rays, 4000u) << s.name << " width " << width;
      EXPECT_GT(hits, rays / 4) << s.name;  // the comparison covers many hits, not just misses
      EXPECT_LT(hits, rays) << s.name;
    }
  }
}

// The grouped tile bound (World::tile_top) against the slice-by-slice one, over random tiles:
// camera-like cones of four corner rays from steep to grazing, from origins above and inside
// the map's height range; the bounds must be the same bits (they seed each ray's march).
TEST(SimPacket, GroupedTileBoundIsBitIdenticalToSliceBySlice) {
  Scenario outdoor;
  ASSERT_TRUE(load_scenario(std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/outdoor_field.yaml",
                            &outdoor)
                  .is_ok());
  for (const Scenario& s : {outdoor, random_scenario(1), random_scenario(4)}) {
    sim::World w;
    ASSERT_TRUE(w.build(s).is_ok()) << s.name;
    sim::Rng rng(91);
    const float x0 = static_cast<float>(w.x0()), y0 = static_cast<float>(w.y0());
    const float ex = w.cell_m() * static_cast<float>(w.nx() - 1);
    const float ey = w.cell_m() * static_cast<float>(w.ny() - 1);
    int inside = 0, misses = 0;
    constexpr int kTiles = 20000;
    for (int n = 0; n < kTiles; ++n) {
      // Origins up to 2 m outside the map and from inside its height range to 5 m above it.
      const float o[3] = {
          x0 - 2.f + (ex + 4.f) * static_cast<float>(rng.uniform()),
          y0 - 2.f + (ey + 4.f) * static_cast<float>(rng.uniform()),
          w.zmin() + (w.zmax() - w.zmin() + 5.f) * static_cast<float>(rng.uniform())};
      const float yaw = static_cast<float>(rng.uniform(-3.2, 3.2));
      const float dz = static_cast<float>(rng.uniform(-1.2, 0.02));       // grazing to steep
      const float spread = static_cast<float>(rng.uniform(0.002, 0.05));  // tile size
      float corners[4][3];
      for (int k = 0; k < 4; ++k) {
        const float a = yaw + ((k & 1) ? spread : -spread);
        corners[k][0] = std::cos(a);
        corners[k][1] = std::sin(a);
        corners[k][2] = dz + ((k & 2) ? spread : -spread);
      }
      const float grouped = w.tile_top(o, corners);
      const float sliced = w.tile_top(o, corners, false);
      ASSERT_TRUE(same_bits(grouped, sliced))
          << s.name << " tile " << n << ": " << grouped << " vs " << sliced;
      if (sliced < w.zmin())
        ++misses;
      else if (sliced < w.zmax())
        ++inside;
    }
    // The comparison covers real bounds inside the height range, not only the trivial answers.
    EXPECT_GT(inside, kTiles / 10) << s.name;
    EXPECT_GT(misses, 0) << s.name;
  }
}

bool same_mat(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int r = 0; r < a.rows; ++r)
    if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
  return true;
}

// Whole frames (every output) rendered with the four-lane march and with the default one.
TEST(SimPacket, FramesAreTheSameWithEitherMarchWidth) {
  MarchWidthGuard guard;
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(random_scenario(1), &sim).is_ok());
  for (const std::size_t frame : {std::size_t{0}, sim->num_frames() / 2}) {
    Frame four, wide;
    sim::World::set_march_width(4);
    ASSERT_TRUE(sim->render(frame, four).is_ok());
    sim::World::set_march_width(0);
    ASSERT_TRUE(sim->render(frame, wide).is_ok());
    EXPECT_TRUE(same_mat(four.left, wide.left)) << frame;
    EXPECT_TRUE(same_mat(four.right, wide.right)) << frame;
    EXPECT_TRUE(same_mat(four.depth, wide.depth)) << frame;
    EXPECT_TRUE(same_mat(four.rgb, wide.rgb)) << frame;
    EXPECT_TRUE(same_mat(four.labels, wide.labels)) << frame;
  }
}

}  // namespace
}  // namespace alight::drivers
