// PCL 1.13 and alight, kernel by kernel, in the same run, on the reference chain:
// table_scene_mug_stereo_textured.pcd, leaf 0.005 m, SOR k=20 mul 1.0, MLS r=0.015 m order 2,
// RANSAC 0.005 m / 1000 iterations. Each library's kernel gets its own previous kernel's output.
//
//   bench_pcl_reference --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//   bench_pcl_reference --chain-once=pcl      # one chain, then prints peak RSS (this binary
//   bench_pcl_reference --chain-once=alight   # links both libraries: see pcl_chain_peak.cpp
//                                             # and alight_chain_peak.cpp for separate ones)
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/sac_segmentation.h>
#include <pcl/surface/mls.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"
#include "pcl_bridge.hpp"

namespace {

using namespace alight;
using Cloud = pcl::PointCloud<pcl::PointXYZ>;

constexpr float kLeaf = 0.005f;
constexpr int kMeanK = 20;
constexpr double kRadius = 0.015, kThreshold = 0.005;

std::string input_path() {
  return std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/table_scene_mug_stereo_textured.pcd";
}

// --- PCL --------------------------------------------------------------------------------------
void pcl_voxel(const Cloud::ConstPtr& in, Cloud& out) {
  pcl::VoxelGrid<pcl::PointXYZ> vg;
  vg.setInputCloud(in);
  vg.setLeafSize(kLeaf, kLeaf, kLeaf);
  vg.filter(out);
}
void pcl_sor(const Cloud::ConstPtr& in, Cloud& out) {
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
  sor.setInputCloud(in);
  sor.setMeanK(kMeanK);
  sor.setStddevMulThresh(1.0);
  sor.filter(out);
}
void pcl_mls(const Cloud::ConstPtr& in, Cloud& out) {
  pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ> mls;
  mls.setInputCloud(in);
  mls.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  mls.setSearchRadius(kRadius);
  mls.setPolynomialOrder(2);
  mls.process(out);
}
std::size_t pcl_ransac(const Cloud::ConstPtr& in) {
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(kThreshold);
  seg.setMaxIterations(1000);
  seg.setInputCloud(in);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeff;
  seg.segment(inliers, coeff);
  return inliers.indices.size();
}

struct PclStages {
  Cloud::Ptr input, voxel, sor, mls;
  bool ok = false;
};
const PclStages& pcl_stages() {
  static PclStages s = [] {
    PclStages st;
    kernels::PointCloud raw;
    if (!std::filesystem::exists(input_path()) || !kernels::read_pcd(input_path(), raw).is_ok())
      return st;
    st.input = pcl_reference::to_pcl(raw);  // organised NaNs dropped by the voxel grid
    st.voxel = std::make_shared<Cloud>();
    st.sor = std::make_shared<Cloud>();
    st.mls = std::make_shared<Cloud>();
    pcl_voxel(st.input, *st.voxel);
    pcl_sor(st.voxel, *st.sor);
    pcl_mls(st.sor, *st.mls);
    st.ok = true;
    return st;
  }();
  return s;
}

// --- alight -----------------------------------------------------------------------------------
struct AlightChain {
  kernels::VoxelGrid voxel;
  kernels::StatisticalOutlierRemoval sor;
  kernels::MovingLeastSquares mls;
  kernels::RansacPlanes planes;
  kernels::PointCloud a, b, c;
  explicit AlightChain(std::size_t n) {
    (void)voxel.configure({.leaf_size_m = {kLeaf, kLeaf, kLeaf}}, n);
    (void)sor.configure({.mean_k = kMeanK, .stddev_mul = 1.0}, n);
    (void)mls.configure({.search_radius_m = kRadius, .polynomial_order = 2}, n);
    (void)planes.configure({.distance_threshold_m = kThreshold, .max_iterations = 1000}, n);
  }
  bool run(const kernels::PointCloud& in) {
    return voxel.run(in, a).is_ok() && sor.run(a, b).is_ok() && mls.run(b, c).is_ok() &&
           planes.run(c).is_ok();
  }
};
struct AlightStages {
  kernels::PointCloud input, voxel, sor, mls;
  bool ok = false;
};
const AlightStages& alight_stages() {
  static AlightStages s = [] {
    AlightStages st;
    if (!std::filesystem::exists(input_path()) ||
        !kernels::read_pcd(input_path(), st.input, {.positions_only = true}).is_ok())
      return st;
    AlightChain chain(st.input.size());
    if (!chain.run(st.input)) return st;
    st.voxel = chain.a;
    st.sor = chain.b;
    st.mls = chain.c;
    st.ok = true;
    return st;
  }();
  return s;
}

// --- benchmarks -------------------------------------------------------------------------------
void BM_Pcl_Voxel(benchmark::State& state) {
  const auto& s = pcl_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  Cloud out;
  for (auto _ : state) pcl_voxel(s.input, out);
  state.counters["out"] = double(out.size());
}
void BM_Pcl_Outliers(benchmark::State& state) {
  const auto& s = pcl_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  Cloud out;
  for (auto _ : state) pcl_sor(s.voxel, out);
  state.counters["in"] = double(s.voxel->size());
  state.counters["out"] = double(out.size());
}
void BM_Pcl_Mls(benchmark::State& state) {
  const auto& s = pcl_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  Cloud out;
  for (auto _ : state) pcl_mls(s.sor, out);
  state.counters["in"] = double(s.sor->size());
  state.counters["out"] = double(out.size());
}
void BM_Pcl_Planes(benchmark::State& state) {
  const auto& s = pcl_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  std::size_t inliers = 0;
  for (auto _ : state) inliers = pcl_ransac(s.mls);
  state.counters["in"] = double(s.mls->size());
  state.counters["inliers"] = double(inliers);
}
void BM_Pcl_Chain(benchmark::State& state) {
  const auto& s = pcl_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  for (auto _ : state) {
    auto a = std::make_shared<Cloud>(), b = std::make_shared<Cloud>(),
         c = std::make_shared<Cloud>();
    pcl_voxel(s.input, *a);
    pcl_sor(a, *b);
    pcl_mls(b, *c);
    benchmark::DoNotOptimize(pcl_ransac(c));
  }
}

void BM_Alight_Voxel(benchmark::State& state) {
  const auto& s = alight_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  kernels::VoxelGrid k;
  (void)k.configure({.leaf_size_m = {kLeaf, kLeaf, kLeaf}}, s.input.size());
  kernels::PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.input, out));
  state.counters["out"] = double(out.size());
}
// The same voxel grid with colour on both sides: alight averages its packed rgba, PCL's
// PointXYZRGBA grid averages r, g, b and a (downsample_all_data, its default).
struct ColourInputs {
  kernels::PointCloud alight;
  pcl::PointCloud<pcl::PointXYZRGBA>::Ptr pcl;
  bool ok = false;
};
const ColourInputs& colour_inputs() {
  static ColourInputs s = [] {
    ColourInputs c;
    if (!std::filesystem::exists(input_path()) ||
        !kernels::read_pcd(input_path(), c.alight).is_ok() || !c.alight.has_color)
      return c;
    c.pcl = pcl_reference::to_pcl_rgba(c.alight);
    c.ok = true;
    return c;
  }();
  return s;
}
void BM_Pcl_VoxelWithColour(benchmark::State& state) {
  const auto& s = colour_inputs();
  if (!s.ok) return state.SkipWithError("data missing");
  pcl::PointCloud<pcl::PointXYZRGBA> out;
  pcl::VoxelGrid<pcl::PointXYZRGBA> vg;
  vg.setInputCloud(s.pcl);
  vg.setLeafSize(kLeaf, kLeaf, kLeaf);
  for (auto _ : state) vg.filter(out);
  state.counters["out"] = double(out.size());
}
void BM_Alight_VoxelWithColour(benchmark::State& state) {
  const auto& s = colour_inputs();
  if (!s.ok) return state.SkipWithError("data missing");
  kernels::VoxelGrid k;
  (void)k.configure({.leaf_size_m = {kLeaf, kLeaf, kLeaf}}, s.alight.size());
  kernels::PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.alight, out));
  state.counters["out"] = double(out.size());
}
void BM_Alight_Outliers(benchmark::State& state) {
  const auto& s = alight_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  kernels::StatisticalOutlierRemoval k;
  (void)k.configure({.mean_k = kMeanK, .stddev_mul = 1.0}, s.voxel.size());
  kernels::PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.voxel, out));
  state.counters["in"] = double(s.voxel.size());
  state.counters["out"] = double(out.size());
}
void BM_Alight_Mls(benchmark::State& state) {
  const auto& s = alight_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  kernels::MovingLeastSquares k;
  (void)k.configure({.search_radius_m = kRadius, .polynomial_order = 2}, s.sor.size());
  kernels::PointCloud out;
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.sor, out));
  state.counters["in"] = double(s.sor.size());
  state.counters["out"] = double(out.size());
}
void BM_Alight_Planes(benchmark::State& state) {
  const auto& s = alight_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  kernels::RansacPlanes k;
  (void)k.configure({.distance_threshold_m = kThreshold, .max_iterations = 1000}, s.mls.size());
  for (auto _ : state) benchmark::DoNotOptimize(k.run(s.mls));
  state.counters["in"] = double(s.mls.size());
  state.counters["inliers"] = k.planes().empty() ? 0.0 : double(k.planes()[0].inlier_count);
}
void BM_Alight_Chain(benchmark::State& state) {
  const auto& s = alight_stages();
  if (!s.ok) return state.SkipWithError("data missing");
  AlightChain chain(s.input.size());
  for (auto _ : state) benchmark::DoNotOptimize(chain.run(s.input));
}

BENCHMARK(BM_Pcl_Voxel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_Voxel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pcl_VoxelWithColour)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_VoxelWithColour)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pcl_Outliers)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_Outliers)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pcl_Mls)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_Mls)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pcl_Planes)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_Planes)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pcl_Chain)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Alight_Chain)->Unit(benchmark::kMillisecond);

// One chain in this process, from reading the file on, then the process's peak RSS.
int chain_once(const std::string& which) {
  rusage before{};
  getrusage(RUSAGE_SELF, &before);  // libraries loaded, no data yet
  kernels::PointCloud raw;
  const auto t0 = std::chrono::steady_clock::now();
  if (!kernels::read_pcd(input_path(), raw).is_ok()) return 1;
  std::size_t result = 0;
  if (which == "pcl") {
    Cloud::Ptr in = pcl_reference::to_pcl(raw);
    raw = kernels::PointCloud{};  // both chains hold just their own input copy
    auto a = std::make_shared<Cloud>(), b = std::make_shared<Cloud>(),
         c = std::make_shared<Cloud>();
    pcl_voxel(in, *a);
    pcl_sor(a, *b);
    pcl_mls(b, *c);
    result = pcl_ransac(c);
  } else {
    AlightChain chain(raw.size());
    if (!chain.run(raw)) return 1;
    result = chain.planes.planes().empty() ? 0 : chain.planes.planes()[0].inlier_count;
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf(
      "{\"chain\": \"%s\", \"inliers\": %zu, \"ms_including_read\": %.1f, "
      "\"peak_rss_mb\": %.1f, \"rss_before_data_mb\": %.1f, \"data_peak_mb\": %.1f}\n",
      which.c_str(), result, ms, ru.ru_maxrss / 1024.0, before.ru_maxrss / 1024.0,
      (ru.ru_maxrss - before.ru_maxrss) / 1024.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strncmp(argv[i], "--chain-once=", 13) == 0) return chain_once(argv[i] + 13);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
