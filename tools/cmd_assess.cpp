// `alight assess`: planes → grid → assess on a point cloud already in the world frame (a
// survey tile, a saved scan, `alight survey`'s output), without the camera half of the
// pipeline. The block scheme is in include/alight/stages/survey_assess.hpp.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "alight/kernels/assess.hpp"
#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/grid_io.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/stages/survey_assess.hpp"
#include "alight/vision/map_image.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using alight::Status;
using alight::kernels::Assessor;
using alight::kernels::GridMap;
using alight::kernels::LandingSite;

// The grid's tile budget: an offline map may be large, but not unbounded.
constexpr std::int64_t kMaxTiles = 1 << 16;  // 1 GiB of cells, 6.7·10^8 m² at 0.1 m

int assess_main(int argc, char** argv) {
  alight::tools::Args a(
      "alight assess --cloud CLOUD.pcd",
      "Builds a landing map from a point cloud in the world frame W (x, y horizontal, z up),\n"
      "such as a survey tile, and picks the best landing site: the planes stage's test (a\n"
      "point is safe if it lies within 0.05 m of a plane tilted at most 15 deg whose inliers\n"
      "span the 0.5 m patch) in overlapping blocks, the OctoMap-style grid, and the assessor's\n"
      "J = alpha*J_d + beta/J_un. A 'label' field, when present, holds alight class ids; points\n"
      "of unsafe classes are unsafe evidence. A cell is safe only if every block that sees it\n"
      "calls it safe.");
  std::string cloud_path, out_path, save_path;
  double cell_size_m = 0.1, block_m = 4.0, drone_diameter_m = 0.27, mls_radius_m = 0.0;
  double drone_x = NAN, drone_y = NAN, drone_z = 0.0;
  alight::stages::PlanesStage::Config pc;
  int scale = 4;
  bool json = false, ignore_labels = false;
  a.option("--cloud", "CLOUD.pcd", "point cloud in W (PCD: ascii, binary or binary_compressed)",
           &cloud_path);
  a.option("--cell-size", "M", "grid resolution in metres", &cell_size_m);
  a.option("--cell-size-m", "M", "the same as --cell-size", &cell_size_m);
  a.option("--block-m", "M", "side of the blocks planes are fitted in (they overlap by half)",
           &block_m);
  a.option("--max-slope-deg", "DEG", "steepest landable plane", &pc.max_slope_deg);
  a.option("--distance-threshold-m", "M", "largest distance of a safe point from its plane",
           &pc.distance_threshold_m);
  a.option("--min-plane-extent-m", "M", "smallest landable plane, along both axes",
           &pc.min_plane_extent_m);
  a.option("--max-planes", "N", "planes extracted per block", &pc.max_planes);
  a.option("--drone-diameter-m", "M", "drone diameter (patch side = 1.85 x this)",
           &drone_diameter_m);
  a.option("--mls-radius-m", "M",
           "smooth the cloud first with MLS of this radius (0: off; for noisy surveys)",
           &mls_radius_m);
  a.flag("--ignore-labels", "treat every point as a safe-class point", &ignore_labels);
  a.option("--out", "PNG", "map image with the best site", &out_path);
  a.option("--scale", "PX", "pixels per cell in the image", &scale);
  a.option("--save-map", "MAP.yaml", "save the map (map_server PGM + YAML, see grid_io.hpp)",
           &save_path);
  a.option("--drone-x", "M", "drone x in W, for J_d (default: the cloud's centre)", &drone_x);
  a.option("--drone-y", "M", "drone y in W (default: the cloud's centre)", &drone_y);
  a.option("--drone-z", "M", "drone z in W", &drone_z);
  a.flag("--json", "print the figures and the site as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (cloud_path.empty()) {
    std::fprintf(stderr, "alight assess: --cloud CLOUD.pcd is required\n");
    return 2;
  }
  if (!(cell_size_m >= 0.01 && cell_size_m <= 10.0)) {
    std::fprintf(stderr, "alight assess: --cell-size %g outside [0.01, 10] m\n", cell_size_m);
    return 2;
  }
  if (scale < 1 || scale > 64) {
    std::fprintf(stderr, "alight assess: --scale must be in [1, 64]\n");
    return 2;
  }
  if (!(pc.max_slope_deg >= 0.0 && pc.max_slope_deg <= 90.0) ||
      !(pc.distance_threshold_m > 0.0 && pc.distance_threshold_m <= 10.0) ||
      !(pc.min_plane_extent_m >= 0.0 && pc.min_plane_extent_m <= 100.0) || pc.max_planes < 1 ||
      pc.max_planes > static_cast<int>(alight::stages::PlanesStage::kMaxPlanes) ||
      !(drone_diameter_m > 0.0 && drone_diameter_m <= 10.0)) {
    std::fprintf(stderr,
                 "alight assess: need 0 <= --max-slope-deg <= 90, 0 < --distance-threshold-m "
                 "<= 10, 0 <= --min-plane-extent-m <= 100, 1 <= --max-planes <= %zu, 0 < "
                 "--drone-diameter-m <= 10\n",
                 alight::stages::PlanesStage::kMaxPlanes);
    return 2;
  }
  const auto t0 = std::chrono::steady_clock::now();
  alight::kernels::PointCloud cloud;
  if (Status s = alight::kernels::read_pcd(cloud_path, cloud); !s) {
    std::fprintf(stderr, "alight assess: %s\n", s.message());
    return 1;
  }
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.is_finite(i)) continue;
    x0 = std::min<double>(x0, cloud.x[i]);
    x1 = std::max<double>(x1, cloud.x[i]);
    y0 = std::min<double>(y0, cloud.y[i]);
    y1 = std::max<double>(y1, cloud.y[i]);
  }
  if (!(x0 <= x1)) {
    std::fprintf(stderr, "alight assess: %s: no finite points\n", cloud_path.c_str());
    return 1;
  }
  const double tile_m = GridMap::kTileSide * cell_size_m;
  const std::int64_t tiles = static_cast<std::int64_t>(std::ceil((x1 - x0) / tile_m) + 2) *
                             static_cast<std::int64_t>(std::ceil((y1 - y0) / tile_m) + 2);
  if (tiles > kMaxTiles) {
    std::fprintf(stderr,
                 "alight assess: %s spans %.0f x %.0f m: %lld tiles of %.1f m, more than %lld; "
                 "use a coarser --cell-size or split the cloud\n",
                 cloud_path.c_str(), x1 - x0, y1 - y0, static_cast<long long>(tiles), tile_m,
                 static_cast<long long>(kMaxTiles));
    return 1;
  }
  GridMap grid;
  GridMap::Config gc;
  gc.cell_size_m = cell_size_m;
  gc.max_tiles = static_cast<std::int32_t>(tiles);
  gc.max_points_per_frame = static_cast<std::int32_t>(2 * alight::stages::kMaxCloudPoints);
  if (Status s = grid.configure(gc); !s) {
    std::fprintf(stderr, "alight assess: %s\n", s.message());
    return 1;
  }
  alight::stages::SurveyAssessConfig sc;
  sc.block_m = block_m;
  sc.planes = pc;
  sc.use_labels = !ignore_labels;
  sc.mls_radius_m = mls_radius_m;
  alight::stages::SurveyAssessStats st;
  const bool progress = !json && isatty(STDERR_FILENO);
  auto show = [&](std::uint64_t done, std::uint64_t total) {
    if (progress && (done % 16 == 0 || done == total)) {
      std::fprintf(stderr, "\r[assess] block %llu/%llu  ", static_cast<unsigned long long>(done),
                   static_cast<unsigned long long>(total));
      std::fflush(stderr);
    }
  };
  if (Status s = alight::stages::assess_survey(cloud, sc, &grid, &st, show); !s) {
    std::fprintf(stderr, "%salight assess: %s: %s\n", progress ? "\n" : "", cloud_path.c_str(),
                 s.message());
    return 1;
  }
  if (progress) std::fputc('\n', stderr);

  Assessor assessor;
  Assessor::Config ac;
  ac.drone_diameter_m = drone_diameter_m;
  if (Status s = assessor.configure(&grid, ac); !s) {
    std::fprintf(stderr, "alight assess: %s\n", s.message());
    return 1;
  }
  assessor.recompute_all();
  if (std::isnan(drone_x)) drone_x = 0.5 * (x0 + x1);
  if (std::isnan(drone_y)) drone_y = 0.5 * (y0 + y1);
  const Eigen::Vector3d drone(drone_x, drone_y, drone_z);
  const LandingSite site = assessor.best(drone);

  std::int64_t known = 0, safe = 0;
  const alight::kernels::CellBox box = grid.tiles_box();
  for (std::int32_t y = box.min_y; !box.empty() && y <= box.max_y; ++y)
    for (std::int32_t x = box.min_x; x <= box.max_x; ++x) {
      const std::int16_t q = grid.logodds_q(x, y);
      known += q != GridMap::kUnknownLogOdds;
      safe += grid.is_safe(x, y);
    }
  if (!out_path.empty()) {
    alight::vision::MapImageOptions options;
    options.scale = scale;
    options.site = &site;
    options.drone_W = &drone;
    const cv::Mat img = alight::vision::render_map_image(grid, options);
    if (img.empty() || !cv::imwrite(out_path, img)) {
      std::fprintf(stderr, "alight assess: %s: cannot write the map image%s\n", out_path.c_str(),
                   img.empty() ? " (too large; lower --scale)" : "");
      return 1;
    }
  }
  if (!save_path.empty()) {
    std::error_code ec;
    const std::filesystem::path parent = std::filesystem::path(save_path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (Status s = alight::kernels::save_map(grid, save_path); !s) {
      std::fprintf(stderr, "alight assess: %s\n", s.message());
      return 1;
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (json) {
    std::printf(
        "{\"cloud\": \"%s\", \"points\": %llu, \"points_nonfinite\": %llu, "
        "\"points_unsmoothed\": %llu, \"mls_radius_m\": %.4f, \"points_unsafe_class\": %llu, "
        "\"blocks\": %llu, \"blocks_subsampled\": %llu, "
        "\"planes_accepted\": %llu, \"planes_rejected\": %llu, \"cell_size_m\": %.4f, "
        "\"cells_known\": %lld, \"cells_safe\": %lld, \"points_refused\": %llu, "
        "\"seconds\": %.3f, \"site\": ",
        cloud_path.c_str(), static_cast<unsigned long long>(st.points),
        static_cast<unsigned long long>(st.points_nonfinite),
        static_cast<unsigned long long>(st.points_unsmoothed), mls_radius_m,
        static_cast<unsigned long long>(st.points_unsafe_class),
        static_cast<unsigned long long>(st.blocks),
        static_cast<unsigned long long>(st.blocks_subsampled),
        static_cast<unsigned long long>(st.planes_accepted),
        static_cast<unsigned long long>(st.planes_rejected), cell_size_m,
        static_cast<long long>(known), static_cast<long long>(safe),
        static_cast<unsigned long long>(grid.points_refused()), seconds);
    if (site.found)
      std::printf(
          "{\"x_m\": %.4f, \"y_m\": %.4f, \"z_m\": %.4f, \"cost\": %.6f, \"j_d_m\": %.4f, "
          "\"j_un_m\": %.4f, \"patch_cells\": [%d, %d, %d, %d]}}\n",
          site.position_W.x(), site.position_W.y(), site.position_W.z(), site.cost, site.j_d_m,
          site.j_un_m, site.patch.min_x, site.patch.min_y, site.patch.max_x, site.patch.max_y);
    else
      std::printf("null}\n");
    return 0;
  }
  std::printf("alight assess: %s\n", cloud_path.c_str());
  std::printf("  points   %llu (%llu non-finite dropped, %llu of unsafe classes)\n",
              static_cast<unsigned long long>(st.points),
              static_cast<unsigned long long>(st.points_nonfinite),
              static_cast<unsigned long long>(st.points_unsafe_class));
  if (mls_radius_m > 0.0)
    std::printf("  smoothed MLS radius %.3f m (%llu points with too few neighbours dropped)\n",
                mls_radius_m, static_cast<unsigned long long>(st.points_unsmoothed));
  std::printf("  blocks   %llu of %.1f m (%llu thinned); planes %llu landable, %llu not\n",
              static_cast<unsigned long long>(st.blocks), block_m,
              static_cast<unsigned long long>(st.blocks_subsampled),
              static_cast<unsigned long long>(st.planes_accepted),
              static_cast<unsigned long long>(st.planes_rejected));
  std::printf("  map      %lld cells of %.2f m known, %lld safe (%.1f %%)\n",
              static_cast<long long>(known), cell_size_m, static_cast<long long>(safe),
              known ? 100.0 * safe / known : 0.0);
  if (site.found)
    std::printf("  site     (%.2f, %.2f, %.2f) m: J = %.4f (J_d %.2f m, J_un %.2f m)\n",
                site.position_W.x(), site.position_W.y(), site.position_W.z(), site.cost,
                site.j_d_m, site.j_un_m);
  else
    std::printf("  site     none: no patch has every cell safe\n");
  if (!out_path.empty()) std::printf("  image    %s\n", out_path.c_str());
  if (!save_path.empty()) std::printf("  map file %s\n", save_path.c_str());
  std::printf("  time     %.2f s\n", seconds);
  return 0;
}

}  // namespace

ALIGHT_COMMAND("assess", "landing map and best site from a world-frame point cloud", assess_main);
