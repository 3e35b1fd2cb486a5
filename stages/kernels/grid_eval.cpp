#include "alight/kernels/grid_eval.hpp"

#include <cmath>

namespace alight::kernels {

MapScore score_map(const GridMap& map, const std::uint8_t* truth_safe, std::int32_t ix0,
                   std::int32_t iy0, std::int32_t cols, std::int32_t rows,
                   const std::uint8_t* mask) {
  MapScore s;
  for (std::int32_t r = 0; r < rows; ++r) {
    const std::int32_t y = iy0 + rows - 1 - r;
    for (std::int32_t c = 0; c < cols; ++c) {
      const std::int64_t i = std::int64_t{r} * cols + c;
      if (mask && !mask[i]) continue;
      const std::int16_t q = map.logodds_q(ix0 + c, y);
      const bool predicted = map.is_safe(ix0 + c, y);
      const bool truth = truth_safe[i] != 0;
      ++s.evaluated;
      if (q == GridMap::kUnknownLogOdds) ++s.unknown;
      if (predicted && truth) ++s.tp;
      if (predicted && !truth) ++s.fp;
      if (!predicted && truth) ++s.fn;
      if (!predicted && !truth) ++s.tn;
    }
  }
  const double nan = std::nan("");
  s.accuracy = s.evaluated ? static_cast<double>(s.tp + s.tn) / s.evaluated : nan;
  s.precision_safe = s.tp + s.fp ? static_cast<double>(s.tp) / (s.tp + s.fp) : nan;
  s.recall_safe = s.tp + s.fn ? static_cast<double>(s.tp) / (s.tp + s.fn) : nan;
  return s;
}

}  // namespace alight::kernels
