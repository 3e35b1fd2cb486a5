// `alight map render`: draws a saved landing map (map_server PGM + YAML, see grid_io.hpp)
// with its best landing site.
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_io.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/vision/map_image.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace {

using alight::kernels::Assessor;
using alight::kernels::GridMap;
using alight::kernels::LandingSite;

int map_render(int argc, char** argv) {
  alight::tools::Args a(
      "alight map render MAP.yaml --out map.png [--drone-x X --drone-y Y --drone-z Z] [--json]",
      "Renders a landing map, north up: safe cells (p >= 0.95) green, known but not safe cells\n"
      "red (darker = more likely unsafe), unknown cells grey. The best landing site for a drone\n"
      "at (X, Y, Z) (default: over the map's centre) is outlined in yellow, the drone marked\n"
      "with a white cross.");
  std::string map_path, out_path;
  double drone_x = NAN, drone_y = NAN, drone_z = 0.0, cell_size_m = 0.1;
  int scale = 4;
  bool json = false;
  a.positional("MAP.yaml", "map written by the grid (save_map)", &map_path);
  a.option("--out", "PNG", "output image", &out_path);
  a.option("--cell-size-m", "M", "grid resolution the map was written with", &cell_size_m);
  a.option("--drone-x", "M", "drone x in W (default: map centre)", &drone_x);
  a.option("--drone-y", "M", "drone y in W (default: map centre)", &drone_y);
  a.option("--drone-z", "M", "drone z in W", &drone_z);
  a.option("--scale", "PX", "pixels per cell", &scale);
  a.flag("--json", "print the best site as JSON", &json);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (out_path.empty()) {
    std::fprintf(stderr, "map render: --out is required\n");
    return 2;
  }
  if (scale < 1 || scale > 64) {
    std::fprintf(stderr, "map render: --scale must be in [1, 64]\n");
    return 2;
  }

  GridMap grid;
  GridMap::Config gc;
  gc.cell_size_m = cell_size_m;
  gc.max_tiles = 1 << 16;
  if (auto s = grid.configure(gc); !s) {
    std::fprintf(stderr, "map render: %s\n", s.message());
    return 1;
  }
  if (auto s = alight::kernels::load_map(map_path, &grid); !s) {
    std::fprintf(stderr, "map render: %s\n", s.message());
    return 1;
  }
  const alight::kernels::CellBox box = grid.tiles_box();
  if (box.empty()) {
    std::fprintf(stderr, "map render: %s: the map has no known cells\n", map_path.c_str());
    return 1;
  }
  if (box.width() * box.height() * scale * scale > (std::int64_t{1} << 28)) {
    std::fprintf(stderr, "map render: image would be too large; lower --scale\n");
    return 2;
  }
  Assessor assessor;
  if (auto s = assessor.configure(&grid, Assessor::Config{}); !s) {
    std::fprintf(stderr, "map render: %s\n", s.message());
    return 1;
  }
  assessor.recompute_all();
  const double res = cell_size_m;
  if (std::isnan(drone_x)) drone_x = (box.min_x + box.max_x + 1) * 0.5 * res;
  if (std::isnan(drone_y)) drone_y = (box.min_y + box.max_y + 1) * 0.5 * res;
  const Eigen::Vector3d drone(drone_x, drone_y, drone_z);
  const LandingSite site = assessor.best(drone);

  alight::vision::MapImageOptions options;
  options.scale = scale;
  options.site = &site;
  options.drone_W = &drone;
  const cv::Mat big = alight::vision::render_map_image(grid, options);
  if (!cv::imwrite(out_path, big)) {
    std::fprintf(stderr, "map render: %s: cannot write\n", out_path.c_str());
    return 1;
  }
  if (json) {
    if (!site.found) {
      std::printf("{\"site\": null, \"image\": \"%s\"}\n", out_path.c_str());
    } else {
      std::printf(
          "{\"site\": {\"x_m\": %.4f, \"y_m\": %.4f, \"z_m\": %.4f, \"cost\": %.6f, "
          "\"j_d_m\": %.4f, \"j_un_m\": %.4f, \"centre_cell\": [%d, %d], \"patch_cells\": %d}, "
          "\"image\": \"%s\"}\n",
          site.position_W.x(), site.position_W.y(), site.position_W.z(), site.cost, site.j_d_m,
          site.j_un_m, site.centre.x, site.centre.y, assessor.patch_cells(), out_path.c_str());
    }
  } else if (site.found) {
    std::printf("best site (%.2f, %.2f, %.2f) m: J = %.4f (J_d %.2f m, J_un %.2f m); wrote %s\n",
                site.position_W.x(), site.position_W.y(), site.position_W.z(), site.cost,
                site.j_d_m, site.j_un_m, out_path.c_str());
  } else {
    std::printf("no landing site yet; wrote %s\n", out_path.c_str());
  }
  return 0;
}

}  // namespace

ALIGHT_COMMAND("map render", "draw a landing map and its best site", map_render);
