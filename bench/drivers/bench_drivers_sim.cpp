// Simulator and dataset speed: frames/s at 640x480 on one core (left, right, RGB, depth and
// labels per frame), world build time, and dataset write/read per frame.
//
//   build-sim/bench/drivers/bench_drivers_sim --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include <unistd.h>
#include <filesystem>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/simulator.hpp"

namespace {

using namespace alight;
using namespace alight::drivers;

Scenario load(const char* name) {
  Scenario s;
  const std::string path = std::string(ALIGHT_SOURCE_DIR) + "/graphs/scenarios/" + name;
  if (!load_scenario(path, &s)) std::abort();
  return s;
}

// Arg 1 (ref:1) renders with the reference caster (a full hierarchical march per pixel, the
// renderer before the per-tile height bounds), as the anchor for the speed-up.
void render_bench(benchmark::State& state, const Scenario& s) {
  std::unique_ptr<Simulator> sim;
  if (!Simulator::create(s, &sim)) {
    state.SkipWithError("cannot create the simulator");
    return;
  }
  sim->set_reference_caster(state.range(0) != 0);
  Frame f;
  std::size_t i = 0;
  for (auto _ : state) {
    (void)sim->render(i, f);
    benchmark::DoNotOptimize(f.left.data);
    i = (i + 7) % sim->num_frames();
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_RenderHallDown(benchmark::State& state) {
  render_bench(state, load("hall_high_density_low.yaml"));
}
BENCHMARK(BM_RenderHallDown)->ArgName("ref")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_RenderHallMedium(benchmark::State& state) {
  render_bench(state, load("hall_medium_density_medium_1.yaml"));
}
BENCHMARK(BM_RenderHallMedium)->ArgName("ref")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_RenderOutdoorTilted45(benchmark::State& state) {
  render_bench(state, load("outdoor_field.yaml"));
}
BENCHMARK(BM_RenderOutdoorTilted45)->ArgName("ref")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_RenderRandom(benchmark::State& state) {
  render_bench(state, random_scenario(static_cast<std::uint64_t>(state.range(1))));
}
BENCHMARK(BM_RenderRandom)
    ->ArgNames({"ref", "seed"})
    ->ArgsProduct({{0, 1}, {1, 2}})
    ->Unit(benchmark::kMillisecond);

void BM_CreateHall(benchmark::State& state) {
  const Scenario s = load("hall_high_density_low.yaml");
  for (auto _ : state) {
    std::unique_ptr<Simulator> sim;
    (void)Simulator::create(s, &sim);
    benchmark::DoNotOptimize(sim.get());
  }
}
BENCHMARK(BM_CreateHall)->Unit(benchmark::kMillisecond);

// Writing one frame (5 PNGs, compression 1) and reading it back.
void BM_DatasetWriteRead(benchmark::State& state) {
  const Scenario s = load("hall_high_density_low.yaml");
  std::unique_ptr<Simulator> sim;
  if (!Simulator::create(s, &sim)) std::abort();
  Frame f, g;
  (void)sim->render(0, f);
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("alight_bench_ds_" + std::to_string(::getpid())))
          .string();
  std::filesystem::remove_all(dir);
  std::unique_ptr<DatasetWriter> w;
  if (!DatasetWriter::open(dir, sim->calibration(), {}, &w)) std::abort();
  Pose p = f.pose;
  const bool read = state.range(0) != 0;
  TimeNs t = 1;
  if (read) {
    p.stamp_ns = t;
    f.stamp_ns = t;
    (void)w->write_pose(p);
    (void)w->write_frame(f);
    (void)w->close();
  }
  std::unique_ptr<DatasetReader> r;
  if (read && !DatasetReader::open(dir, &r)) std::abort();
  for (auto _ : state) {
    if (read) {
      (void)r->read(0, g);
      benchmark::DoNotOptimize(g.left.data);
    } else {
      f.stamp_ns = ++t;
      (void)w->write_frame(f);
    }
  }
  w.reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_DatasetWriteRead)->ArgName("read")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
