// Draws a landing map: unsafe cells red (darker = more surely unsafe), safe cells green,
// unknown grey; the best site's patch and centre in yellow, the drone's path in white.
// Used by `alight map render` and the map_report stage. Row 0 is the highest y (north up).
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_map.hpp"

namespace alight::vision {

struct MapImageOptions {
  int scale = 4;  // pixels per cell
  const kernels::LandingSite* site = nullptr;
  const std::vector<Eigen::Vector2d>* path_W = nullptr;     // drone positions, metres
  const Eigen::Vector3d* drone_W = nullptr;                 // drawn as a cross
  const std::vector<Eigen::Vector2d>* aborted_W = nullptr;  // abandoned sites: orange X
  const Eigen::Vector3d* touchdown_W = nullptr;             // a ring: green (safe) or red (unsafe)
  bool touchdown_safe = true;
};

// Renders the allocated extent of the grid. Returns an empty Mat for an empty grid or an
// image larger than 2^28 pixels.
cv::Mat render_map_image(const kernels::GridMap& grid, const MapImageOptions& options);

}  // namespace alight::vision
