#include "alight/kernels/grid_eval.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace alight::kernels {
namespace {

TEST(GridEval, CountsConfusionWithUnknownAsUnsafe) {
  GridMap map;
  ASSERT_TRUE(map.configure(GridMap::Config{}));
  // Truth: 4 × 2 cells at ix0 = -2, iy0 = 5; row 0 is y = 6.
  //   y = 6: safe   safe   unsafe unsafe
  //   y = 5: safe   unsafe safe   unsafe
  const std::vector<std::uint8_t> truth = {1, 1, 0, 0, 1, 0, 1, 0};
  const std::int16_t safe = map.clamp_max_q(), bad = map.clamp_min_q();
  ASSERT_TRUE(map.set_cell(-2, 6, safe, 0));  // TP
  ASSERT_TRUE(map.set_cell(-1, 6, bad, 0));   // FN
  ASSERT_TRUE(map.set_cell(0, 6, safe, 0));   // FP
  // (1, 6) unknown, truth unsafe: TN
  // (-2, 5) unknown, truth safe: FN
  ASSERT_TRUE(map.set_cell(-1, 5, bad, 0));                                                   // TN
  ASSERT_TRUE(map.set_cell(0, 5, static_cast<std::int16_t>(map.safe_threshold_q() - 1), 0));  // FN
  ASSERT_TRUE(map.set_cell(1, 5, safe, 0));                                                   // FP
  const MapScore s = score_map(map, truth.data(), -2, 5, 4, 2);
  EXPECT_EQ(s.tp, 1);
  EXPECT_EQ(s.fp, 2);
  EXPECT_EQ(s.fn, 3);
  EXPECT_EQ(s.tn, 2);
  EXPECT_EQ(s.evaluated, 8);
  EXPECT_EQ(s.unknown, 2);
  EXPECT_DOUBLE_EQ(s.accuracy, 3.0 / 8.0);
  EXPECT_DOUBLE_EQ(s.precision_safe, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.recall_safe, 1.0 / 4.0);
  // A mask restricts the evaluation.
  const std::vector<std::uint8_t> mask = {1, 0, 0, 0, 0, 0, 0, 0};
  const MapScore m = score_map(map, truth.data(), -2, 5, 4, 2, mask.data());
  EXPECT_EQ(m.evaluated, 1);
  EXPECT_DOUBLE_EQ(m.accuracy, 1.0);
}

TEST(GridEval, EmptyEvaluationGivesNaN) {
  GridMap map;
  ASSERT_TRUE(map.configure(GridMap::Config{}));
  const MapScore s = score_map(map, nullptr, 0, 0, 0, 0);
  EXPECT_EQ(s.evaluated, 0);
  EXPECT_TRUE(std::isnan(s.accuracy));
  EXPECT_TRUE(std::isnan(s.precision_safe));
}

}  // namespace
}  // namespace alight::kernels
