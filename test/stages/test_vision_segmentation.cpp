// Segmentation: class tables, the OpenCV DNN runner against the PyTorch reference, and the
// committed model's accuracy on frames the simulator renders fresh.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "alight/drivers/simulator.hpp"
#include "alight/vision/class_table.hpp"
#include "alight/vision/segmentation_metrics.hpp"
#include "alight/vision/segmentation_model.hpp"

namespace alight::vision {
namespace {

const std::string kRoot = ALIGHT_SOURCE_DIR;
const std::string kModel = kRoot + "/models/alight11_bisenetv2.onnx";
const std::string kAlight11 = kRoot + "/graphs/classes/alight11.yaml";
const std::string kAde20k = kRoot + "/graphs/classes/ade20k.yaml";

// models/README.md: the committed model's held-out mIoU (alight eval segmentation) less a
// margin for nine frames of unseen scenarios (measured on them: 71.1 %). Raise it with the model.
constexpr double kCommittedModelMinMiou = 0.78;  // card: 83.9 % held out, 81.3 % on these

SegmentationModel::Config model_config() {
  SegmentationModel::Config c;
  c.model_path = kModel;
  c.class_table_path = kAlight11;
  return c;
}

TEST(ClassTable, Alight11IsTheIdentityWithOneSafeClass) {
  ClassTable t;
  ASSERT_TRUE(ClassTable::load(kAlight11, t).is_ok());
  ASSERT_EQ(t.num_channels(), kNumSemanticClasses);
  for (int i = 0; i < kNumSemanticClasses; ++i) {
    EXPECT_EQ(static_cast<int>(t.channel_classes[i]), i);
    EXPECT_EQ(t.safe[i], i == static_cast<int>(SemanticClass::kSafeLanding)) << i;
  }
  EXPECT_FALSE(t.safe[255]);
}

TEST(ClassTable, Ade20kClustersOntoTheElevenClasses) {
  ClassTable t;
  ASSERT_TRUE(ClassTable::load(kAde20k, t).is_ok());
  ASSERT_EQ(t.num_channels(), 150);
  auto class_of = [&](const std::string& name) {
    for (int i = 0; i < t.num_channels(); ++i)
      if (t.channel_names[i] == name) return t.channel_classes[i];
    ADD_FAILURE() << name << " not in the table";
    return SemanticClass::kUnknown;
  };
  EXPECT_EQ(t.channel_names[0], "wall");
  EXPECT_EQ(t.channel_names[149], "flag");
  EXPECT_EQ(class_of("grass"), SemanticClass::kSafeLanding);
  EXPECT_EQ(class_of("runway"), SemanticClass::kSafeLanding);
  EXPECT_EQ(class_of("person"), SemanticClass::kPeopleAnimals);
  EXPECT_EQ(class_of("lake"), SemanticClass::kWater);
  EXPECT_EQ(class_of("palm"), SemanticClass::kTrees);
  EXPECT_EQ(class_of("truck"), SemanticClass::kVehicles);
  EXPECT_EQ(class_of("skyscraper"), SemanticClass::kBuildings);
  EXPECT_EQ(class_of("streetlight"), SemanticClass::kLight);
  EXPECT_EQ(class_of("mountain"), SemanticClass::kNatureObstacles);
  EXPECT_EQ(class_of("chair"), SemanticClass::kManMadeObstacles);
  EXPECT_EQ(class_of("painting"), SemanticClass::kBackground);
  EXPECT_EQ(class_of("sky"), SemanticClass::kSky);
}

TEST(ClassTable, ErrorsNameFileAndLine) {
  const auto path = std::filesystem::temp_directory_path() / "alight_bad_classes.yaml";
  {
    std::ofstream f(path);
    f << "name: bad\nclasses:\n  - {name: a, class: water}\n  - {name: b, class: lava}\n";
  }
  ClassTable t;
  const Status s = ClassTable::load(path.string(), t);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find(path.string() + ":4"), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("lava"), std::string::npos);
  std::filesystem::remove(path);
  EXPECT_EQ(ClassTable::load("/nonexistent/classes.yaml", t).code(), StatusCode::kNotFound);
}

TEST(SegmentationModel, MissingModelIsAClearError) {
  SegmentationModel m;
  auto c = model_config();
  c.model_path = "/nonexistent/model.onnx";
  const Status s = m.configure(c);
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(std::string(s.message()).find("/nonexistent/model.onnx"), std::string::npos);
  cv::Mat labels;
  EXPECT_EQ(m.segment(cv::Mat(4, 4, CV_8UC3), labels).code(), StatusCode::kFailedPrecondition);
}

TEST(SegmentationModel, ChannelCountMustMatchClassTable) {
  SegmentationModel m;
  auto c = model_config();
  c.class_table_path = kAde20k;  // 150 channels against an 11-channel network
  const Status s = m.configure(c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find("11 output channels"), std::string::npos) << s.message();
}

TEST(SegmentationModel, MatchesPythonReference) {
  const std::string dir = kRoot + "/test/data/segmentation/";
  const cv::Mat input = cv::imread(dir + "input.png", cv::IMREAD_COLOR);
  const cv::Mat expected = cv::imread(dir + "expected_labels.png", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(input.empty() || expected.empty()) << "reference pair missing in " << dir;
  SegmentationModel m;
  ASSERT_TRUE(m.configure(model_config()).is_ok());
  cv::Mat labels;
  ASSERT_TRUE(m.segment(input, labels).is_ok());
  ASSERT_EQ(labels.size(), input.size());
  ASSERT_EQ(labels.type(), CV_8UC1);
  // Float differences between OpenCV and PyTorch may flip a near-tie at a class boundary.
  const double agree = 1.0 - cv::countNonZero(labels != expected) / double(labels.total());
  EXPECT_GE(agree, 0.995);
  // The reference has more than one class, so a constant output cannot pass.
  double lo, hi;
  cv::minMaxLoc(expected, &lo, &hi);
  EXPECT_LT(lo, hi);
}

// The safe-logit bias moves pixels monotonically between the safe class and the rest: a
// positive bias only ever turns pixels safe, a negative one only ever turns them unsafe, and
// a bias beyond the scores' range decides every pixel.
TEST(SegmentationModel, SafeLogitBiasMovesTheOperatingPointMonotonically) {
  const cv::Mat input = cv::imread(kRoot + "/test/data/segmentation/input.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(input.empty());
  const auto safe_mask = [&](double bias, cv::Mat* labels) {
    SegmentationModel::Config c = model_config();
    c.safe_logit_bias = bias;
    SegmentationModel m;
    EXPECT_TRUE(m.configure(c).is_ok());
    EXPECT_TRUE(m.segment(input, *labels).is_ok());
    return *labels == static_cast<int>(SemanticClass::kSafeLanding);
  };
  cv::Mat plain, up, down, all, none;
  const cv::Mat safe0 = safe_mask(0.0, &plain), safe_up = safe_mask(1.0, &up),
                safe_down = safe_mask(-1.0, &down), safe_all = safe_mask(100.0, &all),
                safe_none = safe_mask(-100.0, &none);
  const int n0 = cv::countNonZero(safe0);
  ASSERT_GT(n0, 0);
  ASSERT_LT(n0, static_cast<int>(input.total()));
  EXPECT_GT(cv::countNonZero(safe_up), n0);
  EXPECT_LT(cv::countNonZero(safe_down), n0);
  EXPECT_EQ(cv::countNonZero(safe0 & ~safe_up), 0);    // nothing safe became unsafe
  EXPECT_EQ(cv::countNonZero(safe_down & ~safe0), 0);  // nothing unsafe became safe
  // Pixels that stay unsafe keep their class.
  EXPECT_EQ(cv::countNonZero((plain != up) & ~safe_up), 0);
  EXPECT_EQ(cv::countNonZero(safe_all), static_cast<int>(input.total()));
  EXPECT_EQ(cv::countNonZero(safe_none), 0);
}

TEST(SegmentationModel, GroundTruthModeCopiesLabels) {
  cv::Mat truth(3, 5, CV_8UC1, cv::Scalar(6)), labels;
  truth.at<std::uint8_t>(1, 2) = 3;
  ASSERT_TRUE(SegmentationModel::copy_ground_truth(truth, labels).is_ok());
  EXPECT_EQ(cv::countNonZero(labels != truth), 0);
  EXPECT_FALSE(SegmentationModel::copy_ground_truth(cv::Mat(3, 5, CV_8UC3), labels).is_ok());
}

TEST(SegmentationScore, IouAndAccuracyByHand) {
  // truth: 0 0 1 1 255; predicted: 0 1 1 1 0 → class 0: TP 1, FN 1, FP 0 → IoU 1/2, acc 1/2;
  // class 1: TP 2, FP 1 → IoU 2/3, acc 1. The 255 pixel is ignored.
  cv::Mat truth = (cv::Mat_<std::uint8_t>(1, 5) << 0, 0, 1, 1, 255);
  cv::Mat pred = (cv::Mat_<std::uint8_t>(1, 5) << 0, 1, 1, 1, 0);
  SegmentationScore s;
  ASSERT_TRUE(s.add(pred, truth).is_ok());
  EXPECT_DOUBLE_EQ(s.iou(0), 0.5);
  EXPECT_DOUBLE_EQ(s.iou(1), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.accuracy(1), 1.0);
  EXPECT_DOUBLE_EQ(s.mean_iou(), (0.5 + 2.0 / 3.0) / 2);
  EXPECT_EQ(s.pixels(), 4);
}

TEST(SegmentationModel, CommittedModelReachesItsMiouOnFreshlyRenderedFrames) {
  SegmentationModel m;
  ASSERT_TRUE(m.configure(model_config()).is_ok());
  SegmentationScore score;
  Frame frame;
  cv::Mat labels;
  // Seeds outside the training (1..150) and held-out (10001..10030) ranges.
  for (std::uint64_t seed : {40001u, 40002u, 40003u}) {
    std::unique_ptr<drivers::Simulator> sim;
    ASSERT_TRUE(drivers::Simulator::create(drivers::random_scenario(seed), &sim).is_ok());
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(sim->render(sim->num_frames() * (2 * k + 1) / 6, frame).is_ok());
      ASSERT_TRUE(m.segment(frame.rgb, labels).is_ok());
      ASSERT_TRUE(score.add(labels, frame.labels).is_ok());
    }
  }
  std::printf("fresh frames: mIoU %.2f %%, pixel accuracy %.2f %%\n", 100 * score.mean_iou(),
              100 * score.pixel_accuracy());
  EXPECT_GE(score.mean_iou(), kCommittedModelMinMiou);
}

}  // namespace
}  // namespace alight::vision
