// Scoring a landing map against a ground-truth safe/unsafe raster (paper §Results: Acc).
//
// Datasheet
//   Inputs   the GridMap; a truth raster of `cols` × `rows` cells (1 = safe, 0 = unsafe) on
//            the same cell grid, covering cells ix0 … ix0 + cols − 1 and iy0 … iy0 + rows − 1,
//            row 0 = the highest y (north up, as the simulator writes it); an optional mask of
//            the same layout (non-zero = evaluate this cell), e.g. the overflown area.
//   Rule     predicted safe ⟺ GridMap::is_safe: the cell is known, p(safe) ≥ the grid's
//            threshold (0.95) and, with the terrain test on, its terrain is flat; unknown
//            counts as unsafe. Positive class = safe.
//   Outputs  TP, TN, FP, FN over the evaluated cells; Acc = (TP + TN) / all evaluated;
//            precision(safe) = TP / (TP + FP) and recall(safe) = TP / (TP + FN), NaN when
//            the denominator is 0. `unknown` counts evaluated cells the map never observed.
//   Cost     O(cols · rows) hash lookups; no allocation; thread-compatible.
#pragma once

#include <cstdint>

#include "alight/kernels/grid_map.hpp"

namespace alight::kernels {

struct MapScore {
  std::int64_t tp = 0, tn = 0, fp = 0, fn = 0;
  std::int64_t evaluated = 0, unknown = 0;
  double accuracy = 0.0, precision_safe = 0.0, recall_safe = 0.0;
};

MapScore score_map(const GridMap& map, const std::uint8_t* truth_safe, std::int32_t ix0,
                   std::int32_t iy0, std::int32_t cols, std::int32_t rows,
                   const std::uint8_t* mask = nullptr);

}  // namespace alight::kernels
