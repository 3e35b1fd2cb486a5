// Native EuRoC/ASL replay: a synthetic mav0 folder in EuRoC's own layout (raw, distorted,
// unrectified images; sensor.yaml; ground truth of the IMU) passes the checker, is rectified
// back to the rendered pair, gives the body's poses, skips what it must and counts it, and
// replays through graphs/landing_replay.yaml into disparity, a cloud and a map.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/stages/builtin.hpp"
#include "alight/stages/map_stages.hpp"
#include "euroc_test_util.hpp"

namespace alight::drivers {
namespace {

namespace fs = std::filesystem;
using testing::EurocOptions;
using testing::EurocTruth;
using testing::TempDir;

std::string all(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& e : v) s += e + "\n";
  return s;
}

// The ideal (rendered) image seen through the rectified camera: rectified pixel x has the ray
// K_rect⁻¹ x in S_rect, R_ideal_rect of it in the ideal camera, and K_ideal of that there.
cv::Mat ideal_in_rectified(const cv::Mat& ideal, const PinholeCamera& K_ideal,
                           const PinholeCamera& K_rect, const Eigen::Matrix3d& R_ideal_rect) {
  Eigen::Matrix3d Ki, Kr;
  Ki << K_ideal.fx, 0, K_ideal.cx, 0, K_ideal.fy, K_ideal.cy, 0, 0, 1;
  Kr << K_rect.fx, 0, K_rect.cx, 0, K_rect.fy, K_rect.cy, 0, 0, 1;
  const Eigen::Matrix3d H = Ki * R_ideal_rect * Kr.inverse();
  cv::Matx33d Hcv;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Hcv(i, j) = H(i, j);
  cv::Mat out;
  cv::warpPerspective(ideal, out, Hcv, cv::Size(K_rect.width, K_rect.height),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  return out;
}

double mean_abs_diff(const cv::Mat& a, const cv::Mat& b, int margin) {
  const cv::Rect roi(margin, margin, a.cols - 2 * margin, a.rows - 2 * margin);
  cv::Mat d;
  cv::absdiff(a(roi), b(roi), d);
  return cv::mean(d)[0];
}

class Euroc : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::make_euroc(dir.str(), EurocOptions{}, &truth);
    ASSERT_TRUE(truth.sim) << "simulator";
    mav = dir.str() + "/mav0";
  }
  TempDir dir{"euroc"};
  EurocTruth truth;
  std::string mav;
};

TEST_F(Euroc, CheckPassesAndCountsWhatReplaySkips) {
  const DatasetReport r = check_dataset(dir.str());  // the folder above mav0 works too
  EXPECT_TRUE(r.ok()) << all(r.errors);
  EXPECT_EQ(r.layout, "euroc");
  EXPECT_EQ(r.frames, 12u);
  EXPECT_EQ(r.images_checked, 23u);
  EXPECT_EQ(r.frames_without_right, 1u);
  EXPECT_EQ(r.frames_outside_poses, 2u);
  EXPECT_NE(all(r.warnings).find("1 rows have no cam1 image"), std::string::npos)
      << all(r.warnings);
}

TEST_F(Euroc, RectifiesTheRawPairBackToTheRenderedOne) {
  std::unique_ptr<DatasetReader> r;
  const Status s = DatasetReader::open(mav, &r);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_EQ(r->layout(), DatasetLayout::kEuroc);
  EXPECT_TRUE(r->rectifies());
  EXPECT_EQ(r->skipped_without_right(), 1u);
  EXPECT_EQ(r->skipped_outside_poses(), 2u);
  ASSERT_EQ(r->num_frames(), 9u);
  EXPECT_FALSE(r->has_rgb());
  const RigCalibration& rig = r->calibration();
  const RigCalibration& ideal = truth.sim->calibration();
  // The rectified left camera sits where the rendered one does; its axes differ by the
  // rotation stereoRectify chose about the baseline.
  const Transform T_ideal_rect = ideal.T_B_S.inverse() * rig.T_B_S;
  EXPECT_LT(T_ideal_rect.translation().norm(), 1e-6);
  EXPECT_LT(std::abs(Eigen::AngleAxisd(T_ideal_rect.linear()).angle()), 0.05);
  EXPECT_NEAR(rig.baseline_m, ideal.baseline_m, 1e-6);
  for (double d : rig.left.distortion) EXPECT_EQ(d, 0.0);
  EXPECT_EQ(rig.rgb.fx, rig.left.fx);  // no colour camera: the left one stands in
  EXPECT_TRUE(rig.T_RGB_S.isApprox(Transform::Identity()));

  Frame f, ideal_frame;
  std::size_t k = 0;
  double worst = 0;
  for (std::size_t i = 0; i < r->num_frames(); ++i) {
    ASSERT_TRUE(r->read(i, f).is_ok());
    while (truth.stamps[k] != f.stamp_ns) ++k;
    ASSERT_TRUE(truth.sim->render(k, ideal_frame).is_ok());
    // Rows line up: each rectified image is the rendered one seen through the rectified
    // camera, to interpolation (the raw images were resampled once, the rectified twice).
    const cv::Mat want_l =
        ideal_in_rectified(ideal_frame.left, ideal.left, rig.left, T_ideal_rect.linear());
    const cv::Mat want_r =
        ideal_in_rectified(ideal_frame.right, ideal.right, rig.right, T_ideal_rect.linear());
    const double dl = mean_abs_diff(f.left, want_l, 6), dr = mean_abs_diff(f.right, want_r, 6);
    worst = std::max({worst, dl, dr});
    EXPECT_LT(dl, 2.5) << "frame " << i;
    EXPECT_LT(dr, 2.5) << "frame " << i;
    // The pose is the body's: the ground truth's IMU pose composed with imu0's T_BS.
    const Pose want = truth.sim->true_pose(k);
    EXPECT_LT((f.pose.T_W_B.matrix() - want.T_W_B.matrix()).norm(), 1e-6) << "frame " << i;
    EXPECT_TRUE(f.rgb.empty() && f.depth.empty() && f.labels.empty());
  }
  std::printf("rectified vs rendered: worst mean |difference| %.2f grey levels\n", worst);
  // Against a control: without rectification the raw images are far from the rendered view.
  const cv::Mat raw =
      cv::imread(mav + "/cam0/data/" + std::to_string(f.stamp_ns) + ".png", cv::IMREAD_GRAYSCALE);
  const cv::Mat want_l =
      ideal_in_rectified(ideal_frame.left, ideal.left, rig.left, T_ideal_rect.linear());
  EXPECT_GT(mean_abs_diff(raw, want_l, 6), 4 * mean_abs_diff(f.left, want_l, 6));
}

TEST_F(Euroc, WithoutPosesIsAnErrorUnlessAskedFor) {
  fs::remove_all(mav + "/state_groundtruth_estimate0");
  std::unique_ptr<DatasetReader> r;
  Status s = DatasetReader::open(mav, &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("state_groundtruth_estimate0/data.csv: missing"),
            std::string::npos)
      << s.message();
  EXPECT_NE(std::string(s.message()).find("poses=none"), std::string::npos) << s.message();
  const DatasetReport rep = check_dataset(mav);
  EXPECT_FALSE(rep.ok());

  DatasetReadOptions o;
  o.poses_none = true;
  s = DatasetReader::open(mav, o, &r);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_TRUE(r->poses_none());
  EXPECT_EQ(r->num_frames(), 11u);  // only the frame without cam1 is skipped
  Frame f;
  ASSERT_TRUE(r->read(3, f).is_ok());
  EXPECT_TRUE(f.pose.T_W_B.isApprox(Transform::Identity()));
  DatasetCheckOptions co;
  co.poses_none = true;
  const DatasetReport rep2 = check_dataset(mav, co);
  EXPECT_TRUE(rep2.ok()) << all(rep2.errors);
}

TEST_F(Euroc, ABadSensorYamlNamesFileLineAndField) {
  const std::string path = mav + "/cam1/sensor.yaml";
  std::stringstream ss;
  ss << std::ifstream(path).rdbuf();
  const std::string good = ss.str();
  // Line of "intrinsics:" (1-based).
  int line = 1;
  for (std::size_t i = 0; i < good.find("intrinsics:"); ++i) line += good[i] == '\n';
  std::string bad = good;
  bad.replace(bad.find("intrinsics: ["), 13, "intrinsics: [-5, ");
  std::ofstream(path) << bad;
  std::unique_ptr<DatasetReader> r;
  Status s = DatasetReader::open(mav, &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message())
                .find("cam1/sensor.yaml:" + std::to_string(line) +
                      ": intrinsics: expected 4 numbers, found 5"),
            std::string::npos)
      << s.message();
  bad = good;
  bad.replace(bad.find("radial-tangential"), 17, "equidistant");
  std::ofstream(path) << bad;
  s = DatasetReader::open(mav, &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find(": distortion_model: 'equidistant' is not supported"),
            std::string::npos)
      << s.message();
  const DatasetReport rep = check_dataset(mav);
  EXPECT_NE(all(rep.errors).find("cam1/sensor.yaml:"), std::string::npos) << all(rep.errors);
}

// graphs/landing_replay.yaml on the mav0 folder: every stage runs without an error, the
// disparity comes from the rectified pair, the cloud has points and the map has cells.
TEST_F(Euroc, ReplaysThroughTheLandingGraph) {
  const std::string src = ALIGHT_SOURCE_DIR;
  if (!fs::exists(src + "/models/alight11_bisenetv2.onnx"))
    GTEST_SKIP() << "models/alight11_bisenetv2.onnx is missing";
  engine::GraphSpec spec;
  ASSERT_TRUE(engine::load_graph_file(src + "/graphs/landing_replay.yaml", &spec).is_ok());
  for (const std::string& kv :
       {"driver.dataset=" + mav, "segment.model_path=" + src + "/models/alight11_bisenetv2.onnx",
        "segment.class_table_path=" + src + "/graphs/classes/alight11.yaml",
        "map_report.out_dir=" + dir.str() + "/out"}) {
    const Status s = engine::apply_param_override(spec, kv);
    ASSERT_TRUE(s.is_ok()) << s.message();
  }
  engine::StageRegistry registry;
  stages::register_builtin_stages(registry);
  register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  Status s = engine::Graph::build(std::move(spec), registry, &graph);
  ASSERT_TRUE(s.is_ok()) << s.message();
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.deterministic = true;
  o.quiet = true;
  s = rt.run(o);
  ASSERT_TRUE(s.is_ok()) << s.message();
  const engine::RunSummary& sum = rt.summary();
  EXPECT_EQ(sum.frames, 9u);
  for (const auto& n : sum.nodes) {
    EXPECT_EQ(n.failures, 0u) << n.name << ": " << n.first_error;
    if (n.name == "disparity" || n.name == "cloud" || n.name == "grid") {
      EXPECT_EQ(n.calls, 9u) << n.name;
    }
  }
  const auto* driver = dynamic_cast<const engine::Reporter*>(graph->find("driver")->stage.get());
  ASSERT_NE(driver, nullptr);
  EXPECT_NE(driver->report_text().find("EuRoC layout"), std::string::npos);
  EXPECT_NE(driver->report_json().find("\"skipped_without_right\": 1"), std::string::npos)
      << driver->report_json();
  const auto* map = dynamic_cast<const engine::Reporter*>(graph->find("map_report")->stage.get());
  ASSERT_NE(map, nullptr);
  EXPECT_TRUE(fs::exists(dir.str() + "/out")) << map->report_text();
  const auto* grid = dynamic_cast<const stages::GridStage*>(graph->find("grid")->stage.get());
  ASSERT_NE(grid, nullptr);
  int known = 0;
  for (int x = -50; x < 150; ++x)
    for (int y = -50; y < 150; ++y) known += grid->map().is_known(x, y);
  EXPECT_GT(known, 200) << map->report_text();
}

// The EuRoC replay is deterministic: one digest in every thread layout.
TEST_F(Euroc, ReplayDigestIsTheSameInEveryThreadLayout) {
  const std::string src = ALIGHT_SOURCE_DIR;
  std::uint64_t digest[2] = {};
  for (int single = 0; single < 2; ++single) {
    engine::GraphSpec spec;
    ASSERT_TRUE(engine::load_graph_file(src + "/graphs/landing_replay.yaml", &spec).is_ok());
    // Geometry alone: the network's threads are not part of what is compared.
    for (const std::string& kv :
         {"driver.dataset=" + mav, std::string("segment.mode=none"),
          "map_report.out_dir=" + dir.str() + "/out" + std::to_string(single)})
      ASSERT_TRUE(engine::apply_param_override(spec, kv).is_ok()) << kv;
    engine::StageRegistry registry;
    stages::register_builtin_stages(registry);
    register_driver_stages(registry);
    std::unique_ptr<engine::Graph> graph;
    ASSERT_TRUE(engine::Graph::build(std::move(spec), registry, &graph).is_ok());
    engine::Runtime rt(*graph);
    engine::RunOptions o;
    o.deterministic = true;
    o.single_thread = single == 1;
    o.quiet = true;
    ASSERT_TRUE(rt.run(o).is_ok());
    EXPECT_EQ(rt.summary().frames, 9u);
    digest[single] = rt.summary().digest;
  }
  EXPECT_NE(digest[0], 0u);
  EXPECT_EQ(digest[0], digest[1]);
}

}  // namespace
}  // namespace alight::drivers
