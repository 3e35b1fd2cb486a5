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

  const int w = static_cast<int>(box.width()), h = static_cast<int>(box.height());
  cv::Mat img(h, w, CV_8UC3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::int32_t x = box.min_x + c, y = box.max_y - r;
      const std::int16_t q = grid.logodds_q(x, y);
      cv::Vec3b colour(128, 128, 128);  // unknown
      if (q != GridMap::kUnknownLogOdds) {
        if (grid.is_safe_q(q)) {
          colour = cv::Vec3b(40, 170, 40);
        } else {
          const double p = GridMap::q_to_probability(q);
          colour = cv::Vec3b(40, 40, static_cast<unsigned char>(90 + 150 * (1.0 - p)));
        }
      }
      img.at<cv::Vec3b>(r, c) = colour;
    }
  cv::Mat big;
  cv::resize(img, big, cv::Size(w * scale, h * scale), 0, 0, cv::INTER_NEAREST);
  auto to_px = [&](double xm, double ym) {
    return cv::Point(static_cast<int>(std::lround((xm / res - box.min_x) * scale)),
                     static_cast<int>(std::lround((box.max_y + 1 - ym / res) * scale)));
  };
  if (site.found) {
    const cv::Point p0((site.patch.min_x - box.min_x) * scale,
                       (box.max_y - site.patch.max_y) * scale);
    const cv::Point p1((site.patch.max_x - box.min_x + 1) * scale - 1,
                       (box.max_y - site.patch.min_y + 1) * scale - 1);
    cv::rectangle(big, p0, p1, cv::Scalar(0, 230, 255), std::max(1, scale / 2));
    cv::circle(big, to_px(site.position_W.x(), site.position_W.y()), std::max(2, scale),
               cv::Scalar(0, 230, 255), cv::FILLED);
  }
  const cv::Point d = to_px(drone.x(), drone.y());
  const int arm = std::max(4, 2 * scale);
  cv::line(big, d - cv::Point(arm, 0), d + cv::Point(arm, 0), cv::Scalar(255, 255, 255), 1);
  cv::line(big, d - cv::Point(0, arm), d + cv::Point(0, arm), cv::Scalar(255, 255, 255), 1);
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
