// The ground-truth landing map (format in include/alight/drivers/simulator.hpp).
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "alight/drivers/simulator.hpp"
#include "world.hpp"

namespace alight::drivers {

bool GroundTruthMap::is_safe_at(double x, double y) const {
  return is_safe_cell(static_cast<int>(std::floor(x / cell_m)),
                      static_cast<int>(std::floor(y / cell_m)));
}

bool GroundTruthMap::is_safe_cell(int ix_global, int iy_global) const {
  const int ix = ix_global - ix0, iy = iy_global - iy0;
  if (ix < 0 || iy < 0 || ix >= cols || iy >= rows) return false;
  return safe[static_cast<std::size_t>(rows - 1 - iy) * cols + ix] != 0;
}

std::size_t GroundTruthMap::count_safe() const {
  return static_cast<std::size_t>(std::count(safe.begin(), safe.end(), std::uint8_t{1}));
}

namespace {

// A least-squares plane z = a·x + b·y + d through height-map vertices, x and y in metres from
// the vertices' centroid (vertex units mi, mj).
struct Plane {
  double a = 0, b = 0, d = 0, mi = 0, mj = 0;
  double tilt() const { return std::sqrt(a * a + b * b); }  // tan of the slope
  double at(const sim::World& w, int i, int j) const {
    return a * (i - mi) * w.cell_m() + b * (j - mj) * w.cell_m() + d;
  }
};

// The plane through the vertices of [i0, i1] × [j0, j1], obstacle vertices left out when
// skip_obstacles (an obstacle's top is not ground the drone could rest on). A block with no
// vertex left gives a flat plane at height 0.
Plane fit_plane(const sim::World& w, int i0, int i1, int j0, int j1, bool skip_obstacles) {
  const double c = w.cell_m();
  Plane p;
  double n = 0;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      if (skip_obstacles && w.obstacle(i, j)) continue;
      p.mi += i;
      p.mj += j;
      n += 1;
    }
  if (n == 0) return p;
  p.mi /= n;
  p.mj /= n;
  double sxx = 0, sxy = 0, syy = 0, sxz = 0, syz = 0, sz = 0;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      if (skip_obstacles && w.obstacle(i, j)) continue;
      const double x = (i - p.mi) * c, y = (j - p.mj) * c, z = w.height(i, j);
      sxx += x * x;
      sxy += x * y;
      syy += y * y;
      sxz += x * z;
      syz += y * z;
      sz += z;
    }
  const double det = sxx * syy - sxy * sxy;
  if (det > 1e-18) {
    p.a = (sxz * syy - syz * sxy) / det;
    p.b = (syz * sxx - sxz * sxy) / det;
  }
  p.d = sz / n;
  return p;
}

// The truth's test of one block of height-map vertices [i0, i1] × [j0, j1]: every vertex of a
// safe class and no obstacle, and the block's vertices within the roughness limit of `plane`,
// whose tilt is within the slope limit.
struct RegionVerdict {
  bool safe = false;
  bool classes_ok = false;
  double slope_deg = 0.0;
  double roughness_m = 0.0;
  std::uint8_t dominant_class = static_cast<std::uint8_t>(SemanticClass::kUnknown);
};

RegionVerdict judge_region(const sim::World& w, int i0, int i1, int j0, int j1, const Plane& plane,
                           double tan_max, double max_roughness_m) {
  RegionVerdict v;
  bool classes_ok = true;
  int counts[kNumSemanticClasses] = {};
  double rough = 0;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const SemanticClass k = w.cls(i, j);
      if (static_cast<int>(k) < kNumSemanticClasses) ++counts[static_cast<int>(k)];
      if (!is_safe_class(k) || w.obstacle(i, j)) classes_ok = false;
      rough = std::max(rough, std::abs(w.height(i, j) - plane.at(w, i, j)));
    }
  v.classes_ok = classes_ok;
  v.slope_deg = std::atan(plane.tilt()) * 180.0 / 3.14159265358979323846;
  v.roughness_m = rough;
  v.safe = classes_ok && plane.tilt() <= tan_max && rough <= max_roughness_m;
  v.dominant_class =
      static_cast<std::uint8_t>(std::max_element(counts, counts + kNumSemanticClasses) - counts);
  return v;
}

double tan_of_deg(double deg) {
  return std::tan(deg * 3.14159265358979323846 / 180.0);
}

Simulator::PatchVerdict to_patch_verdict(const RegionVerdict& v) {
  Simulator::PatchVerdict p;
  p.safe = v.safe;
  p.classes_ok = v.classes_ok;
  p.slope_deg = v.slope_deg;
  p.roughness_m = v.roughness_m;
  return p;
}

// Height-map vertex range [k0, k1] whose coordinate lies in [lo, hi), clamped to [0, n).
void vertex_range(double lo, double hi, double origin, double step, int n, int* k0, int* k1) {
  *k0 = std::max(0, static_cast<int>(std::ceil((lo - origin) / step - 1e-6)));
  *k1 = std::min(n - 1, static_cast<int>(std::ceil((hi - origin) / step - 1e-6)) - 1);
}

// The per-cell truth's test of cell (ix, iy) of a cell_m grid: the cell's own vertices against
// the plane through the terrain vertices of the (2·pr + 1)² cells around it. Cells do not
// share vertices (half-open ranges), so an obstacle never spills into its neighbour's class
// test; the plane skips obstacle vertices. valid = false for a cell with no vertex.
RegionVerdict judge_cell_of(const sim::World& w, int ix, int iy, double cell_m, int pr,
                            double tan_max, double max_roughness_m, bool* valid) {
  const double c = w.cell_m();
  int i0, i1, j0, j1, pi0, pi1, pj0, pj1;
  vertex_range(ix * cell_m, (ix + 1) * cell_m, w.x0(), c, w.nx(), &i0, &i1);
  vertex_range(iy * cell_m, (iy + 1) * cell_m, w.y0(), c, w.ny(), &j0, &j1);
  *valid = i1 >= i0 && j1 >= j0;
  if (!*valid) return RegionVerdict{};
  vertex_range((ix - pr) * cell_m, (ix + pr + 1) * cell_m, w.x0(), c, w.nx(), &pi0, &pi1);
  vertex_range((iy - pr) * cell_m, (iy + pr + 1) * cell_m, w.y0(), c, w.ny(), &pj0, &pj1);
  const Plane plane = fit_plane(w, pi0, pi1, pj0, pj1, /*skip_obstacles=*/true);
  return judge_region(w, i0, i1, j0, j1, plane, tan_max, max_roughness_m);
}

}  // namespace

Simulator::PatchVerdict Simulator::judge_cell(int ix, int iy, double cell_m, double max_slope_deg,
                                              double max_roughness_m,
                                              int plane_radius_cells) const {
  bool valid = false;
  const RegionVerdict v = judge_cell_of(*world_, ix, iy, cell_m, std::max(0, plane_radius_cells),
                                        tan_of_deg(max_slope_deg), max_roughness_m, &valid);
  if (!valid) return PatchVerdict{};  // outside the world: unsafe
  return to_patch_verdict(v);
}

GroundTruthMap Simulator::ground_truth(double cell_m, double max_slope_deg, double max_roughness_m,
                                       int plane_radius_cells) const {
  const sim::World& w = *world_;
  GroundTruthMap m;
  m.cell_m = cell_m;
  m.max_slope_deg = max_slope_deg;
  m.max_roughness_m = max_roughness_m;
  m.plane_radius_cells = std::max(0, plane_radius_cells);
  const int pr = m.plane_radius_cells;
  const double wx0 = w.x0(), wy0 = w.y0();
  const double wx1 = wx0 + (w.nx() - 1) * w.cell_m(), wy1 = wy0 + (w.ny() - 1) * w.cell_m();
  m.ix0 = static_cast<int>(std::floor(wx0 / cell_m + 1e-9));
  m.iy0 = static_cast<int>(std::floor(wy0 / cell_m + 1e-9));
  m.cols = static_cast<int>(std::ceil(wx1 / cell_m - 1e-9)) - m.ix0;
  m.rows = static_cast<int>(std::ceil(wy1 / cell_m - 1e-9)) - m.iy0;
  m.safe.assign(static_cast<std::size_t>(m.cols) * m.rows, 0);
  m.cls.assign(m.safe.size(), static_cast<std::uint8_t>(SemanticClass::kUnknown));
  const double tan_max = tan_of_deg(max_slope_deg);
  for (int r = 0; r < m.rows; ++r) {
    const int iy = m.iy0 + m.rows - 1 - r;
    for (int col = 0; col < m.cols; ++col) {
      bool valid = false;
      const RegionVerdict v =
          judge_cell_of(w, m.ix0 + col, iy, cell_m, pr, tan_max, max_roughness_m, &valid);
      if (!valid) continue;
      const std::size_t idx = static_cast<std::size_t>(r) * m.cols + col;
      m.safe[idx] = v.safe ? 1 : 0;
      m.cls[idx] = v.dominant_class;
    }
  }
  return m;
}

Simulator::PatchVerdict Simulator::judge_patch(double x0_m, double y0_m, double x1_m, double y1_m,
                                               double max_slope_deg, double max_roughness_m) const {
  const sim::World& w = *world_;
  int i0, i1, j0, j1;
  vertex_range(x0_m, x1_m, w.x0(), w.cell_m(), w.nx(), &i0, &i1);
  vertex_range(y0_m, y1_m, w.y0(), w.cell_m(), w.ny(), &j0, &j1);
  if (i1 < i0 || j1 < j0) return PatchVerdict{};  // outside the world: unsafe
  return to_patch_verdict(judge_region(w, i0, i1, j0, j1,
                                       fit_plane(w, i0, i1, j0, j1, /*skip_obstacles=*/false),
                                       tan_of_deg(max_slope_deg), max_roughness_m));
}

Status write_ground_truth(const GroundTruthMap& m, const std::string& dir) {
  cv::Mat safe(m.rows, m.cols, CV_8UC1), cls(m.rows, m.cols, CV_8UC1);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) {
      safe.at<std::uint8_t>(r, c) = m.safe[static_cast<std::size_t>(r) * m.cols + c] ? 255 : 0;
      cls.at<std::uint8_t>(r, c) = m.cls[static_cast<std::size_t>(r) * m.cols + c];
    }
  if (!cv::imwrite(dir + "/map.png", safe) || !cv::imwrite(dir + "/classes.png", cls))
    return Status::make(StatusCode::kNotFound, "%s: cannot write map.png", dir.c_str());
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Comment("alight ground-truth landing map; format in docs/simulator.md");
  e << YAML::Key << "image" << YAML::Value << "map.png";
  e << YAML::Key << "classes_image" << YAML::Value << "classes.png";
  e << YAML::Key << "encoding" << YAML::Value << "255 safe, 0 unsafe; row 0 = largest y";
  e << YAML::Key << "cell_m" << YAML::Value << m.cell_m;
  e << YAML::Key << "ix0" << YAML::Value << m.ix0;
  e << YAML::Key << "iy0" << YAML::Value << m.iy0;
  e << YAML::Key << "cols" << YAML::Value << m.cols;
  e << YAML::Key << "rows" << YAML::Value << m.rows;
  e << YAML::Key << "origin_m" << YAML::Value << YAML::Flow << YAML::BeginSeq << m.ix0 * m.cell_m
    << m.iy0 * m.cell_m << YAML::EndSeq;
  e << YAML::Key << "max_slope_deg" << YAML::Value << m.max_slope_deg;
  e << YAML::Key << "max_roughness_m" << YAML::Value << m.max_roughness_m;
  e << YAML::Key << "plane_radius_cells" << YAML::Value << m.plane_radius_cells;
  e << YAML::Key << "safe_cells" << YAML::Value << m.count_safe();
  e << YAML::Key << "unsafe_cells" << YAML::Value << m.safe.size() - m.count_safe();
  e << YAML::EndMap;
  std::ofstream out(dir + "/map.yaml");
  out << e.c_str() << "\n";
  if (!out) return Status::make(StatusCode::kNotFound, "%s/map.yaml: cannot write", dir.c_str());
  return Status::ok();
}

Status read_ground_truth(const std::string& dir, GroundTruthMap* out) {
  const std::string yaml_path = dir + "/map.yaml";
  YAML::Node y;
  try {
    y = YAML::LoadFile(yaml_path);
  } catch (const YAML::BadFile&) {
    return Status::make(StatusCode::kNotFound, "%s: cannot open", yaml_path.c_str());
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", yaml_path.c_str(),
                        e.mark.line + 1, e.msg.c_str());
  }
  GroundTruthMap m;
  const char* keys[] = {"cell_m", "ix0", "iy0", "cols", "rows"};
  for (const char* k : keys)
    if (!y[k] || !y[k].IsScalar())
      return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s: missing", yaml_path.c_str(),
                          y.Mark().line + 1, k);
  try {
    m.cell_m = y["cell_m"].as<double>();
    m.ix0 = y["ix0"].as<int>();
    m.iy0 = y["iy0"].as<int>();
    m.cols = y["cols"].as<int>();
    m.rows = y["rows"].as<int>();
    if (y["max_slope_deg"]) m.max_slope_deg = y["max_slope_deg"].as<double>();
    if (y["max_roughness_m"]) m.max_roughness_m = y["max_roughness_m"].as<double>();
    // Maps written before the key existed fitted one plane per cell.
    m.plane_radius_cells = y["plane_radius_cells"] ? y["plane_radius_cells"].as<int>() : 0;
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", yaml_path.c_str(),
                        e.mark.line + 1, e.msg.c_str());
  }
  const cv::Mat safe = cv::imread(dir + "/map.png", cv::IMREAD_UNCHANGED);
  if (safe.empty() || safe.type() != CV_8UC1)
    return Status::make(StatusCode::kDataLoss, "%s/map.png: missing or not 8-bit grey",
                        dir.c_str());
  if (safe.cols != m.cols || safe.rows != m.rows)
    return Status::make(StatusCode::kDataLoss, "%s/map.png: %dx%d, map.yaml says %dx%d",
                        dir.c_str(), safe.cols, safe.rows, m.cols, m.rows);
  m.safe.resize(static_cast<std::size_t>(m.cols) * m.rows);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      m.safe[static_cast<std::size_t>(r) * m.cols + c] = safe.at<std::uint8_t>(r, c) ? 1 : 0;
  const cv::Mat cls = cv::imread(dir + "/classes.png", cv::IMREAD_UNCHANGED);
  if (!cls.empty() && cls.cols == m.cols && cls.rows == m.rows && cls.type() == CV_8UC1)
    m.cls.assign(cls.begin<std::uint8_t>(), cls.end<std::uint8_t>());
  *out = std::move(m);
  return Status::ok();
}

}  // namespace alight::drivers
