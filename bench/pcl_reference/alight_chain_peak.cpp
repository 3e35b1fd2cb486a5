// alight's reference chain alone in its own process (links alight_kernels and alight_cloud_io
// only: no PCL, no OpenCV), the counterpart of pcl_chain_peak.cpp: read_pcd, voxel 0.005 m,
// outlier removal k=20 mul 1.0, MLS r=0.015 m order 2, RANSAC plane 0.005 m / 1000 iterations.
// Each kernel is configured for its actual input size, and a stage's input is released once
// the next stage has run (what a one-shot tool would do). Like PCL's PointXYZ chain it reads
// x, y, z only, unless --with-color (then rgba is read and averaged by the voxel grid too).
// Prints one JSON line: peak RSS (getrusage ru_maxrss) after the chain, the RSS at the start
// of main and the difference.
//
//   alight_chain_peak [--with-color] [IN.pcd]
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"

int main(int argc, char** argv) {
  using namespace alight::kernels;
  rusage before{};
  getrusage(RUSAGE_SELF, &before);
  std::string path =
      std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/table_scene_mug_stereo_textured.pcd";
  bool with_color = false;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::printf(
          "usage: alight_chain_peak [--with-color] [IN.pcd]\nRuns alight's reference chain "
          "(voxel, outliers, MLS, RANSAC plane) alone and prints its\npeak RSS as one JSON "
          "line; --with-color also reads and averages rgba. Default input: the\nshared "
          "table_scene_mug_stereo_textured.pcd.\n");
      return 0;
    }
    if (arg == "--with-color")
      with_color = true;
    else
      path = arg;
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t inliers = 0, points = 0;
  {
    PointCloud input, voxel, kept, smooth;
    if (!read_pcd(path, input, {.positions_only = !with_color}).is_ok()) {
      std::fprintf(stderr, "cannot read %s\n", path.c_str());
      return 1;
    }
    points = input.size();
    {
      VoxelGrid k;
      if (!k.configure({.leaf_size_m = {0.005f, 0.005f, 0.005f}}, input.size()).is_ok() ||
          !k.run(input, voxel).is_ok())
        return 1;
    }
    input = PointCloud{};
    {
      StatisticalOutlierRemoval k;
      if (!k.configure({.mean_k = 20, .stddev_mul = 1.0}, voxel.size()).is_ok() ||
          !k.run(voxel, kept).is_ok())
        return 1;
    }
    voxel = PointCloud{};
    {
      MovingLeastSquares k;
      if (!k.configure({.search_radius_m = 0.015, .polynomial_order = 2}, kept.size()).is_ok() ||
          !k.run(kept, smooth).is_ok())
        return 1;
    }
    kept = PointCloud{};
    RansacPlanes k;
    if (!k.configure({.distance_threshold_m = 0.005, .max_iterations = 1000}, smooth.size())
             .is_ok() ||
        !k.run(smooth).is_ok())
      return 1;
    inliers = k.planes().empty() ? 0 : k.planes()[0].inlier_count;
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  rusage after{};
  getrusage(RUSAGE_SELF, &after);
  std::printf(
      "{\"chain\": \"alight\", \"fields\": \"%s\", \"points\": %zu, \"inliers\": %zu, "
      "\"ms_including_read\": %.1f, "
      "\"peak_rss_mb\": %.2f, \"rss_before_data_mb\": %.2f, \"data_peak_mb\": %.2f}\n",
      with_color ? "xyz+rgba" : "xyz", points, inliers, ms, after.ru_maxrss / 1024.0,
      before.ru_maxrss / 1024.0, (after.ru_maxrss - before.ru_maxrss) / 1024.0);
  return 0;
}
