#include "alight/kernels/distance_transform.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace alight::kernels {
namespace {

float brute_force(const std::vector<std::uint8_t>& mask, int w, int h, int x, int y) {
  float best = kEdtInfinity;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (mask[j * w + i]) {
        const float d = static_cast<float>((i - x) * (i - x) + (j - y) * (j - y));
        if (d < best) best = d;
      }
  return best;
}

TEST(DistanceTransform, MatchesBruteForceOnRandomGrids) {
  std::mt19937 rng(1234);
  EdtWorkspace ws;
  ws.reserve(64);
  for (int trial = 0; trial < 60; ++trial) {
    const int w = 1 + static_cast<int>(rng() % 60), h = 1 + static_cast<int>(rng() % 60);
    const double density = (trial % 4 == 0) ? 0.002 : 0.05 * (1 + trial % 5);
    std::bernoulli_distribution source(density);
    std::vector<std::uint8_t> mask(w * h);
    for (auto& m : mask) m = source(rng) ? 1 : 0;
    std::vector<float> out(w * h, -1.0f);
    ASSERT_TRUE(edt_2d_squared(mask.data(), w, h, out.data(), &ws));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float expect = brute_force(mask, w, h, x, y);
        if (expect >= kEdtInfinity)
          EXPECT_GE(out[y * w + x], kEdtInfinity) << "trial " << trial;
        else
          EXPECT_EQ(out[y * w + x], expect) << "trial " << trial << " at " << x << "," << y;
      }
  }
}

TEST(DistanceTransform, SingleSourceGivesSquaredDistance) {
  EdtWorkspace ws;
  ws.reserve(9);
  std::vector<std::uint8_t> mask(9 * 7, 0);
  mask[3 * 9 + 4] = 1;
  std::vector<float> out(9 * 7);
  ASSERT_TRUE(edt_2d_squared(mask.data(), 9, 7, out.data(), &ws));
  EXPECT_EQ(out[3 * 9 + 4], 0.0f);
  EXPECT_EQ(out[0], 16.0f + 9.0f);
  EXPECT_EQ(out[6 * 9 + 8], 16.0f + 9.0f);
  EXPECT_EQ(out[3 * 9 + 0], 16.0f);
}

TEST(DistanceTransform, NoSourceStaysInfinite) {
  EdtWorkspace ws;
  ws.reserve(5);
  std::vector<std::uint8_t> mask(25, 0);
  std::vector<float> out(25);
  ASSERT_TRUE(edt_2d_squared(mask.data(), 5, 5, out.data(), &ws));
  for (float v : out) EXPECT_GE(v, kEdtInfinity);
}

TEST(DistanceTransform, RefusesTooSmallWorkspace) {
  EdtWorkspace ws;
  ws.reserve(4);
  std::vector<std::uint8_t> mask(25, 1);
  std::vector<float> out(25, -1.0f);
  EXPECT_FALSE(edt_2d_squared(mask.data(), 5, 5, out.data(), &ws));
  EXPECT_EQ(out[0], -1.0f);
}

}  // namespace
}  // namespace alight::kernels
