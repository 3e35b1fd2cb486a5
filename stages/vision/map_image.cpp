#include "alight/vision/map_image.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace alight::vision {

using kernels::GridMap;

cv::Mat render_map_image(const GridMap& grid, const MapImageOptions& o) {
  const kernels::CellBox box = grid.tiles_box();
  const int scale = std::max(1, o.scale);
  if (box.empty() || box.width() * box.height() * scale * scale > (std::int64_t{1} << 28))
    return cv::Mat();
  const int w = static_cast<int>(box.width()), h = static_cast<int>(box.height());
  cv::Mat cells(h, w, CV_8UC3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::int32_t x = box.min_x + c, y = box.max_y - r;
      const std::int16_t q = grid.logodds_q(x, y);
      const kernels::Terrain terrain = grid.terrain(x, y);
      cv::Vec3b colour(128, 128, 128);
      if (terrain == kernels::Terrain::kHazard) {
        colour = cv::Vec3b(0, 140, 255);  // orange: a terrain hazard, whatever the labels say
      } else if (q != GridMap::kUnknownLogOdds) {
        if (grid.is_safe_cell(q, terrain)) {
          colour = cv::Vec3b(40, 170, 40);
        } else if (grid.is_safe_q(q)) {
          colour = cv::Vec3b(150, 190, 150);  // pale green: safe labels, terrain undecided
        } else {
          const double p = GridMap::q_to_probability(q);
          colour = cv::Vec3b(40, 40, static_cast<unsigned char>(90 + 150 * (1.0 - p)));
        }
      }
      cells.at<cv::Vec3b>(r, c) = colour;
    }
  cv::Mat img;
  cv::resize(cells, img, cv::Size(w * scale, h * scale), 0, 0, cv::INTER_NEAREST);
  const double res = grid.config().cell_size_m;
  auto to_px = [&](double xm, double ym) {
    return cv::Point(static_cast<int>(std::lround((xm / res - box.min_x) * scale)),
                     static_cast<int>(std::lround((box.max_y + 1 - ym / res) * scale)));
  };
  if (o.path_W && o.path_W->size() > 1)
    for (std::size_t i = 1; i < o.path_W->size(); ++i)
      cv::line(img, to_px((*o.path_W)[i - 1].x(), (*o.path_W)[i - 1].y()),
               to_px((*o.path_W)[i].x(), (*o.path_W)[i].y()), cv::Scalar(255, 255, 255), 1,
               cv::LINE_AA);
  if (o.site && o.site->found) {
    const auto& p = o.site->patch;
    cv::rectangle(
        img, cv::Point((p.min_x - box.min_x) * scale, (box.max_y - p.max_y) * scale),
        cv::Point((p.max_x - box.min_x + 1) * scale - 1, (box.max_y - p.min_y + 1) * scale - 1),
        cv::Scalar(0, 230, 255), std::max(1, scale / 2));
    cv::circle(img, to_px(o.site->position_W.x(), o.site->position_W.y()), std::max(2, scale),
               cv::Scalar(0, 230, 255), cv::FILLED);
  }
  if (o.drone_W) {
    const cv::Point d = to_px(o.drone_W->x(), o.drone_W->y());
    const int arm = std::max(4, 2 * scale);
    cv::line(img, d - cv::Point(arm, 0), d + cv::Point(arm, 0), cv::Scalar(255, 255, 255), 1);
    cv::line(img, d - cv::Point(0, arm), d + cv::Point(0, arm), cv::Scalar(255, 255, 255), 1);
  }
  if (o.aborted_W)
    for (const Eigen::Vector2d& a : *o.aborted_W) {
      const cv::Point c = to_px(a.x(), a.y());
      const int arm = std::max(4, 2 * scale);
      cv::line(img, c - cv::Point(arm, arm), c + cv::Point(arm, arm), cv::Scalar(0, 128, 255), 2);
      cv::line(img, c - cv::Point(arm, -arm), c + cv::Point(arm, -arm), cv::Scalar(0, 128, 255), 2);
    }
  if (o.touchdown_W)
    cv::circle(img, to_px(o.touchdown_W->x(), o.touchdown_W->y()), std::max(5, 3 * scale),
               o.touchdown_safe ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
  return img;
}

}  // namespace alight::vision
