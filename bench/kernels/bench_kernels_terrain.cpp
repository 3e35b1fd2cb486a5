// The terrain veto, one map update: binning a frame's raw stereo points into per-cell heights
// (the veto stage), fusing them into the grid and re-judging the touched cells' terrain
// (GridMap::fuse_heights), then the incremental assessment and the best-site query.
//
// The scene is a floor with 20 cm boxes every 1.5 m, seen by a down-looking camera (640 × 480,
// fx 430, stride 2: 76 800 points, σ_z of a 5 cm baseline) at `altitude` metres, flying 5 cm
// per frame along x over 64 frames, then back. Each point carries the stereo noise its depth
// gives it. Counters: bin_us (HeightBinner::run), fuse_us (update + fuse_heights: semantic
// and terrain layers), assess_us (Assessor::apply + best), cells (height samples per frame),
// map_update_us = fuse_us + assess_us (what the map thread spends per frame).
//
//   ./build/bench/kernels/bench_kernels_terrain --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/height_binner.hpp"

namespace {

using namespace alight::kernels;

constexpr int kWidth = 640, kHeight = 480, kStride = 2;
constexpr double kFx = 430.0, kBaseline = 0.05, kSigmaD = 0.25;

double scene_height(double x, double y) {
  const double bx = std::fmod(x + 100.0, 1.5), by = std::fmod(y + 100.0, 1.5);
  return bx < 0.3 && by < 0.3 ? 0.2 : 0.0;
}

struct Scene {
  std::vector<PointCloud> frames;  // points in S, one cloud per frame
  std::vector<std::vector<float>> sigma;
  std::vector<Eigen::Isometry3d> T_W_S;
};

std::unique_ptr<Scene> make_scene(double altitude) {
  auto s = std::make_unique<Scene>();
  std::mt19937 rng(7);
  std::normal_distribution<float> unit(0.0f, 1.0f);
  for (int f = 0; f < 64; ++f) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();  // looking down
    T.translation() = Eigen::Vector3d(0.05 * f, 0.0, altitude);
    PointCloud c;
    std::vector<float> sig;
    for (int v = 0; v < kHeight; v += kStride)
      for (int u = 0; u < kWidth; u += kStride) {
        const double rx = (u - kWidth / 2.0) / kFx, ry = (v - kHeight / 2.0) / kFx;
        // Ray from the camera down to the floor, then to the box top where there is one.
        double z = altitude;
        const double wx = T.translation().x() + rx * z, wy = -ry * z;
        z = altitude - scene_height(wx, wy);
        const float sigma_z = static_cast<float>(z * z * kSigmaD / (kFx * kBaseline));
        const float zn = static_cast<float>(z) + sigma_z * unit(rng);
        c.x.push_back(static_cast<float>(rx) * zn);
        c.y.push_back(static_cast<float>(ry) * zn);
        c.z.push_back(zn);
        sig.push_back(sigma_z);
      }
    c.width = static_cast<std::uint32_t>(c.x.size());
    s->frames.push_back(std::move(c));
    s->sigma.push_back(std::move(sig));
    s->T_W_S.push_back(T);
  }
  return s;
}

void BM_TerrainMapUpdate(benchmark::State& state) {
  const double altitude = state.range(0) / 10.0;
  const auto scene = make_scene(altitude);
  GridMap grid;
  GridMap::Config gc;
  gc.terrain.enabled = true;
  gc.max_tiles = 256;
  if (!grid.configure(gc)) std::abort();
  Assessor assessor;
  if (!assessor.configure(&grid, Assessor::Config{})) std::abort();
  HeightBinner binner;
  if (!binner.configure(HeightBinnerConfig{})) std::abort();
  std::vector<HeightSample> samples(1 << 16);
  std::vector<float> safe_xy;
  GridDelta delta;
  HeightBinnerStats stats;
  using Clock = std::chrono::steady_clock;
  double bin_s = 0, fuse_s = 0, assess_s = 0, cells = 0;
  std::size_t f = 0;
  for (auto _ : state) {
    // 0..63 then back: the map keeps being revisited, as in a survey.
    const std::size_t k = f % 128 < 64 ? f % 128 : 127 - f % 128;
    ++f;
    std::int32_t n = 0;
    const auto t0 = Clock::now();
    (void)binner.run(scene->frames[k], scene->sigma[k].data(), scene->T_W_S[k], samples.data(),
                     static_cast<std::int32_t>(samples.size()), &n, &stats);
    const auto t1 = Clock::now();
    // Semantic evidence: one safe point per sampled cell (the planes stage's output is of this
    // order after the voxel grid).
    safe_xy.clear();
    for (std::int32_t i = 0; i < n; ++i) {
      safe_xy.push_back(static_cast<float>((samples[i].x + 0.5) * 0.1));
      safe_xy.push_back(static_cast<float>((samples[i].y + 0.5) * 0.1));
    }
    const auto t2 = Clock::now();
    (void)grid.update(safe_xy.data(), n, nullptr, 0, &delta);
    (void)grid.fuse_heights(samples.data(), n, &delta);
    const auto t3 = Clock::now();
    assessor.apply(delta);
    const auto site = assessor.best(scene->T_W_S[k].translation());
    const auto t4 = Clock::now();
    benchmark::DoNotOptimize(site);
    bin_s += std::chrono::duration<double>(t1 - t0).count();
    fuse_s += std::chrono::duration<double>(t3 - t2).count();
    assess_s += std::chrono::duration<double>(t4 - t3).count();
    cells += n;
  }
  const double iters = static_cast<double>(state.iterations());
  state.counters["bin_us"] = 1e6 * bin_s / iters;
  state.counters["fuse_us"] = 1e6 * fuse_s / iters;
  state.counters["assess_us"] = 1e6 * assess_s / iters;
  state.counters["map_update_us"] = 1e6 * (fuse_s + assess_s) / iters;
  state.counters["cells"] = cells / iters;
}

}  // namespace

// Altitude in decimetres: 1.5 m, 2.5 m, 4 m.
BENCHMARK(BM_TerrainMapUpdate)->Arg(15)->Arg(25)->Arg(40)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
