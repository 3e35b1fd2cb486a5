// StereoCloud on a 640×480 frame, one core: a tilted ground plane seen by a rig whose RGB
// camera is offset and rotated, half of the labels safe.
//   build-vision/bench/stages/bench_stages_vision_cloud --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <vector>

#include "alight/kernels/stereo_cloud.hpp"

namespace {

using namespace alight;
using namespace alight::kernels;

struct Fixture {
  RectifiedStereo stereo;
  PinholeCamera rgb;
  std::vector<std::int16_t> disparity_q4;
  std::vector<float> disparity_px;
  std::vector<std::uint8_t> labels;
  LabelledPoints safe, unsafe;
  StereoCloud cloud;

  explicit Fixture(int stride) {
    stereo.width = 640;
    stereo.height = 480;
    stereo.fx = stereo.fy = 430;
    stereo.cx = 319.5;
    stereo.cy = 239.5;
    stereo.baseline_m = 0.095;
    stereo.R_S_rect = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
    rgb.width = 640;
    rgb.height = 480;
    rgb.fx = rgb.fy = 500;
    Transform T_RGB_S = Transform::Identity();
    T_RGB_S.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()).toRotationMatrix();
    T_RGB_S.translation() << 0.03, 0.01, 0.0;
    StereoCloudConfig config;
    config.pixel_stride = stride;
    if (!cloud.configure(config, stereo, rgb, T_RGB_S).is_ok()) std::abort();
    disparity_q4.resize(640 * 480);
    disparity_px.resize(640 * 480);
    labels.resize(640 * 480);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        // Ground plane below a camera looking 45° down: disparity grows with v; a few holes.
        const float d = 4.0f + 0.08f * v + ((u * 7 + v * 13) % 97 == 0 ? -100.0f : 0.0f);
        disparity_q4[v * 640 + u] = static_cast<std::int16_t>(d * 16);
        disparity_px[v * 640 + u] = d;
        labels[v * 640 + u] = (u / 40 + v / 40) % 2 ? 6 : 3;
      }
    safe.reserve(640 * 480);
    unsafe.reserve(640 * 480);
  }
};

void BM_StereoCloudQ4(benchmark::State& state) {
  Fixture f(static_cast<int>(state.range(0)));
  const ImageView<std::int16_t> disparity{f.disparity_q4.data(), 640, 480, 640 * 2};
  const ImageView<std::uint8_t> labels{f.labels.data(), 640, 480, 640};
  StereoCloudStats stats;
  for (auto _ : state) {
    if (!f.cloud.process(disparity, labels, f.safe, f.unsafe, stats).is_ok()) std::abort();
    benchmark::DoNotOptimize(f.safe.x.data());
  }
  state.counters["safe"] = static_cast<double>(stats.safe);
  state.counters["unsafe"] = static_cast<double>(stats.unsafe);
  state.SetItemsProcessed(state.iterations() * stats.pixels_visited);
}
BENCHMARK(BM_StereoCloudQ4)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_StereoCloudFloat(benchmark::State& state) {
  Fixture f(1);
  const ImageView<float> disparity{f.disparity_px.data(), 640, 480, 640 * 4};
  const ImageView<std::uint8_t> labels{f.labels.data(), 640, 480, 640};
  StereoCloudStats stats;
  for (auto _ : state) {
    if (!f.cloud.process(disparity, labels, f.safe, f.unsafe, stats).is_ok()) std::abort();
    benchmark::DoNotOptimize(f.safe.x.data());
  }
  state.SetItemsProcessed(state.iterations() * stats.pixels_visited);
}
BENCHMARK(BM_StereoCloudFloat)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
