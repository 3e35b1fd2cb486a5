// The v4l2_source stage in a graph, on FakeV4l2: a side-by-side camera split into left and
// right, two cameras paired by timestamp with a lost frame on each side, an unplugged camera
// ending the graph with the recorder's files flushed, no allocation in process(), and clear
// configuration errors. A test on a real /dev/video0 skips when there is none.
#if ALIGHT_WITH_V4L2
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/v4l2_fake.hpp"
#include "alight/drivers/v4l2_source.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

using Script = std::vector<FakeV4l2::ScriptFrame>;
using testing::TempDir;
constexpr int kW = 64, kH = 48;
constexpr TimeNs kPeriod = 33'333'000;
constexpr TimeNs kT0 = 2'000'000'000'000;
const FakeV4l2::ScriptFrame kUnplug{0, 0, false, false, true};

std::string write_rig(const TempDir& tmp) {
  RigCalibration rig;
  for (PinholeCamera* c : {&rig.left, &rig.right, &rig.rgb}) {
    c->width = kW;
    c->height = kH;
    c->fx = c->fy = 50.0;
    c->cx = (kW - 1) / 2.0;
    c->cy = (kH - 1) / 2.0;
  }
  const std::string path = tmp.str() + "/calib.yaml";
  EXPECT_TRUE(write_calibration(path, rig).is_ok());
  return path;
}

// Keeps every Frame it receives (a test sink: it may allocate).
class CollectStage final : public engine::Stage {
 public:
  struct Config {};
  static void declare(engine::ParamTable<Config>&) {}
  Status configure(const Config&) { return Status::ok(); }
  Status process(engine::Context&) override {
    const Frame& f = frame.get();
    Frame copy;
    copy.seq = f.seq;
    copy.stamp_ns = f.stamp_ns;
    copy.left = f.left.clone();
    copy.right = f.right.clone();
    copy.rgb = f.rgb.clone();
    frames.push_back(copy);
    return Status::ok();
  }
  engine::Input<Frame> frame{this, "frame"};
  std::vector<Frame> frames;
};

struct GraphRun {
  Status status;
  std::vector<Frame> frames;
  V4l2SourceStage* source = nullptr;  // valid while `graph` lives
  std::unique_ptr<engine::Graph> graph;
  engine::RunSummary summary;
};

// driver (v4l2_source on `fake`) -> sink (collect, or recorder when record_dir is set).
void run_graph(FakeV4l2& fake, const std::string& params, GraphRun* run,
               const std::string& record_dir = "") {
  const std::string sink =
      record_dir.empty() ? "{name: sink, stage: collect}"
                         : "{name: sink, stage: recorder, params: {out_dir: '" + record_dir + "'}}";
  const std::string yaml =
      "name: v4l2\nclock: realtime\nnodes:\n"
      "  - {name: driver, stage: v4l2_source, rate_hz: 0, thread: a,\n"
      "     params: {" +
      params + "}}\n  - " + sink +
      "\nedges:\n"
      "  - {from: driver.frame, to: sink.frame, capacity: 4, overflow: block}\n";
  engine::GraphSpec spec;
  run->status = engine::parse_graph(yaml, "v4l2.yaml", &spec);
  if (!run->status.is_ok()) return;
  engine::StageRegistry registry;
  register_driver_stages(registry);
  registry.add<CollectStage>("collect", "test sink");
  run->status = engine::Graph::build(std::move(spec), registry, &run->graph);
  if (!run->status.is_ok()) return;
  run->source = static_cast<V4l2SourceStage*>(run->graph->find("driver")->stage.get());
  run->source->set_device(&fake);
  engine::Runtime rt(*run->graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  o.warmup_frames = 3;
  run->status = rt.run(o);
  run->summary = rt.summary();
  if (record_dir.empty())
    run->frames = static_cast<CollectStage*>(run->graph->find("sink")->stage.get())->frames;
}

bool is_pattern(const cv::Mat& m, int seed, std::uint64_t k, int x0 = 0) {
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (m.at<std::uint8_t>(y, x) != FakeV4l2::pattern_pixel(seed, k, x0 + x, y)) return false;
  return true;
}

const engine::NodeSummary* node(const engine::RunSummary& s, const std::string& name) {
  for (const auto& n : s.nodes)
    if (n.name == name) return &n;
  return nullptr;
}

TEST(V4l2Source, SideBySideCameraIsSplitIntoLeftAndRightWithoutAllocating) {
  TempDir tmp("v4l2_sbs");
  FakeV4l2 fake;
  FakeV4l2::NodeSpec sp;
  sp.fourcc = V4L2_PIX_FMT_YUYV;
  sp.sizes = {{2 * kW, kH}};
  sp.line_padding = 32;
  sp.seed = 1;
  fake.add_node("/dev/video0", sp);
  fake.script("/dev/video0", FakeV4l2::steady(12, 40, kT0, kPeriod));
  GraphRun run;
  run_graph(fake,
            "calibration: '" + write_rig(tmp) +
                "', device: /dev/video0, format: YUYV, frames: 12, rgb_from_left: true",
            &run);
  ASSERT_TRUE(run.status.is_ok()) << run.status.message();
  ASSERT_EQ(run.frames.size(), 12u);
  for (std::size_t k = 0; k < run.frames.size(); ++k) {
    const Frame& f = run.frames[k];
    EXPECT_EQ(f.seq, k);
    EXPECT_EQ(f.stamp_ns, kT0 + static_cast<TimeNs>(k) * kPeriod);
    ASSERT_EQ(f.left.cols, kW);
    EXPECT_TRUE(is_pattern(f.left, 1, k, 0)) << k;
    EXPECT_TRUE(is_pattern(f.right, 1, k, kW)) << k;  // the image's right half
    ASSERT_EQ(f.rgb.type(), CV_8UC3);
  }
  const engine::NodeSummary* d = node(run.summary, "driver");
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->allocs_after_warmup, 0u);
  EXPECT_EQ(d->failures, 0u);
  EXPECT_EQ(run.source->stats(0).frames, 12u);
}

TEST(V4l2Source, TwoCamerasArePairedByTimestampAndUnmatchedFramesCounted) {
  TempDir tmp("v4l2_pair");
  FakeV4l2 fake;
  FakeV4l2::NodeSpec left, right;
  left.sizes = right.sizes = {{kW, kH}};
  left.seed = 1;
  right.seed = 2;
  fake.add_node("/dev/video0", left);
  fake.add_node("/dev/video1", right);
  // The right camera lost exposure 4 (its sequence skips), the left lost exposure 7; the
  // right camera's stamps run 2 ms behind (its own clock offset). The left camera is
  // unplugged after exposure 13: its last four frames are in done buffers then, lost.
  Script l, r;
  for (int i = 0; i < 14; ++i) {
    const TimeNs t = kT0 + i * kPeriod;
    if (i != 7) l.push_back({static_cast<std::uint32_t>(i), t});
    if (i != 4 && i < 10) r.push_back({static_cast<std::uint32_t>(1000 + i), t + 2'000'000});
  }
  l.push_back(kUnplug);
  fake.script("/dev/video0", l);
  fake.script("/dev/video1", r);
  GraphRun run;
  run_graph(fake,
            "calibration: '" + write_rig(tmp) +
                "', device: /dev/video0, device_right: /dev/video1, fps: 30",
            &run);
  ASSERT_TRUE(run.status.is_ok()) << run.status.message();
  // Pairs: every exposure but 4 and 7; left 4 and right 7 had no partner.
  std::vector<int> exposures;
  for (const Frame& f : run.frames) {
    const int i = static_cast<int>((f.stamp_ns - kT0 + kPeriod / 2) / kPeriod);
    exposures.push_back(i);
    // The k-th frame each camera captured: the pattern proves left and right are one exposure.
    const std::uint64_t kl = static_cast<std::uint64_t>(i < 7 ? i : i - 1);
    const std::uint64_t kr = static_cast<std::uint64_t>(i < 4 ? i : i - 1);
    EXPECT_TRUE(is_pattern(f.left, 1, kl)) << "exposure " << i;
    EXPECT_TRUE(is_pattern(f.right, 2, kr)) << "exposure " << i;
    EXPECT_EQ(f.stamp_ns, kT0 + i * kPeriod);  // the left camera's stamp
  }
  // Whether the right camera's last frames are read before the left one's unplug is seen
  // depends on the order epoll reports the two: the first six exposures are certain.
  ASSERT_GE(exposures.size(), 6u);
  EXPECT_EQ(std::vector<int>(exposures.begin(), exposures.begin() + 6),
            (std::vector<int>{0, 1, 2, 3, 5, 6}));
  EXPECT_GE(run.source->unmatched(), 2u);
  EXPECT_EQ(run.source->stats(0).dropped, 1u);  // left sequence gap at 7
  EXPECT_EQ(run.source->stats(1).dropped, 1u);  // right sequence gap at 4
  EXPECT_TRUE(run.source->disconnected());
}

TEST(V4l2Source, ExactPairCountsWithAllFramesDelivered) {
  TempDir tmp("v4l2_pair_exact");
  FakeV4l2 fake;
  FakeV4l2::NodeSpec left, right;
  left.sizes = right.sizes = {{kW, kH}};
  left.seed = 1;
  right.seed = 2;
  fake.add_node("/dev/video0", left);
  fake.add_node("/dev/video1", right);
  // The left camera is unplugged after exposure 15, so a run that pairs too few frames ends
  // (and fails below) instead of waiting for more.
  Script l, r;
  for (int i = 0; i < 16; ++i) {
    const TimeNs t = kT0 + i * kPeriod;
    if (i != 7) l.push_back({static_cast<std::uint32_t>(i), t});
    if (i != 4 && i < 12) r.push_back({static_cast<std::uint32_t>(i), t - 3'000'000});
  }
  l.push_back(kUnplug);
  fake.script("/dev/video0", l);
  fake.script("/dev/video1", r);
  GraphRun run;
  // frames: 8 stops before the unplug: exposures 0-3, 5, 6, 8, 9.
  run_graph(fake,
            "calibration: '" + write_rig(tmp) +
                "', device: /dev/video0, device_right: /dev/video1, fps: 30, frames: 8",
            &run);
  ASSERT_TRUE(run.status.is_ok()) << run.status.message();
  std::vector<int> exposures;
  for (const Frame& f : run.frames)
    exposures.push_back(static_cast<int>((f.stamp_ns - kT0 + kPeriod / 2) / kPeriod));
  EXPECT_EQ(exposures, (std::vector<int>{0, 1, 2, 3, 5, 6, 8, 9}));
  EXPECT_EQ(run.source->unmatched(), 2u);    // left 4, right 7
  EXPECT_FALSE(run.source->disconnected());  // it stopped at frames: 8
}

TEST(V4l2Source, UnpluggedCameraEndsTheGraphWithTheRecordingFlushed) {
  TempDir tmp("v4l2_unplug");
  FakeV4l2 fake;
  FakeV4l2::NodeSpec sp;
  sp.sizes = {{2 * kW, kH}};
  fake.add_node("/dev/video0", sp);
  Script s = FakeV4l2::steady(9, 0, kT0, kPeriod);
  s.push_back(kUnplug);
  fake.script("/dev/video0", s);
  GraphRun run;
  const std::string out = tmp.str() + "/rec";
  run_graph(fake, "calibration: '" + write_rig(tmp) + "', device: /dev/video0, buffers: 2", &run,
            out);
  ASSERT_TRUE(run.status.is_ok()) << run.status.message();
  EXPECT_TRUE(run.source->disconnected());
  // With two buffers the last two frames are in done buffers when the camera goes.
  EXPECT_EQ(run.source->stats(0).frames, 7u);
  std::ifstream csv(out + "/cam0/data.csv");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) rows += !line.empty() && line[0] != '#';
  EXPECT_EQ(rows, 7);
  EXPECT_NE(run.source->report_text().find("disconnected"), std::string::npos)
      << run.source->report_text();
  EXPECT_EQ(fake.open_count("/dev/video0"), 0);
}

TEST(V4l2Source, ConfigurationErrorsNameTheFileOrDevice) {
  TempDir tmp("v4l2_errors");
  const std::string calib = write_rig(tmp);
  FakeV4l2 fake;
  FakeV4l2::NodeSpec sp;
  sp.sizes = {{kW, kH}};  // one camera's size, not side by side
  fake.add_node("/dev/video0", sp);
  GraphRun run;
  run_graph(fake, "calibration: '" + calib + "', device: /dev/video0", &run);
  ASSERT_FALSE(run.status.is_ok());
  EXPECT_NE(std::string(run.status.message()).find("/dev/video0"), std::string::npos)
      << run.status.message();
  GraphRun missing_calib;
  run_graph(fake, "device: /dev/video0", &missing_calib);
  EXPECT_NE(std::string(missing_calib.status.message()).find("calibration"), std::string::npos)
      << missing_calib.status.message();
  GraphRun bad_size;
  run_graph(fake, "calibration: '" + calib + "', width: 100", &bad_size);
  EXPECT_NE(std::string(bad_size.status.message()).find("calib.yaml"), std::string::npos)
      << bad_size.status.message();
}

TEST(V4l2Source, RealCameraIfPresent) {
  const std::vector<std::string> paths = v4l2_device_paths();
  bool capture = false;
  for (const auto& p : paths)
    capture = capture || query_v4l2_device(linux_v4l2_device(), p).capture;
  if (!capture) GTEST_SKIP() << "no V4L2 capture device on this machine";
  const V4l2DeviceInfo info = query_v4l2_device(linux_v4l2_device(), paths[0]);
  EXPECT_FALSE(info.driver.empty());
}

}  // namespace
}  // namespace alight::drivers
#endif  // ALIGHT_WITH_V4L2
