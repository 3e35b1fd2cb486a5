// The replay_source and recorder stages in a graph: a recorded dataset replayed through the
// prefetch thread and recorded again through the writer thread comes out bit-identical, bad
// frames are counted and skipped, and neither stage allocates in process() after warm-up.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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
  Scenario s = testing::flat_scenario(64, 48);
  s.image_noise = 2.0;
  ObstacleGenerator g;
  g.count = 6;
  g.types = {ObstacleType::kBox, ObstacleType::kCylinder};
  s.generators.push_back(g);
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

}  // namespace
}  // namespace alight::drivers
