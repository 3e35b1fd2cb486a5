#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "alight/engine/alloc_counter.hpp"
#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/voxel_grid.hpp"
#include "test_cloud_util.hpp"

namespace alight::kernels {
namespace {

using testing::shared_pcl_file;

TEST(VoxelGrid, CentroidsOfKnownVoxelsAreExact) {
  PointCloud in;
  // Voxel [0,1)^3 gets (0.25, 0.5, 0.5) and (0.75, 0.5, 0.5); voxel [2,3)x[0,1)x[0,1) one point.
  in.push_back(0.25f, 0.5f, 0.5f);
  in.push_back(2.5f, 0.25f, 0.75f);
  in.push_back(0.75f, 0.5f, 0.5f);
  in.push_back(NAN, 0.0f, 0.0f);
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {1.0f, 1.0f, 1.0f}}, 16).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out.x[0], 0.5f);
  EXPECT_FLOAT_EQ(out.y[0], 0.5f);
  EXPECT_FLOAT_EQ(out.z[0], 0.5f);
  EXPECT_FLOAT_EQ(out.x[1], 2.5f);
  EXPECT_FLOAT_EQ(out.y[1], 0.25f);
  EXPECT_FLOAT_EQ(out.z[1], 0.75f);
}

TEST(VoxelGrid, MatchesBruteForceGroupingOnRandomCloud) {
  auto in = testing::noisy_sphere({0.3, -0.2, 1.0}, 0.5, 20000, 0.01, 7);
  const Eigen::Vector3f leaf(0.05f, 0.07f, 0.03f);
  std::map<std::tuple<long, long, long>, std::tuple<double, double, double, int>> ref;
  for (std::size_t i = 0; i < in.size(); ++i) {
    auto key = std::make_tuple(long(std::floor(in.x[i] * (1.0f / leaf.x()))),
                               long(std::floor(in.y[i] * (1.0f / leaf.y()))),
                               long(std::floor(in.z[i] * (1.0f / leaf.z()))));
    auto& [sx, sy, sz, c] = ref[key];
    sx += in.x[i], sy += in.y[i], sz += in.z[i], ++c;
  }
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = leaf, .min_points_per_voxel = 3}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  std::size_t expected = 0;
  for (auto& [k, v] : ref) expected += std::get<3>(v) >= 3;
  ASSERT_EQ(out.size(), expected);
  EXPECT_EQ(vg.occupied_voxels(), ref.size());
  // Every output point is the centroid of its voxel.
  for (std::size_t i = 0; i < out.size(); ++i) {
    auto key = std::make_tuple(long(std::floor(out.x[i] * (1.0f / leaf.x()))),
                               long(std::floor(out.y[i] * (1.0f / leaf.y()))),
                               long(std::floor(out.z[i] * (1.0f / leaf.z()))));
    auto it = ref.find(key);
    ASSERT_NE(it, ref.end());
    auto [sx, sy, sz, c] = it->second;
    EXPECT_NEAR(out.x[i], sx / c, 1e-6);
    EXPECT_NEAR(out.y[i], sy / c, 1e-6);
    EXPECT_NEAR(out.z[i], sz / c, 1e-6);
  }
}

TEST(VoxelGrid, ColourIsAveragedAndLabelIsMajority) {
  PointCloud in;
  in.has_color = in.has_label = true;
  in.push_back(0.1f, 0.1f, 0.1f);
  in.push_back(0.2f, 0.1f, 0.1f);
  in.push_back(0.3f, 0.1f, 0.1f);
  in.rgba = {0xff102030u, 0xff302010u, 0xff000000u};
  in.label = {4, 2, 4};
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {1, 1, 1}}, 8).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out.rgba[0], 0xff151515u);
  EXPECT_EQ(out.label[0], 4u);
}

TEST(VoxelGrid, DegenerateInputs) {
  VoxelGrid vg;
  EXPECT_FALSE(vg.configure({.leaf_size_m = {0, 1, 1}}, 8).is_ok());
  EXPECT_FALSE(vg.configure({.leaf_size_m = {NAN, 1, 1}}, 8).is_ok());
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.1f, 0.1f, 0.1f}}, 8).is_ok());
  PointCloud empty, out;
  EXPECT_TRUE(vg.run(empty, out).is_ok());
  EXPECT_EQ(out.size(), 0u);
  PointCloud nans;
  nans.push_back(NAN, NAN, NAN);
  nans.push_back(INFINITY, 0, 0);
  EXPECT_TRUE(vg.run(nans, out).is_ok());
  EXPECT_EQ(out.size(), 0u);
}

TEST(VoxelGrid, LargeExtentsBeyondInt32AreHandled) {
  // PCL returns its input unchanged here: 10 km x 10 km x 10 m at 1 cm is 1e13 voxels.
  PointCloud in;
  in.push_back(0, 0, 0);
  in.push_back(0.001f, 0.002f, 0.003f);
  in.push_back(10000, 10000, 10);
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.01f, 0.01f, 0.01f}}, 8).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  ASSERT_EQ(out.size(), 2u);
  EXPECT_NEAR(out.x[0], 0.0005f, 1e-7);
  // Beyond int64 voxel indices: a clear error, never a silent pass-through.
  in.push_back(1e30f, 0, 0);
  const Status s = vg.run(in, out);
  EXPECT_EQ(s.code(), StatusCode::kOutOfRange) << s.message();
  EXPECT_EQ(out.size(), 0u);
}

TEST(VoxelGrid, UtmCoordinatesStayInTheirVoxel) {
  PointCloud in;
  for (int i = 0; i < 10; ++i) in.push_back(500000.0f + 0.125f * i, 4000000.0f, 100.0f);
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.5f, 0.5f, 0.5f}}, 16).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  EXPECT_EQ(out.size(), 3u);  // 0..0.375 | 0.5..0.875 | 1.0..1.125
}

TEST(VoxelGrid, ParallelEqualsSerial) {
#ifndef ALIGHT_HAVE_TBB
  GTEST_SKIP() << "built without oneTBB: there is no parallel path to compare";
#endif
  auto in = testing::noisy_sphere({0, 0, 2}, 1.0, 200000, 0.02, 3);
  VoxelGrid a, b;
  ASSERT_TRUE(a.configure({.leaf_size_m = {0.02f, 0.02f, 0.02f}}, in.size()).is_ok());
  ASSERT_TRUE(
      b.configure({.leaf_size_m = {0.02f, 0.02f, 0.02f}, .use_parallel = true}, in.size()).is_ok());
  PointCloud oa, ob;
  ASSERT_TRUE(a.run(in, oa).is_ok());
  ASSERT_TRUE(b.run(in, ob).is_ok());
  ASSERT_EQ(oa.size(), ob.size());
  EXPECT_EQ(oa.x, ob.x);
  EXPECT_EQ(oa.y, ob.y);
  EXPECT_EQ(oa.z, ob.z);
}

TEST(VoxelGrid, NoAllocationOnceWarm) {
  auto in = testing::noisy_sphere({0, 0, 2}, 1.0, 5000, 0.02, 3);
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.05f, 0.05f, 0.05f}}, in.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(vg.run(in, out).is_ok());
  const float* data = out.x.data();
  const std::size_t cap = out.capacity();
  const std::uint64_t before = engine::alloc_total();
  ASSERT_TRUE(vg.run(in, out).is_ok());
  const std::uint64_t allocations = engine::alloc_total() - before;
  EXPECT_EQ(out.x.data(), data);  // the buffer was reused, not reallocated
  EXPECT_EQ(out.capacity(), cap);
  if (!engine::alloc_counter_available()) GTEST_SKIP() << "allocation counter not linked";
  EXPECT_EQ(allocations, 0u) << "heap allocations in a warm run";
}

TEST(VoxelGrid, PclGoldenBunnyLeaf002Gives103Points) {
  const std::string path = shared_pcl_file("bun0.pcd");
  ALIGHT_REQUIRE_SHARED_FILE(path);
  PointCloud in, out;
  ASSERT_TRUE(read_pcd(path, in).is_ok());
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.02f, 0.02f, 0.02f}}, in.size()).is_ok());
  ASSERT_TRUE(vg.run(in, out).is_ok());
  EXPECT_EQ(out.size(), 103u);
}

// The hash path (no labels) and the sort path (labels) must give the same points, bit for bit,
// on an organised cloud with NaN holes (rows above holes, holes above points, inf).
TEST(VoxelGrid, HashPathEqualsSortPath) {
  auto sphere = testing::noisy_sphere({0.2, -0.1, 1.5}, 0.4, 64 * 50, 0.01, 11);
  PointCloud in = sphere;
  in.width = 64;
  in.height = 50;
  for (std::size_t i = 0; i < in.size(); i += 7) in.x[i] = NAN;
  for (std::size_t i = 0; i < 64 * 3; ++i) in.y[i] = NAN;  // first rows all invalid
  in.z[100] = INFINITY;
  in.has_color = true;
  in.rgba.resize(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) in.rgba[i] = 0x01020304u * (i % 61);
  PointCloud labelled = in;
  labelled.has_label = true;
  labelled.label.assign(in.size(), 1);
  for (float leaf : {0.01f, 0.05f, 0.3f}) {
    VoxelGrid vg;
    ASSERT_TRUE(vg.configure({.leaf_size_m = {leaf, leaf, leaf}}, in.size()).is_ok());
    PointCloud hashed, sorted;
    ASSERT_TRUE(vg.run(in, hashed).is_ok());
    const std::size_t voxels = vg.occupied_voxels();
    ASSERT_TRUE(vg.run(labelled, sorted).is_ok());
    EXPECT_EQ(vg.occupied_voxels(), voxels);
    ASSERT_GT(hashed.size(), 0u);
    ASSERT_EQ(hashed.size(), sorted.size()) << leaf;
    EXPECT_EQ(hashed.x, sorted.x) << leaf;
    EXPECT_EQ(hashed.y, sorted.y) << leaf;
    EXPECT_EQ(hashed.z, sorted.z) << leaf;
    EXPECT_EQ(hashed.rgba, sorted.rgba) << leaf;
    for (std::size_t i = 0; i < hashed.size(); ++i) ASSERT_TRUE(hashed.is_finite(i)) << i;
  }
}

// The sums are exact, so the order of the points does not matter: a shuffled cloud gives the
// same output bit for bit.
TEST(VoxelGrid, OutputDoesNotDependOnPointOrder) {
  const auto in = testing::noisy_sphere({0.1, 0.2, 1.2}, 0.5, 30000, 0.01, 5);
  PointCloud shuffled = in;
  std::uint64_t state = 12345;
  for (std::size_t i = shuffled.size() - 1; i > 0; --i) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const std::size_t j = (state >> 33) % (i + 1);
    std::swap(shuffled.x[i], shuffled.x[j]);
    std::swap(shuffled.y[i], shuffled.y[j]);
    std::swap(shuffled.z[i], shuffled.z[j]);
  }
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {0.02f, 0.02f, 0.02f}}, in.size()).is_ok());
  PointCloud a, b;
  ASSERT_TRUE(vg.run(in, a).is_ok());
  ASSERT_TRUE(vg.run(shuffled, b).is_ok());
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.z, b.z);
}

// Many more voxels than the hash path's cache holds, each met again long after it was
// evicted: its records are merged into one voxel, equal to the sort path's (labels) and to a
// brute-force grouping.
TEST(VoxelGrid, VoxelsMetAgainAfterEvictionAreMerged) {
  PointCloud in;
  in.has_color = true;
  constexpr int kVoxels = 20000, kRounds = 4;
  for (int round = 0; round < kRounds; ++round)
    for (int v = 0; v < kVoxels; ++v) {
      const float jitter = 0.1f + 0.2f * static_cast<float>(round);
      in.push_back(static_cast<float>(v % 100) + jitter, static_cast<float>(v / 100) + jitter,
                   -3.0f + 0.5f * jitter);
      in.rgba.back() = 0x01010101u * static_cast<std::uint32_t>(10 * round + v % 7);
    }
  PointCloud labelled = in;
  labelled.has_label = true;
  labelled.label.assign(in.size(), 3);
  VoxelGrid vg;
  ASSERT_TRUE(vg.configure({.leaf_size_m = {1.0f, 1.0f, 1.0f}}, in.size()).is_ok());
  PointCloud hashed, sorted;
  ASSERT_TRUE(vg.run(in, hashed).is_ok());
  EXPECT_EQ(vg.occupied_voxels(), static_cast<std::size_t>(kVoxels));
  ASSERT_TRUE(vg.run(labelled, sorted).is_ok());
  ASSERT_EQ(hashed.size(), static_cast<std::size_t>(kVoxels));
  EXPECT_EQ(hashed.x, sorted.x);
  EXPECT_EQ(hashed.y, sorted.y);
  EXPECT_EQ(hashed.z, sorted.z);
  EXPECT_EQ(hashed.rgba, sorted.rgba);
  // Voxel (i, j, -3) holds jitters 0.1, 0.3, 0.5, 0.7 (mean 0.4); PCL order: x fastest.
  for (std::size_t o = 0; o < hashed.size(); o += 997) {
    EXPECT_NEAR(hashed.x[o], static_cast<float>(o % 100) + 0.4f, 1e-5);
    EXPECT_NEAR(hashed.y[o], static_cast<float>(o / 100) + 0.4f, 1e-5);
    EXPECT_NEAR(hashed.z[o], -3.0f + 0.2f, 1e-5);
  }
}

// The key pass skips groups of non-finite points and the point loop visits finite points by
// their bits; rows are not multiples of the vector widths. On clouds with long NaN runs,
// NaN at row ends, whole NaN rows and isolated NaN, the hash path (AVX2 where the CPU has it,
// and forced SSE2) must equal the sort path (labels) bit for bit, and one object reused over
// different clouds must give what a fresh one gives (row blocks keep older rows' data).
TEST(VoxelGrid, NanRunsAndRowEndsGiveTheSortPathsOutputOnBothVectorPaths) {
  constexpr std::uint32_t kWidth = 203, kHeight = 40;
  // A depth-image-like surface (neighbouring pixels share voxels, as in a stereo cloud).
  auto surface = [](std::uint32_t width, std::uint32_t height, float z0, unsigned seed) {
    PointCloud cloud;
    std::uint64_t state = seed;
    for (std::uint32_t r = 0; r < height; ++r)
      for (std::uint32_t c = 0; c < width; ++c) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        const float noise = static_cast<float>(state >> 40) * (1.0f / 16777216.0f) - 0.5f;
        const float x = -0.4f + 0.004f * static_cast<float>(c);
        const float y = -0.1f + 0.004f * static_cast<float>(r);
        cloud.push_back(x, y,
                        z0 + 0.05f * std::sin(6.0f * x) * std::cos(4.0f * y) + 0.003f * noise);
      }
    cloud.width = width;
    cloud.height = height;
    return cloud;
  };
  PointCloud in = surface(kWidth, kHeight, 1.3f, 21);
  for (std::uint32_t r = 0; r < kHeight; ++r)
    for (std::uint32_t c = 0; c < kWidth; ++c) {
      const std::size_t i = std::size_t{r} * kWidth + c;
      const bool long_run = r % 5 == 1 && c >= 9 && c < 9 + 17 * (r % 7 + 1);  // 17 to 119
      const bool row_end = r % 3 == 0 && c + 1 + r % 11 >= kWidth;             // 1 to 11 at the end
      const bool row_start = r % 4 == 2 && c < r % 9;
      const bool whole_row = r == 7 || r == 8 || r == kHeight - 1 || (r == 0 && c >= 40 && c < 90);
      const bool isolated = (i * 2654435761u) % 97 == 0;
      if (long_run || row_end || whole_row) in.x[i] = NAN;
      if (row_start) in.y[i] = INFINITY;
      if (isolated) in.z[i] = NAN;
    }
  in.has_color = true;
  in.rgba.resize(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) in.rgba[i] = 0x01030507u * (i % 53);
  PointCloud labelled = in;
  labelled.has_label = true;
  labelled.label.assign(in.size(), 2);
  // The same surface's first rows without holes: a run on them leaves true keys with its own
  // record numbers in the object's row blocks, which must not leak into the next run (whose
  // row 0 has a hole there).
  const PointCloud other = surface(kWidth, 2, 1.3f, 21);  // its first two rows
  for (float leaf : {0.003f, 0.01f, 0.05f}) {
    PointCloud reference;
    VoxelGrid sorter;
    ASSERT_TRUE(sorter.configure({.leaf_size_m = {leaf, leaf, leaf}}, in.size()).is_ok());
    ASSERT_TRUE(sorter.run(labelled, reference).is_ok());
    ASSERT_GT(reference.size(), 10u) << leaf;
    for (bool avx2 : {true, false}) {
      voxel_detail::allow_avx2(avx2);
      VoxelGrid vg;
      ASSERT_TRUE(vg.configure({.leaf_size_m = {leaf, leaf, leaf}}, in.size()).is_ok());
      PointCloud warmup, hashed;
      ASSERT_TRUE(vg.run(other, warmup).is_ok());  // leaves its rows in the object
      ASSERT_TRUE(vg.run(in, hashed).is_ok());
      EXPECT_EQ(vg.occupied_voxels(), sorter.occupied_voxels()) << leaf << " " << avx2;
      ASSERT_EQ(hashed.size(), reference.size()) << leaf << " " << avx2;
      EXPECT_EQ(hashed.x, reference.x) << leaf << " " << avx2;
      EXPECT_EQ(hashed.y, reference.y) << leaf << " " << avx2;
      EXPECT_EQ(hashed.z, reference.z) << leaf << " " << avx2;
      EXPECT_EQ(hashed.rgba, reference.rgba) << leaf << " " << avx2;
      // Positions only, and min_points_per_voxel > 1 (the compaction after the merge).
      PointCloud plain = in, plain_labelled = labelled;
      plain.has_color = plain_labelled.has_color = false;
      plain.rgba.clear();
      plain_labelled.rgba.clear();
      VoxelGrid vg3, sorter3;
      ASSERT_TRUE(
          vg3.configure({.leaf_size_m = {leaf, leaf, leaf}, .min_points_per_voxel = 3}, in.size())
              .is_ok());
      ASSERT_TRUE(
          sorter3
              .configure({.leaf_size_m = {leaf, leaf, leaf}, .min_points_per_voxel = 3}, in.size())
              .is_ok());
      PointCloud a, b;
      ASSERT_TRUE(vg3.run(plain, a).is_ok());
      ASSERT_TRUE(sorter3.run(plain_labelled, b).is_ok());
      EXPECT_EQ(a.x, b.x) << leaf << " " << avx2;
      EXPECT_EQ(a.y, b.y) << leaf << " " << avx2;
      EXPECT_EQ(a.z, b.z) << leaf << " " << avx2;
    }
    voxel_detail::allow_avx2(true);
  }
}

}  // namespace
}  // namespace alight::kernels
