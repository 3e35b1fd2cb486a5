// The replay digest covers what a message carries: a change in any one value changes it.
#include <gtest/gtest.h>

#include "alight/messages.hpp"

namespace alight {
namespace {

template <class T>
std::uint64_t digest_of(const T& m) {
  engine::Hasher h;
  hash_value(h, m);
  return h.value();
}

// Two maps with the same level floor fused once; `bump` raises one cell of the second.
struct TwoMaps {
  kernels::GridMap a, b;
  kernels::GridDelta da, db;
  explicit TwoMaps(float bump) {
    kernels::GridMap::Config c;
    c.terrain.enabled = true;
    c.max_tiles = 16;
    EXPECT_TRUE(a.configure(c));
    EXPECT_TRUE(b.configure(c));
    std::vector<kernels::HeightSample> s;
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) {
        kernels::HeightSample h;
        h.x = x;
        h.y = y;
        h.var_m2 = 1e-4f;
        s.push_back(h);
      }
    EXPECT_TRUE(a.update(nullptr, 0, nullptr, 0, &da));
    EXPECT_TRUE(b.update(nullptr, 0, nullptr, 0, &db));
    EXPECT_TRUE(a.fuse_heights(s.data(), static_cast<std::int32_t>(s.size()), &da));
    s[27].mean_m += bump;
    EXPECT_TRUE(b.fuse_heights(s.data(), static_cast<std::int32_t>(s.size()), &db));
  }
};

TEST(MessageDigests, OneHeightInAGridUpdateChangesTheDigest) {
  // 1 mm: the terrain verdicts stay the same, only the fused height differs.
  TwoMaps m(0.001f);
  EXPECT_EQ(m.da.changed_cells, m.db.changed_cells);
  GridUpdate ua, ub;
  ua.delta = m.da;
  ua.map = &m.a;
  ub.delta = m.db;
  ub.map = &m.b;
  EXPECT_NE(digest_of(ua), digest_of(ub));
  TwoMaps same(0.0f);
  GridUpdate sa, sb;
  sa.delta = same.da;
  sa.map = &same.a;
  sb.delta = same.db;
  sb.map = &same.b;
  EXPECT_EQ(digest_of(sa), digest_of(sb));
}

TEST(MessageDigests, FrameDepthAndLabelsAndEvidenceHeightsCount) {
  Frame f;
  f.depth = cv::Mat(4, 4, CV_32FC1, cv::Scalar(2.0f));
  f.labels = cv::Mat(4, 4, CV_8UC1, cv::Scalar(6));
  const std::uint64_t d0 = digest_of(f);
  f.depth.at<float>(1, 1) = 2.5f;
  const std::uint64_t d1 = digest_of(f);
  f.labels.at<std::uint8_t>(2, 2) = 4;
  EXPECT_NE(d0, d1);
  EXPECT_NE(d1, digest_of(f));

  Evidence e;
  e.xy_safe = {0.f, 0.f};
  e.z_safe = {1.0f};
  e.n_safe = 1;
  const std::uint64_t e0 = digest_of(e);
  e.z_safe[0] = 1.01f;
  EXPECT_NE(e0, digest_of(e));

  Heights h;
  h.cells.resize(1);
  h.n = 1;
  const std::uint64_t h0 = digest_of(h);
  h.cells[0].top_m = 0.3f;
  EXPECT_NE(h0, digest_of(h));
}

}  // namespace
}  // namespace alight
