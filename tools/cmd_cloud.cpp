// `alight cloud voxel|outliers|mls|planes|chain`: run the point-cloud kernels on a PCD file.
//
//   alight cloud chain --in table.pcd --out /tmp/o.pcd --leaf-size-m 0.005 --json
//
// Flags mirror the kernels' Config fields. `chain` runs voxel → outliers → mls → planes and
// reports each kernel's wall time and its input and output point counts; its output, like that
// of `planes`, is the plane inliers with the plane index in the label field.
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"
#include "cli.hpp"
#include "command.hpp"

namespace alight::tools {
namespace {

using namespace alight::kernels;

struct Options {
  std::string in, out, encoding = "binary_compressed";
  bool json = false, parallel = false;
  double leaf_size_m = 0.1;
  int min_points_per_voxel = 1;
  int mean_k = 50;
  double stddev_mul = 1.0;
  double search_radius_m = 0.03;
  int polynomial_order = 2;
  bool compute_normals = false;
  double distance_threshold_m = 0.05;
  int max_iterations = 1000;
  double probability = 0.99;
  int max_planes = 1;
  int min_inliers = 3;
  std::int64_t seed = 12345;
  bool use_axis = false;
  double axis_eps_deg = 15.0;
};

struct StepReport {
  const char* name;
  double ms;
  std::size_t in, out;
};

void add_common(Args& a, Options& o) {
  a.option("--in", "IN.pcd", "input cloud (PCD: ascii, binary or binary_compressed)", &o.in);
  a.option("--out", "OUT.pcd", "output cloud (.pcd, or .ply for viewers)", &o.out);
  a.option("--encoding", "ENC", "PCD encoding of --out: ascii, binary, binary_compressed",
           &o.encoding);
  a.flag("--use-parallel", "use the oneTBB parallel paths", &o.parallel);
  a.flag("--json", "print figures as JSON", &o.json);
}
void add_voxel(Args& a, Options& o) {
  a.option("--leaf-size-m", "M", "voxel edge on every axis, metres", &o.leaf_size_m);
  a.option("--min-points-per-voxel", "N", "drop voxels with fewer points", &o.min_points_per_voxel);
}
void add_outliers(Args& a, Options& o) {
  a.option("--mean-k", "K", "neighbours averaged per point", &o.mean_k);
  a.option("--stddev-mul", "X", "threshold = mean + X * stddev", &o.stddev_mul);
}
void add_mls(Args& a, Options& o) {
  a.option("--search-radius-m", "M", "MLS neighbourhood radius, metres", &o.search_radius_m);
  a.option("--polynomial-order", "N", "0..2 (0 and 1: plane only)", &o.polynomial_order);
  a.flag("--compute-normals", "also write normals and curvature", &o.compute_normals);
}
void add_planes(Args& a, Options& o) {
  a.option("--distance-threshold-m", "M", "RANSAC inlier distance, metres",
           &o.distance_threshold_m);
  a.option("--max-iterations", "N", "RANSAC hypotheses per plane", &o.max_iterations);
  a.option("--probability", "P", "adaptive stop probability", &o.probability);
  a.option("--max-planes", "N", "planes extracted one after another", &o.max_planes);
  a.option("--min-inliers", "N", "smaller planes end the extraction", &o.min_inliers);
  a.option("--seed", "S", "RNG seed", &o.seed);
  a.flag("--use-axis", "accept only planes whose normal is within --axis-eps-deg of +-z",
         &o.use_axis);
  a.option("--axis-eps-deg", "DEG", "max normal tilt from z with --use-axis", &o.axis_eps_deg);
}

int fail(const Status& s) {
  std::fprintf(stderr, "alight cloud: %s: %s\n", to_string(s.code()), s.message());
  return 1;
}

int run(const std::string& mode, int argc, char** argv) {
  Options o;
  const bool all = mode == "chain";
  Args a("alight cloud " + mode, all ? "Run voxel -> outliers -> mls -> planes and time each."
                                     : "Run one point-cloud kernel on a PCD file.");
  add_common(a, o);
  if (all || mode == "voxel") add_voxel(a, o);
  if (all || mode == "outliers") add_outliers(a, o);
  if (all || mode == "mls") add_mls(a, o);
  if (all || mode == "planes") add_planes(a, o);
  if (int rc = a.parse(argc, argv); rc >= 0) return rc;
  if (o.in.empty()) {
    std::fprintf(stderr, "alight cloud %s: --in is required (see --help)\n", mode.c_str());
    return 2;
  }
  PcdEncoding enc;
  if (o.encoding == "ascii")
    enc = PcdEncoding::kAscii;
  else if (o.encoding == "binary")
    enc = PcdEncoding::kBinary;
  else if (o.encoding == "binary_compressed")
    enc = PcdEncoding::kBinaryCompressed;
  else {
    std::fprintf(stderr, "alight cloud: --encoding: unknown '%s'\n", o.encoding.c_str());
    return 2;
  }

  using Clock = std::chrono::steady_clock;
  PointCloud cloud;
  const auto t_read = Clock::now();
  if (Status s = read_pcd(o.in, cloud); !s) return fail(s);
  const double read_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_read).count();
  const std::size_t n = cloud.size();

  VoxelGrid voxel;
  StatisticalOutlierRemoval sor;
  MovingLeastSquares mls;
  RansacPlanes planes;
  const float leaf = static_cast<float>(o.leaf_size_m);
  if (Status s = voxel.configure({.leaf_size_m = {leaf, leaf, leaf},
                                  .min_points_per_voxel = o.min_points_per_voxel,
                                  .use_parallel = o.parallel},
                                 n);
      !s)
    return fail(s);
  if (Status s = sor.configure(
          {.mean_k = o.mean_k, .stddev_mul = o.stddev_mul, .use_parallel = o.parallel}, n);
      !s)
    return fail(s);
  if (Status s = mls.configure({.search_radius_m = o.search_radius_m,
                                .polynomial_order = o.polynomial_order,
                                .compute_normals = o.compute_normals,
                                .use_parallel = o.parallel},
                               n);
      !s)
    return fail(s);
  if (Status s = planes.configure({.distance_threshold_m = o.distance_threshold_m,
                                   .max_iterations = o.max_iterations,
                                   .probability = o.probability,
                                   .max_planes = o.max_planes,
                                   .min_inliers = o.min_inliers,
                                   .seed = static_cast<std::uint64_t>(o.seed),
                                   .use_axis = o.use_axis,
                                   .axis_eps_deg = o.axis_eps_deg,
                                   .use_parallel = o.parallel},
                                  n);
      !s)
    return fail(s);

  std::vector<StepReport> steps;
  PointCloud a_buf, b_buf;
  const PointCloud* current = &cloud;
  auto timed = [&](const char* name, auto&& fn, PointCloud& out) -> Status {
    const std::size_t in_count = current->size();
    const auto t0 = Clock::now();
    Status s = fn(*current, out);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    steps.push_back({name, ms, in_count, out.size()});
    current = &out;
    return s;
  };
  if (all || mode == "voxel") {
    if (Status s = timed(
            "voxel", [&](const PointCloud& i, PointCloud& r) { return voxel.run(i, r); }, a_buf);
        !s)
      return fail(s);
  }
  if (all || mode == "outliers") {
    PointCloud& dst = current == &a_buf ? b_buf : a_buf;
    if (Status s = timed(
            "outliers", [&](const PointCloud& i, PointCloud& r) { return sor.run(i, r); }, dst);
        !s)
      return fail(s);
  }
  if (all || mode == "mls") {
    PointCloud& dst = current == &a_buf ? b_buf : a_buf;
    if (Status s = timed(
            "mls", [&](const PointCloud& i, PointCloud& r) { return mls.run(i, r); }, dst);
        !s)
      return fail(s);
  }
  PointCloud plane_points;
  if (all || mode == "planes") {
    const PointCloud* src = current;
    if (Status s = timed(
            "planes",
            [&](const PointCloud& i, PointCloud& r) {
              ALIGHT_RETURN_IF_ERROR(planes.run(i));
              r.copy_layout_from(i);
              r.has_normals = i.has_normals;
              r.has_label = true;
              r.clear();
              for (std::size_t p = 0; p < i.size(); ++p) {
                const int plane = planes.assignment()[p];
                if (plane < 0) continue;
                r.push_back(i.x[p], i.y[p], i.z[p]);
                if (r.has_color) r.rgba.back() = i.rgba[p];
                r.label.back() = static_cast<std::uint32_t>(plane);
                if (r.has_normals) {
                  r.normal_x.back() = i.normal_x[p];
                  r.normal_y.back() = i.normal_y[p];
                  r.normal_z.back() = i.normal_z[p];
                  r.curvature.back() = i.curvature[p];
                }
              }
              return Status::ok();
            },
            plane_points);
        !s)
      return fail(s);
    (void)src;
  }
  if (!o.out.empty()) {
    const bool ply = o.out.size() > 4 && o.out.substr(o.out.size() - 4) == ".ply";
    Status s = ply ? write_ply(o.out, *current) : write_pcd(o.out, *current, enc);
    if (!s) return fail(s);
  }
  double total = 0;
  for (auto& st : steps) total += st.ms;
  if (o.json) {
    std::printf("{\"input\": \"%s\", \"points\": %zu, \"finite_points\": %zu, \"read_ms\": %.3f,\n",
                o.in.c_str(), n, cloud.count_finite(), read_ms);
    std::printf(" \"steps\": [");
    for (std::size_t i = 0; i < steps.size(); ++i)
      std::printf("%s\n  {\"kernel\": \"%s\", \"ms\": %.3f, \"in\": %zu, \"out\": %zu}",
                  i ? "," : "", steps[i].name, steps[i].ms, steps[i].in, steps[i].out);
    std::printf("],\n \"total_ms\": %.3f", total);
    if (all || mode == "planes") {
      std::printf(",\n \"planes\": [");
      for (std::size_t i = 0; i < planes.planes().size(); ++i) {
        const Plane& p = planes.planes()[i];
        std::printf(
            "%s\n  {\"normal\": [%.6f, %.6f, %.6f], \"d\": %.6f, \"inliers\": %zu, "
            "\"model_inliers\": %zu, \"iterations\": %d, \"slope_deg\": %.3f, \"rms_m\": %.6f}",
            i ? "," : "", p.normal.x(), p.normal.y(), p.normal.z(), p.d, p.inlier_count,
            p.model_inlier_count, p.iterations, p.slope_rad * 57.29577951308232, p.rms_distance_m);
      }
      std::printf("]");
    }
    std::printf("}\n");
  } else {
    std::printf("%s: %zu points (%zu finite), read in %.1f ms\n", o.in.c_str(), n,
                cloud.count_finite(), read_ms);
    for (auto& st : steps)
      std::printf("  %-9s %9.3f ms  %8zu -> %8zu points\n", st.name, st.ms, st.in, st.out);
    std::printf("  %-9s %9.3f ms\n", "total", total);
    if (all || mode == "planes")
      for (const Plane& p : planes.planes())
        std::printf("  plane n=(%.4f, %.4f, %.4f) d=%.4f inliers=%zu slope=%.2f deg\n",
                    p.normal.x(), p.normal.y(), p.normal.z(), p.d, p.inlier_count,
                    p.slope_rad * 57.29577951308232);
  }
  return 0;
}

int cloud_main(int argc, char** argv) {
  const char* usage =
      "usage: alight cloud voxel|outliers|mls|planes|chain --in IN.pcd [--out OUT.pcd] "
      "[params] [--json]\n(see `alight cloud MODE --help` for each mode's parameters)\n";
  if (argc < 2) {
    std::fputs(usage, stderr);
    return 2;
  }
  const std::string mode = argv[1];
  if (mode == "--help" || mode == "-h") {
    std::fputs(usage, stdout);
    return 0;
  }
  if (mode != "voxel" && mode != "outliers" && mode != "mls" && mode != "planes" &&
      mode != "chain") {
    std::fprintf(stderr, "alight cloud: unknown mode '%s'\n%s", mode.c_str(), usage);
    return 2;
  }
  return run(mode, argc - 1, argv + 1);
}

}  // namespace

ALIGHT_COMMAND("cloud", "point-cloud kernels on PCD files: voxel, outliers, mls, planes, chain",
               cloud_main);

}  // namespace alight::tools
