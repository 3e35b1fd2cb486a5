// PCL-free benchmarks of the point-cloud kernels (medians via --benchmark_repetitions).
//
//   build-kernels/bench/kernels/bench_kernels_cloud --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true
//
// Table*: the reference run on table_scene_mug_stereo_textured.pcd (leaf 0.005 m, SOR k=20
// mul 1, MLS r=0.015 m order 2, RANSAC 0.005 m / 1000 iterations), each kernel fed the previous
// kernel's output. Frame*: a synthetic 640x480 stereo frame of safe ground seen from 6 m at the
// paper's 0.1 m leaf (SOR k=20, MLS r=0.3 m, RANSAC 0.05 m).
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"

namespace {

using namespace alight::kernels;

struct ChainParams {
  float leaf_m;
  int mean_k;
  double mls_radius_m;
  double plane_threshold_m;
};

struct Stages {
  PointCloud input, voxel, sor, mls;
  bool ok = false;
};

void run_chain(const PointCloud& in, const ChainParams& p, bool parallel, Stages& s) {
  VoxelGrid vg;
  StatisticalOutlierRemoval sor;
  MovingLeastSquares mls;
  (void)vg.configure({.leaf_size_m = {p.leaf_m, p.leaf_m, p.leaf_m}, .use_parallel = parallel},
                     in.size());
  (void)sor.configure({.mean_k = p.mean_k, .stddev_mul = 1.0, .use_parallel = parallel}, in.size());
  (void)mls.configure(
      {.search_radius_m = p.mls_radius_m, .polynomial_order = 2, .use_parallel = parallel},
      in.size());
  s.ok = vg.run(in, s.voxel).is_ok() && sor.run(s.voxel, s.sor).is_ok() &&
         mls.run(s.sor, s.mls).is_ok();
}

// A 640x480 stereo frame of flat ground: camera 6 m up, pitched 60° down, fx = 450 px, depth
// noise growing with z² as stereo noise does (0.25 px disparity, 0.12 m baseline), 20 m range.
PointCloud synthetic_frame() {
  PointCloud c;
  c.reserve(640 * 480);
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  const double fx = 450, cx = 320, cy = 240, h = 6.0, pitch = 60.0 * M_PI / 180.0;
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const double rx = (u - cx) / fx, ry = (v - cy) / fx;
      // camera ray in world (z up): forward tilted down by pitch
      const double dz = -std::sin(pitch) - ry * std::cos(pitch);
      const double dy = std::cos(pitch) - ry * std::sin(pitch);
      if (dz >= -1e-3) continue;
      const double t = h / -dz;
      if (t > 20.0) continue;  // beyond the stereo range limit
      const double z_cam = t;  // ray depth along the optical axis, roughly
      const double sigma = z_cam * z_cam * 0.25 / (fx * 0.12);
      const double tt = t + sigma * g(rng);
      c.push_back(static_cast<float>(rx * tt), static_cast<float>(dy * tt),
                  static_cast<float>(h + dz * tt));
    }
  c.width = 640;
  c.height = 1;
  return c;
}

const ChainParams kTable{0.005f, 20, 0.015, 0.005};
const ChainParams kFrame{0.1f, 20, 0.3, 0.05};

const Stages& table_stages() {
  static Stages s = [] {
    Stages st;
    const std::string path =
        std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/table_scene_mug_stereo_textured.pcd";
    if (!std::filesystem::exists(path) || !read_pcd(path, st.input).is_ok()) return st;
    run_chain(st.input, kTable, false, st);
    return st;
  }();
  return s;
}

const Stages& frame_stages() {
  static Stages s = [] {
    Stages st;
    st.input = synthetic_frame();
    run_chain(st.input, kFrame, false, st);
    return st;
  }();
  return s;
}

template <const Stages& (*Get)(), const ChainParams* P>
void BM_Voxel(benchmark::State& state) {
  const Stages& s = Get();
  if (!s.ok) return state.SkipWithError("data missing");
  VoxelGrid k;
  (void)k.configure(
      {.leaf_size_m = {P->leaf_m, P->leaf_m, P->leaf_m}, .use_parallel = state.range(0) != 0},
      s.input.size());
  PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.input, out));
  state.counters["in"] = double(s.input.size());
  state.counters["out"] = double(out.size());
}

template <const Stages& (*Get)(), const ChainParams* P>
void BM_Outliers(benchmark::State& state) {
  const Stages& s = Get();
  if (!s.ok) return state.SkipWithError("data missing");
  StatisticalOutlierRemoval k;
  (void)k.configure({.mean_k = P->mean_k, .stddev_mul = 1.0, .use_parallel = state.range(0) != 0},
                    s.voxel.size());
  PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.voxel, out));
  state.counters["in"] = double(s.voxel.size());
  state.counters["out"] = double(out.size());
}

template <const Stages& (*Get)(), const ChainParams* P>
void BM_Mls(benchmark::State& state) {
  const Stages& s = Get();
  if (!s.ok) return state.SkipWithError("data missing");
  MovingLeastSquares k;
  (void)k.configure({.search_radius_m = P->mls_radius_m,
                     .polynomial_order = 2,
                     .use_parallel = state.range(0) != 0},
                    s.sor.size());
  PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.sor, out));
  state.counters["in"] = double(s.sor.size());
  state.counters["out"] = double(out.size());
}

template <const Stages& (*Get)(), const ChainParams* P>
void BM_Planes(benchmark::State& state) {
  const Stages& s = Get();
  if (!s.ok) return state.SkipWithError("data missing");
  RansacPlanes k;
  (void)k.configure({.distance_threshold_m = P->plane_threshold_m,
                     .max_iterations = 1000,
                     .use_parallel = state.range(0) != 0},
                    s.mls.size());
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.mls));
  state.counters["in"] = double(s.mls.size());
  state.counters["inliers"] = k.planes().empty() ? 0.0 : double(k.planes()[0].inlier_count);
}

template <const Stages& (*Get)(), const ChainParams* P>
void BM_Chain(benchmark::State& state) {
  const Stages& s = Get();
  if (!s.ok) return state.SkipWithError("data missing");
  const bool par = state.range(0) != 0;
  const std::size_t n = s.input.size();
  VoxelGrid vg;
  StatisticalOutlierRemoval sor;
  MovingLeastSquares mls;
  RansacPlanes rp;
  (void)vg.configure({.leaf_size_m = {P->leaf_m, P->leaf_m, P->leaf_m}, .use_parallel = par}, n);
  (void)sor.configure({.mean_k = P->mean_k, .stddev_mul = 1.0, .use_parallel = par}, n);
  (void)mls.configure(
      {.search_radius_m = P->mls_radius_m, .polynomial_order = 2, .use_parallel = par}, n);
  (void)rp.configure(
      {.distance_threshold_m = P->plane_threshold_m, .max_iterations = 1000, .use_parallel = par},
      n);
  PointCloud a, b, c;
  for (auto _ : state) {
    benchmark::DoNotOptimize(vg.run(s.input, a));
    benchmark::DoNotOptimize(sor.run(a, b));
    benchmark::DoNotOptimize(mls.run(b, c));
    benchmark::DoNotOptimize(rp.run(c));
  }
  state.counters["in"] = double(n);
  state.counters["out"] = double(c.size());
}

#define ALIGHT_CLOUD_BENCH(fn, get, params, label)                                          \
  BENCHMARK_TEMPLATE(fn, get, params)->Name(#label)->Arg(0)->Unit(benchmark::kMillisecond); \
  BENCHMARK_TEMPLATE(fn, get, params)->Name(#label "_tbb")->Arg(1)->Unit(benchmark::kMillisecond)

ALIGHT_CLOUD_BENCH(BM_Voxel, table_stages, &kTable, Table / Voxel);
ALIGHT_CLOUD_BENCH(BM_Outliers, table_stages, &kTable, Table / Outliers);
ALIGHT_CLOUD_BENCH(BM_Mls, table_stages, &kTable, Table / Mls);
ALIGHT_CLOUD_BENCH(BM_Planes, table_stages, &kTable, Table / Planes);
ALIGHT_CLOUD_BENCH(BM_Chain, table_stages, &kTable, Table / Chain);
ALIGHT_CLOUD_BENCH(BM_Voxel, frame_stages, &kFrame, Frame / Voxel);
ALIGHT_CLOUD_BENCH(BM_Outliers, frame_stages, &kFrame, Frame / Outliers);
ALIGHT_CLOUD_BENCH(BM_Mls, frame_stages, &kFrame, Frame / Mls);
ALIGHT_CLOUD_BENCH(BM_Planes, frame_stages, &kFrame, Frame / Planes);
ALIGHT_CLOUD_BENCH(BM_Chain, frame_stages, &kFrame, Frame / Chain);

}  // namespace

BENCHMARK_MAIN();
