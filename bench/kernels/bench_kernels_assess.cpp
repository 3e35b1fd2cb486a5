// Landing map: one frame's update (grid + incremental assessment + best-site query) against
// the total map size, 10^4 … 10^8 cells (10^8 cells = 1 km² at 0.1 m).
//
// The map is pre-filled safe with 0.5 % isolated unsafe cells (so J_un is not trivially the
// cap and ~88 % of patches are candidates), then fully assessed. Each iteration is one frame:
// a 4 m × 3 m footprint (1200 points, one per cell, 30 % unsafe) at one of 64 positions spread
// over the map; odd passes over the 64 swap safe and unsafe, so most cells change every frame
// (the worst case for the delta).
// Counters: update_us (GridMap::update), assess_us (Assessor::apply), best_us (best()),
// changed (cells changed per frame), map_MB (grid + assessor memory in use).
//
//   ./build-map/bench/kernels/bench_kernels_assess --benchmark_min_time=0.5
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "alight/kernels/assess.hpp"
#include "alight/kernels/grid_map.hpp"

namespace {

using alight::kernels::Assessor;
using alight::kernels::GridDelta;
using alight::kernels::GridMap;

struct World {
  std::int64_t cells = 0;
  int side = 0;
  GridMap grid;
  Assessor assessor;
  struct FramePoints {
    std::vector<float> safe, unsafe;
    Eigen::Vector3d drone;
  };
  std::vector<FramePoints> frames;
};

std::unique_ptr<World> g_world;

World& world_for(std::int64_t cells) {
  if (g_world && g_world->cells == cells) return *g_world;
  g_world.reset();  // free the previous size first
  auto w = std::make_unique<World>();
  w->cells = cells;
  w->side = static_cast<int>(std::lround(std::sqrt(static_cast<double>(cells))));
  const int tiles_side = (w->side + GridMap::kTileSide - 1) / GridMap::kTileSide;
  GridMap::Config gc;
  gc.max_tiles = tiles_side * tiles_side + 16;
  gc.max_points_per_frame = 4096;
  if (!w->grid.configure(gc)) std::abort();
  const std::int16_t safe = w->grid.clamp_max_q(), unsafe = w->grid.clamp_min_q();
  for (int y = 0; y < w->side; ++y)
    for (int x = 0; x < w->side; ++x) {
      const std::uint32_t hsh =
          static_cast<std::uint32_t>(x) * 73856093u ^ static_cast<std::uint32_t>(y) * 19349663u;
      (void)w->grid.set_cell(x, y, (hsh % 200u) == 0 ? unsafe : safe, 0);
    }
  if (!w->assessor.configure(&w->grid, Assessor::Config{})) std::abort();
  w->assessor.recompute_all();

  std::mt19937 rng(42);
  const double extent_m = w->side * 0.1;
  std::uniform_real_distribution<double> pos(2.0, std::max(2.0, extent_m - 2.0));
  std::bernoulli_distribution is_unsafe(0.3);
  for (int f = 0; f < 64; ++f) {
    World::FramePoints fp;
    const double cx = pos(rng), cy = pos(rng);
    fp.drone = Eigen::Vector3d(cx, cy, 3.0);
    for (int j = 0; j < 30; ++j)
      for (int i = 0; i < 40; ++i) {
        const float x = static_cast<float>(cx - 2.0 + 0.1 * i + 0.05);
        const float y = static_cast<float>(cy - 1.5 + 0.1 * j + 0.05);
        auto& dst = is_unsafe(rng) ? fp.unsafe : fp.safe;
        dst.push_back(x);
        dst.push_back(y);
      }
    w->frames.push_back(std::move(fp));
  }
  g_world = std::move(w);
  return *g_world;
}

void BM_LandingMapFrame(benchmark::State& state) {
  World& w = world_for(state.range(0));
  GridDelta delta;
  using Clock = std::chrono::steady_clock;
  double update_s = 0, assess_s = 0, best_s = 0, changed = 0;
  std::size_t f = 0;
  for (auto _ : state) {
    // Odd passes over the frame list swap safe and unsafe, so the cells keep changing.
    const World::FramePoints& fp = w.frames[f % w.frames.size()];
    const bool swap = (f++ / w.frames.size()) % 2 == 1;
    const std::vector<float>& s = swap ? fp.unsafe : fp.safe;
    const std::vector<float>& u = swap ? fp.safe : fp.unsafe;
    const auto t0 = Clock::now();
    (void)w.grid.update(s.data(), static_cast<std::int32_t>(s.size() / 2), u.data(),
                        static_cast<std::int32_t>(u.size() / 2), &delta);
    const auto t1 = Clock::now();
    w.assessor.apply(delta);
    const auto t2 = Clock::now();
    const auto site = w.assessor.best(fp.drone);
    const auto t3 = Clock::now();
    benchmark::DoNotOptimize(site);
    update_s += std::chrono::duration<double>(t1 - t0).count();
    assess_s += std::chrono::duration<double>(t2 - t1).count();
    best_s += std::chrono::duration<double>(t3 - t2).count();
    changed += delta.changed_cells;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["update_us"] = 1e6 * update_s / n;
  state.counters["assess_us"] = 1e6 * assess_s / n;
  state.counters["best_us"] = 1e6 * best_s / n;
  state.counters["changed"] = changed / n;
  state.counters["refused"] = static_cast<double>(w.grid.points_refused());
  state.counters["dropped"] = static_cast<double>(w.grid.points_dropped());
  state.counters["map_MB"] = w.grid.num_tiles() * 6.0 * GridMap::kTileCells / 1e6;
}

}  // namespace

BENCHMARK(BM_LandingMapFrame)
    ->Arg(10'000)
    ->Arg(100'000)
    ->Arg(1'000'000)
    ->Arg(10'000'000)
    ->Arg(100'000'000)
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
