// The replay_source and recorder stages in a graph: a recorded dataset replayed through the
// prefetch thread and recorded again through the writer thread comes out bit-identical, bad
// frames are counted and skipped, and neither stage allocates in process() after warm-up;
// sim_source's take-off and final hovers.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../../drivers/driver_internal.hpp"
#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

constexpr int kFrames = 14;

void record_input(const std::string& dir) {
  const Scenario s = testing::recording_scenario();
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  std::unique_ptr<DatasetWriter> w;
  ASSERT_TRUE(DatasetWriter::open(dir, sim->calibration(), {}, &w).is_ok());
  Frame f;
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_TRUE(sim->render(static_cast<std::size_t>(i), f).is_ok());
    ASSERT_TRUE(w->write_frame(f).is_ok());
    ASSERT_TRUE(w->write_pose(f.pose).is_ok());
  }
  ASSERT_TRUE(w->close().is_ok());
}

struct ReplayRun {
  engine::RunSummary summary;
  std::uint64_t bad_frames = 0, recorded = 0, dropped = 0;
};

// replay_source -> recorder, deterministic, allocation counting from frame 3 on.
ReplayRun replay_and_record(const std::string& in, const std::string& out, bool single_thread,
                            int ring = 2) {
  const std::string yaml =
      "name: replay_record\nclock: replay\nnodes:\n"
      "  - {name: driver, stage: replay_source, rate_hz: 100, thread: a,\n"
      "     params: {dataset: '" +
      in +
      "', prefetch: 3}}\n"
      "  - {name: rec, stage: recorder, thread: b,\n"
      "     params: {out_dir: '" +
      out + "', ring: " + std::to_string(ring) +
      "}}\n"
      "edges:\n"
      "  - {from: driver.frame, to: rec.frame, capacity: 2, overflow: block}\n";
  ReplayRun run;
  engine::GraphSpec spec;
  Status s = engine::parse_graph(yaml, "replay_record.yaml", &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  engine::StageRegistry registry;
  register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  s = engine::Graph::build(std::move(spec), registry, &graph);
  EXPECT_TRUE(s.is_ok()) << s.message();
  if (!graph) return run;
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.single_thread = single_thread;
  o.quiet = true;
  o.warmup_frames = 3;
  s = rt.run(o);
  EXPECT_TRUE(s.is_ok()) << s.message();
  run.summary = rt.summary();
  run.bad_frames =
      static_cast<ReplaySourceStage*>(graph->find("driver")->stage.get())->bad_frames();
  auto* rec = static_cast<RecorderStage*>(graph->find("rec")->stage.get());
  run.recorded = rec->recorded_frames();
  run.dropped = rec->dropped_frames();
  return run;
}

// Every frame of `b` equals frame skip(i) of `a`, byte for byte.
void expect_same_frames(const std::string& a, const std::string& b, int skipped_index) {
  std::unique_ptr<DatasetReader> ra, rb;
  ASSERT_TRUE(DatasetReader::open(a, &ra).is_ok());
  ASSERT_TRUE(DatasetReader::open(b, &rb).is_ok());
  const std::size_t expected = ra->num_frames() - (skipped_index >= 0 ? 1 : 0);
  ASSERT_EQ(rb->num_frames(), expected);
  Frame fa, fb;
  std::size_t ia = 0;
  for (std::size_t ib = 0; ib < rb->num_frames(); ++ib, ++ia) {
    if (static_cast<int>(ia) == skipped_index) ++ia;
    ASSERT_TRUE(ra->read(ia, fa).is_ok());
    ASSERT_TRUE(rb->read(ib, fb).is_ok());
    EXPECT_EQ(fa.stamp_ns, fb.stamp_ns) << ib;
    EXPECT_TRUE(testing::same_bytes(fa.left, fb.left)) << ib;
    EXPECT_TRUE(testing::same_bytes(fa.right, fb.right)) << ib;
    EXPECT_TRUE(testing::same_bytes(fa.rgb, fb.rgb)) << ib;
    EXPECT_TRUE(testing::same_bytes(fa.depth, fb.depth)) << ib;
    EXPECT_TRUE(testing::same_bytes(fa.labels, fb.labels)) << ib;
    EXPECT_TRUE(fa.pose.T_W_B.isApprox(fb.pose.T_W_B, 1e-12)) << ib;
  }
}

const engine::NodeSummary* node(const engine::RunSummary& s, const std::string& name) {
  for (const auto& n : s.nodes)
    if (n.name == name) return &n;
  return nullptr;
}

TEST(DriverStages, ReplayThenRecordIsBitIdenticalAndAllocationFree) {
  TempDir tmp("replay_record");
  const std::string in = tmp.str() + "/in";
  record_input(in);
  for (const bool single_thread : {false, true}) {
    const std::string out = tmp.str() + (single_thread ? "/out1" : "/out2");
    const ReplayRun run = replay_and_record(in, out, single_thread);
    EXPECT_EQ(run.summary.frames, static_cast<std::uint64_t>(kFrames));
    EXPECT_EQ(run.bad_frames, 0u);
    EXPECT_EQ(run.recorded, static_cast<std::uint64_t>(kFrames));
    EXPECT_EQ(run.dropped, 0u);  // deterministic: the recorder waits for the writer
    expect_same_frames(in, out, -1);
    // The engine counts heap allocations inside each process() once a sink saw frame 3.
    ASSERT_TRUE(run.summary.alloc_counted) << "test_drivers must link alight_alloc_counter";
    ASSERT_TRUE(run.summary.warmed_up);
    for (const char* name : {"driver", "rec"}) {
      const engine::NodeSummary* n = node(run.summary, name);
      ASSERT_NE(n, nullptr) << name;
      EXPECT_GE(n->calls, static_cast<std::uint64_t>(kFrames)) << name;
      EXPECT_EQ(n->failures, 0u) << name << ": " << n->first_error;
      EXPECT_EQ(n->allocs_after_warmup, 0u) << name << " allocates in process()";
    }
  }
}

TEST(DriverStages, ACorruptFrameIsCountedAndSkipped) {
  TempDir tmp("replay_corrupt");
  const std::string in = tmp.str() + "/in";
  record_input(in);
  // Frame 5's left image becomes garbage.
  std::vector<fs::path> lefts;
  for (const auto& e : fs::directory_iterator(in + "/cam0/data")) lefts.push_back(e.path());
  std::sort(lefts.begin(), lefts.end());
  ASSERT_EQ(lefts.size(), static_cast<std::size_t>(kFrames));
  std::ofstream(lefts[5], std::ios::binary | std::ios::trunc) << "not a png at all";
  const std::string out = tmp.str() + "/out";
  const ReplayRun run = replay_and_record(in, out, false);
  EXPECT_EQ(run.bad_frames, 1u);
  EXPECT_EQ(run.summary.frames, static_cast<std::uint64_t>(kFrames - 1));
  EXPECT_EQ(run.recorded, static_cast<std::uint64_t>(kFrames - 1));
  const engine::NodeSummary* n = node(run.summary, "driver");
  ASSERT_NE(n, nullptr);
  EXPECT_EQ(n->failures, 0u);
  expect_same_frames(in, out, 5);
}

TEST(DriverStages, RecorderFlushesEveryQueuedFrameOnStop) {
  // A ring of one slot and a graph that runs far ahead of PNG encoding: in deterministic mode
  // the recorder waits rather than drops, and stop() drains the writer before closing.
  TempDir tmp("record_flush");
  const std::string in = tmp.str() + "/in";
  record_input(in);
  const ReplayRun run = replay_and_record(in, tmp.str() + "/out", false, 1);
  EXPECT_EQ(run.dropped, 0u);
  EXPECT_EQ(run.recorded, static_cast<std::uint64_t>(kFrames));
  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(tmp.str() + "/out", &r).is_ok());
  EXPECT_EQ(r->num_frames(), static_cast<std::size_t>(kFrames));
  EXPECT_TRUE(r->issues().empty());
}

// sim_source's hovers: hover_start_s and hover_end_s add frames that repeat the path's first
// and last pose, one camera period apart, around the unchanged path.
TEST(DriverStages, SimSourceHoversAtBothEndsOfThePath) {
  TempDir tmp("sim_hover");
  const std::string scenario = tmp.str() + "/s.yaml";
  {
    std::ofstream f(scenario);
    f << "name: hover\nseed: 3\nworld: {size_m: [6, 4]}\n"
         "rig: {width: 64, height: 48, stereo: {fx: 50, fy: 50, cx: 31.5, cy: 23.5},\n"
         "      rgb: {width: 64, height: 48, fx: 50, fy: 50, cx: 31.5, cy: 23.5}}\n"
         "path: {type: waypoints, points: [[1, 2, 2], [4, 2, 2]], speed_mps: 1.5,\n"
         "       camera_rate_hz: 4}\n";
  }
  Scenario sc;
  ASSERT_TRUE(load_scenario(scenario, &sc).is_ok());
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(sc, &sim).is_ok());
  const std::size_t path_frames = sim->num_frames();
  ASSERT_GE(path_frames, 3u);

  const std::string out = tmp.str() + "/out";
  const std::string yaml =
      "name: hover\nclock: replay\nnodes:\n"
      "  - {name: driver, stage: sim_source, rate_hz: 100, thread: a,\n"
      "     params: {scenario: '" +
      scenario +
      "', hover_start_s: 0.5, hover_end_s: 0.75}}\n"
      "  - {name: rec, stage: recorder, thread: b, params: {out_dir: '" +
      out +
      "'}}\n"
      "edges:\n"
      "  - {from: driver.frame, to: rec.frame, capacity: 2, overflow: block}\n";
  engine::GraphSpec spec;
  ASSERT_TRUE(engine::parse_graph(yaml, "hover.yaml", &spec).is_ok());
  engine::StageRegistry registry;
  register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  const Status built = engine::Graph::build(std::move(spec), registry, &graph);
  ASSERT_TRUE(built.is_ok()) << built.message();
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  ASSERT_TRUE(rt.run(o).is_ok());

  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(out, &r).is_ok());
  const std::size_t start = 2, end = 3;  // 0.5 s and 0.75 s at 4 Hz
  ASSERT_EQ(r->num_frames(), start + path_frames + end);
  const TimeNs period = 250'000'000;
  for (std::size_t i = 1; i < r->num_frames(); ++i)
    EXPECT_GT(r->frame_stamp_ns(i), r->frame_stamp_ns(i - 1)) << i;
  // The path keeps its own spacing, delayed by the start hover.
  for (std::size_t k = 0; k < path_frames; ++k)
    EXPECT_EQ(r->frame_stamp_ns(start + k), sim->frame_stamp_ns(k) + start * period) << k;
  EXPECT_EQ(r->frame_stamp_ns(0), sim->frame_stamp_ns(0));
  EXPECT_EQ(r->frame_stamp_ns(start + path_frames + end - 1),
            sim->frame_stamp_ns(path_frames - 1) + (start + end) * period);
  // Hover frames see what the first and last path frames see (depth has no sensor noise; the
  // dataset stores it in whole millimetres).
  Frame first, last, f;
  ASSERT_TRUE(sim->render(0, first).is_ok());
  ASSERT_TRUE(sim->render(path_frames - 1, last).is_ok());
  for (std::size_t i = 0; i < r->num_frames(); ++i) {
    const bool hover_start = i < start, hover_end = i >= start + path_frames;
    if (!hover_start && !hover_end) continue;
    ASSERT_TRUE(r->read(i, f).is_ok());
    const Frame& ref = hover_start ? first : last;
    EXPECT_LE(cv::norm(f.depth, ref.depth, cv::NORM_INF), 0.5e-3 + 1e-6) << i;
    EXPECT_TRUE(testing::same_bytes(f.labels, ref.labels)) << i;
  }
  // A path frame in the middle differs from both ends (the drone moved).
  ASSERT_TRUE(r->read(start + path_frames / 2, f).is_ok());
  EXPECT_GT(cv::norm(f.depth, first.depth, cv::NORM_INF), 0.05);
}

// The simulator's truth follows the grid it scores: other cells and limits give the truth of
// that definition of safe, cell for cell what ground_truth() computes.
TEST(DriverStages, SimulatorTruthIsRemadeInTheGridsCellsAndLimits) {
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(testing::recording_scenario(), &sim).is_ok());
  const std::shared_ptr<TruthMap> base = simulator_truth(*sim, 1);
  ASSERT_TRUE(base && base->remake);
  EXPECT_DOUBLE_EQ(base->cell_m, 0.1);
  const std::shared_ptr<const TruthMap> fine = base->remake(0.05, 10.0, 0.03);
  ASSERT_TRUE(fine);
  EXPECT_DOUBLE_EQ(fine->cell_m, 0.05);
  EXPECT_DOUBLE_EQ(fine->max_slope_deg, 10.0);
  EXPECT_DOUBLE_EQ(fine->max_roughness_m, 0.03);
  EXPECT_NEAR(fine->cols, 2 * base->cols, 2);
  const GroundTruthMap ref = sim->ground_truth(0.05, 10.0, 0.03, 1);
  ASSERT_EQ(fine->safe.size(), ref.safe.size());
  EXPECT_TRUE(fine->safe == ref.safe);
  ASSERT_TRUE(fine->patch_safe);
  EXPECT_TRUE(fine->remake);
}

}  // namespace
}  // namespace alight::drivers
