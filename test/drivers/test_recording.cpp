// Recording from any source: the recorder writes what a source gives it (the simulator's five
// streams, or a stereo-only source's two) in alight's layout, and the recording replays bit
// for bit; a source without odometry records without poses, and its replay needs poses=none.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "euroc_test_util.hpp"

namespace alight::drivers {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

// source -> recorder, deterministic; returns the recorder's count of frames written.
std::uint64_t record(const std::string& source_node, const std::string& recorder_params) {
  const std::string yaml =
      "name: record\nclock: replay\nnodes:\n  - " + source_node +
      "\n  - {name: rec, stage: recorder, thread: b, params: {" + recorder_params +
      "}}\n"
      "edges:\n"
      "  - {from: driver.frame, to: rec.frame, capacity: 2, overflow: block}\n";
  engine::GraphSpec spec;
  Status s = engine::parse_graph(yaml, "record.yaml", &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  engine::StageRegistry registry;
  register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  s = engine::Graph::build(std::move(spec), registry, &graph);
  EXPECT_TRUE(s.is_ok()) << s.message();
  if (!graph) return 0;
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  s = rt.run(o);
  EXPECT_TRUE(s.is_ok()) << s.message();
  for (const auto& n : rt.summary().nodes) EXPECT_EQ(n.failures, 0u) << n.name << n.first_error;
  return static_cast<RecorderStage*>(graph->find("rec")->stage.get())->recorded_frames();
}

TEST(Recording, SimSourceRecordsAndReplaysBitForBit) {
  TempDir tmp("record_sim");
  const std::string scenario = tmp.str() + "/s.yaml";
  std::ofstream(scenario)
      << "name: rec\nseed: 5\nworld: {size_m: [6, 4]}\n"
         "obstacles:\n  - {type: box, center: [2.5, 2]}\n"
         "rig: {width: 64, height: 48, stereo: {fx: 50, fy: 50, cx: 31.5, cy: 23.5},\n"
         "      rgb: {width: 64, height: 48, fx: 52, fy: 52, cx: 32, cy: 23}}\n"
         "path: {type: waypoints, points: [[1, 2, 2], [3, 2, 2]], speed_mps: 1.5,\n"
         "       camera_rate_hz: 5}\n";
  Scenario sc;
  ASSERT_TRUE(load_scenario(scenario, &sc).is_ok());
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(sc, &sim).is_ok());
  const std::string out = tmp.str() + "/out";
  const std::uint64_t n =
      record("{name: driver, stage: sim_source, rate_hz: 100, thread: a, params: {scenario: '" +
                 scenario + "'}}",
             "out_dir: '" + out + "', depth_format: tiff_float");
  ASSERT_EQ(n, sim->num_frames());
  EXPECT_TRUE(check_dataset(out).ok());
  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(out, &r).is_ok());
  ASSERT_EQ(r->num_frames(), sim->num_frames());
  Frame want, got;
  for (std::size_t i = 0; i < r->num_frames(); ++i) {
    ASSERT_TRUE(sim->render(i, want).is_ok());
    ASSERT_TRUE(r->read(i, got).is_ok());
    EXPECT_EQ(got.stamp_ns, want.stamp_ns) << i;
    EXPECT_TRUE(testing::same_bytes(got.left, want.left)) << i;
    EXPECT_TRUE(testing::same_bytes(got.right, want.right)) << i;
    EXPECT_TRUE(testing::same_bytes(got.rgb, want.rgb)) << i;
    EXPECT_TRUE(testing::same_bytes(got.depth, want.depth)) << i;
    EXPECT_TRUE(testing::same_bytes(got.labels, want.labels)) << i;
    EXPECT_TRUE(got.pose.T_W_B.isApprox(want.pose.T_W_B, 1e-12)) << i;
  }
  const RigCalibration& a = r->calibration();
  const RigCalibration& b = sim->calibration();
  EXPECT_EQ(a.left.fx, b.left.fx);
  EXPECT_EQ(a.rgb.fx, b.rgb.fx);
  EXPECT_EQ(a.baseline_m, b.baseline_m);
  EXPECT_TRUE(a.T_B_S.isApprox(b.T_B_S, 1e-15));
}

// A stereo-only source (here the EuRoC replay: no RGB, depth or labels): the recording holds
// cam0, cam1, the rectified rig and the poses, and replays the same bytes.
TEST(Recording, AStereoOnlySourceRecordsItsTwoStreams) {
  TempDir tmp("record_stereo");
  testing::EurocTruth truth;
  testing::EurocOptions eo;
  eo.frames = 6;
  testing::make_euroc(tmp.str(), eo, &truth);
  ASSERT_TRUE(truth.sim);
  const std::string mav = tmp.str() + "/mav0", out = tmp.str() + "/out";
  const std::uint64_t n =
      record("{name: driver, stage: replay_source, rate_hz: 100, thread: a, params: {dataset: '" +
                 mav + "'}}",
             "out_dir: '" + out + "'");
  std::unique_ptr<DatasetReader> src, rec;
  ASSERT_TRUE(DatasetReader::open(mav, &src).is_ok());
  ASSERT_EQ(n, src->num_frames());
  const DatasetReport rep = check_dataset(out);
  EXPECT_TRUE(rep.ok()) << (rep.errors.empty() ? "" : rep.errors[0]);
  EXPECT_EQ(rep.layout, "alight");
  ASSERT_TRUE(DatasetReader::open(out, &rec).is_ok());
  EXPECT_FALSE(rec->rectifies());  // recorded rectified
  EXPECT_FALSE(rec->has_rgb() || rec->has_depth() || rec->has_labels());
  ASSERT_EQ(rec->num_frames(), src->num_frames());
  EXPECT_EQ(rec->calibration().left.fx, src->calibration().left.fx);
  EXPECT_EQ(rec->calibration().baseline_m, src->calibration().baseline_m);
  EXPECT_TRUE(rec->calibration().T_B_S.isApprox(src->calibration().T_B_S, 1e-15));
  Frame a, b;
  for (std::size_t i = 0; i < rec->num_frames(); ++i) {
    ASSERT_TRUE(src->read(i, a).is_ok());
    ASSERT_TRUE(rec->read(i, b).is_ok());
    EXPECT_EQ(a.stamp_ns, b.stamp_ns);
    EXPECT_TRUE(testing::same_bytes(a.left, b.left)) << i;
    EXPECT_TRUE(testing::same_bytes(a.right, b.right)) << i;
    EXPECT_TRUE(b.rgb.empty() && b.depth.empty() && b.labels.empty());
    EXPECT_TRUE(a.pose.T_W_B.isApprox(b.pose.T_W_B, 1e-12)) << i;
  }
}

// A source without odometry records with poses: none; its replay is refused until the user
// says the rig did not move.
TEST(Recording, WithoutPosesTheReplayNeedsPosesNone) {
  TempDir tmp("record_noposes");
  testing::EurocOptions eo;
  eo.frames = 4;
  eo.write_truth = false;
  testing::EurocTruth truth;
  testing::make_euroc(tmp.str(), eo, &truth);
  ASSERT_TRUE(truth.sim);
  const std::string out = tmp.str() + "/out";
  const std::uint64_t n =
      record("{name: driver, stage: replay_source, rate_hz: 100, thread: a, params: {dataset: '" +
                 tmp.str() + "/mav0', poses: none}}",
             "out_dir: '" + out + "', poses: none");
  EXPECT_EQ(n, 4u);
  EXPECT_FALSE(fs::exists(out + "/pose/data.csv"));
  std::unique_ptr<DatasetReader> r;
  const Status s = DatasetReader::open(out, &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("pose/data.csv: missing"), std::string::npos)
      << s.message();
  DatasetReadOptions o;
  o.poses_none = true;
  ASSERT_TRUE(DatasetReader::open(out, o, &r).is_ok());
  EXPECT_EQ(r->num_frames(), 4u);
}

}  // namespace
}  // namespace alight::drivers
