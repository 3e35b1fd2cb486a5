// Dataset format: record -> read round trip, and the checker on broken folders.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "alight/drivers/dataset.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

// Renders `frames` frames of the flat scenario (with a few obstacles) into dir.
void record(const std::string& dir, int frames, DepthFormat depth,
            std::unique_ptr<Simulator>* sim_out) {
  const Scenario s = testing::recording_scenario();
  std::unique_ptr<Simulator> sim;
  ASSERT_TRUE(Simulator::create(s, &sim).is_ok());
  DatasetWriter::Config wc;
  wc.depth_format = depth;
  std::unique_ptr<DatasetWriter> w;
  ASSERT_TRUE(DatasetWriter::open(dir, sim->calibration(), wc, &w).is_ok());
  const TimeNs last = sim->frame_stamp_ns(frames - 1);
  for (const Pose& p : sim->odometry())
    if (p.stamp_ns <= last) {
      ASSERT_TRUE(w->write_pose(p).is_ok());
    }
  Frame f;
  for (int i = 0; i < frames; ++i) {
    ASSERT_TRUE(sim->render(i, f).is_ok());
    ASSERT_TRUE(w->write_frame(f).is_ok());
  }
  ASSERT_TRUE(w->write_ground_truth(sim->ground_truth()).is_ok());
  ASSERT_TRUE(w->close().is_ok());
  if (sim_out) *sim_out = std::move(sim);
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream(p) << s;
}

// Replaces the first occurrence of `from` in file p.
void edit(const fs::path& p, const std::string& from, const std::string& to) {
  std::string s = read_text(p);
  const auto at = s.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << p;
  s.replace(at, from.size(), to);
  write_text(p, s);
}

bool has_error(const DatasetReport& r, const std::string& a, const std::string& b) {
  for (const auto& e : r.errors)
    if (e.find(a) != std::string::npos && e.find(b) != std::string::npos) return true;
  return false;
}

std::string all_errors(const DatasetReport& r) {
  std::string s;
  for (const auto& e : r.errors) s += e + "\n";
  return s;
}

TEST(Dataset, RoundTripIsBitIdentical) {
  TempDir dir("roundtrip");
  std::unique_ptr<Simulator> sim;
  record(dir.str(), 4, DepthFormat::kTiffFloat, &sim);
  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &r).is_ok());
  EXPECT_TRUE(r->issues().empty());
  ASSERT_EQ(r->num_frames(), 4u);
  EXPECT_TRUE(r->has_rgb() && r->has_depth() && r->has_labels());
  const RigCalibration& a = sim->calibration();
  const RigCalibration& b = r->calibration();
  EXPECT_EQ(a.left.width, b.left.width);
  EXPECT_DOUBLE_EQ(a.left.fx, b.left.fx);
  EXPECT_DOUBLE_EQ(a.rgb.cx, b.rgb.cx);
  EXPECT_DOUBLE_EQ(a.baseline_m, b.baseline_m);
  EXPECT_TRUE(a.T_RGB_S.isApprox(b.T_RGB_S, 1e-15));
  EXPECT_TRUE(a.T_B_S.isApprox(b.T_B_S, 1e-15));
  Frame want, got;
  const void* left_buffer = nullptr;
  for (std::size_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(sim->render(i, want).is_ok());
    ASSERT_TRUE(r->read(i, got).is_ok());
    if (i == 1) left_buffer = got.left.data;
    if (i > 1) {
      EXPECT_EQ(left_buffer, got.left.data) << "reader must reuse the frame's buffers";
    }
    EXPECT_EQ(got.stamp_ns, want.stamp_ns);
    EXPECT_TRUE(testing::same_bytes(got.left, want.left));
    EXPECT_TRUE(testing::same_bytes(got.right, want.right));
    EXPECT_TRUE(testing::same_bytes(got.rgb, want.rgb));
    EXPECT_TRUE(testing::same_bytes(got.labels, want.labels));
    EXPECT_TRUE(testing::same_bytes(got.depth, want.depth));
    EXPECT_TRUE(got.pose.T_W_B.isApprox(want.pose.T_W_B, 1e-12));
  }
  EXPECT_EQ(r->read(4, got).code(), StatusCode::kOutOfRange);
  const DatasetReport rep = check_dataset(dir.str());
  EXPECT_TRUE(rep.ok()) << all_errors(rep);
  EXPECT_EQ(rep.frames, 4u);
  EXPECT_EQ(rep.images_checked, 20u);
}

TEST(Dataset, Png16DepthIsMillimetres) {
  TempDir dir("png16");
  std::unique_ptr<Simulator> sim;
  record(dir.str(), 2, DepthFormat::kPng16Mm, &sim);
  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &r).is_ok());
  Frame want, got;
  ASSERT_TRUE(sim->render(1, want).is_ok());
  ASSERT_TRUE(r->read(1, got).is_ok());
  double max_err = 0;
  for (int v = 0; v < want.depth.rows; ++v)
    for (int u = 0; u < want.depth.cols; ++u)
      max_err = std::max(max_err,
                         std::abs(double(want.depth.at<float>(v, u)) - got.depth.at<float>(v, u)));
  EXPECT_LE(max_err, 0.0005 + 1e-6);
  EXPECT_GT(max_err, 0.0);  // it is quantised
}

TEST(Dataset, WriterRejectsStampsThatDoNotIncrease) {
  TempDir dir("stamps");
  std::unique_ptr<DatasetWriter> w;
  ASSERT_TRUE(DatasetWriter::open(dir.str(), RigCalibration{}, {}, &w).is_ok());
  Pose p;
  p.stamp_ns = 5;
  ASSERT_TRUE(w->write_pose(p).is_ok());
  EXPECT_EQ(w->write_pose(p).code(), StatusCode::kInvalidArgument);
  std::unique_ptr<DatasetWriter> again;
  EXPECT_EQ(DatasetWriter::open(dir.str(), RigCalibration{}, {}, &again).code(),
            StatusCode::kFailedPrecondition);
}

class BrokenDataset : public ::testing::Test {
 protected:
  void SetUp() override { record(dir.str(), 3, DepthFormat::kPng16Mm, nullptr); }
  fs::path p(const std::string& rel) const { return dir.path / rel; }
  std::string stamp(int stream, int row) const {  // the timestamp on data row `row` (0-based)
    std::istringstream in(read_text(p(std::string(kDatasetStreams[stream]) + "/data.csv")));
    std::string line;
    std::getline(in, line);
    for (int k = 0; k <= row; ++k) std::getline(in, line);
    return line.substr(0, line.find(','));
  }
  TempDir dir{"broken"};
};

TEST_F(BrokenDataset, ValidBeforeBreaking) {
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(r.ok()) << all_errors(r);
}

TEST_F(BrokenDataset, MissingImage) {
  fs::remove(p("cam1/data/" + stamp(1, 1) + ".png"));
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "cam1/data.csv:3", "missing image")) << all_errors(r);
  // The reader reports the frame and goes on with the next one.
  std::unique_ptr<DatasetReader> reader;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &reader).is_ok());
  Frame f;
  const Status s = reader->read(1, f);
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(std::string(s.message()).find("cam1/data.csv:3"), std::string::npos) << s.message();
  EXPECT_TRUE(reader->read(2, f).is_ok());
}

TEST_F(BrokenDataset, TruncatedImage) {
  const fs::path img = p("rgb/data/" + stamp(2, 0) + ".png");
  fs::resize_file(img, fs::file_size(img) / 2);
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "rgb/data.csv:2", "corrupt or truncated")) << all_errors(r);
  std::unique_ptr<DatasetReader> reader;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &reader).is_ok());
  Frame f;
  const Status s = reader->read(0, f);
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(std::string(s.message()).find("rgb/data.csv:2"), std::string::npos) << s.message();
  EXPECT_TRUE(reader->read(1, f).is_ok());
}

TEST_F(BrokenDataset, UnsortedAndDuplicateTimestamps) {
  const std::string a = stamp(0, 0), b = stamp(0, 1), c = stamp(0, 2);
  write_text(p("cam0/data.csv"), "#timestamp [ns],filename\n" + b + "," + b + ".png\n" + a + "," +
                                     a + ".png\n" + c + "," + c + ".png\n" + c + "," + c +
                                     ".png\n");
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "cam0/data.csv:3", "unsorted timestamp")) << all_errors(r);
  EXPECT_TRUE(has_error(r, "cam0/data.csv:5", "duplicate timestamp")) << all_errors(r);
  std::unique_ptr<DatasetReader> reader;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &reader).is_ok());
  EXPECT_EQ(reader->num_frames(), 2u);  // the bad rows are skipped
  EXPECT_EQ(reader->issues().size(), 2u);
}

TEST_F(BrokenDataset, BadCsvRow) {
  edit(p("labels/data.csv"), stamp(4, 1) + ",", "12x34,");
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "labels/data.csv:3", "bad timestamp")) << all_errors(r);
  std::unique_ptr<DatasetReader> reader;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &reader).is_ok());
  ASSERT_EQ(reader->issues().size(), 1u);
  EXPECT_NE(reader->issues()[0].find("labels/data.csv:3"), std::string::npos);
  Frame f;
  ASSERT_TRUE(reader->read(1, f).is_ok());
  EXPECT_TRUE(f.labels.empty());  // that frame has no labels
}

TEST_F(BrokenDataset, PoseGap) {
  std::istringstream in(read_text(p("pose/data.csv")));
  std::string out, line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (n >= 5 && n < 9) continue;  // drop 4 rows: a 50 ms step at 100 Hz
    out += line + "\n";
  }
  write_text(p("pose/data.csv"), out);
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "pose/data.csv:5", "pose gap of 50 ms after line 4")) << all_errors(r);
}

TEST_F(BrokenDataset, BadCalibration) {
  edit(p("calib.yaml"), "fx: ", "fx: -");
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "calib.yaml:", "cam0.fx")) << all_errors(r);
  std::unique_ptr<DatasetReader> reader;
  EXPECT_FALSE(DatasetReader::open(dir.str(), &reader).is_ok());
}

TEST_F(BrokenDataset, NonRigidTransform) {
  edit(p("calib.yaml"), "T_B_S: [0", "T_B_S: [2");
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "calib.yaml:", "not orthonormal")) << all_errors(r);
}

TEST_F(BrokenDataset, MissingPoseFileAndStream) {
  fs::remove(p("pose/data.csv"));
  fs::remove_all(p("cam1"));
  const DatasetReport r = check_dataset(dir.str());
  EXPECT_TRUE(has_error(r, "pose/data.csv", "missing")) << all_errors(r);
  EXPECT_TRUE(has_error(r, "cam1/data.csv", "missing")) << all_errors(r);
}

// The replay rules in alight's layout: no poses is an error unless poses_none; a cam0 row
// without its cam1 row is skipped and counted.
TEST_F(BrokenDataset, ReplayWithoutPosesNeedsPosesNone) {
  fs::remove(p("pose/data.csv"));
  std::unique_ptr<DatasetReader> r;
  const Status s = DatasetReader::open(dir.str(), &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("pose/data.csv: missing: no poses"), std::string::npos)
      << s.message();
  DatasetReadOptions o;
  o.poses_none = true;
  ASSERT_TRUE(DatasetReader::open(dir.str(), o, &r).is_ok());
  Frame f;
  ASSERT_TRUE(r->read(2, f).is_ok());
  EXPECT_TRUE(f.pose.T_W_B.isApprox(Transform::Identity()));
}

TEST_F(BrokenDataset, ARowWithoutItsRightImageIsSkippedAndCounted) {
  const std::string csv = read_text(p("cam1/data.csv"));
  const std::string t = stamp(1, 1);
  const auto at = csv.find("\n" + t + ",");
  ASSERT_NE(at, std::string::npos);
  write_text(p("cam1/data.csv"), csv.substr(0, at + 1) + csv.substr(csv.find('\n', at + 1) + 1));
  std::unique_ptr<DatasetReader> r;
  ASSERT_TRUE(DatasetReader::open(dir.str(), &r).is_ok());
  EXPECT_EQ(r->skipped_without_right(), 1u);
  EXPECT_EQ(r->num_frames(), 2u);
  for (std::size_t i = 0; i < r->num_frames(); ++i)
    EXPECT_NE(std::to_string(r->frame_stamp_ns(i)), t);
  EXPECT_TRUE(has_error(check_dataset(dir.str()), "cam0/data.csv:", "no cam1 image"));
}

}  // namespace
}  // namespace alight::drivers

namespace alight::drivers {
namespace {

// Garbage in any file gives an error or a skipped row, never a crash.
TEST(DatasetGarbage, RandomBytesInEveryFile) {
  testing::TempDir dir("garbage");
  record(dir.str(), 2, DepthFormat::kPng16Mm, nullptr);
  std::uint64_t state = 12345;
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<char>(state >> 56);
  };
  for (const char* rel :
       {"calib.yaml", "cam0/data.csv", "pose/data.csv", "rgb/data.csv", "ground_truth/map.yaml"}) {
    const fs::path target = dir.path / rel;
    const std::string original = read_text(target);
    for (int trial = 0; trial < 5; ++trial) {
      std::string bytes = original;
      for (int k = 0; k < 12; ++k)
        bytes[static_cast<unsigned char>(next()) % bytes.size()] = next();
      write_text(target, bytes);
      const DatasetReport r = check_dataset(dir.str());
      (void)r;
      std::unique_ptr<DatasetReader> reader;
      if (DatasetReader::open(dir.str(), &reader).is_ok()) {
        Frame f;
        for (std::size_t i = 0; i < reader->num_frames(); ++i) (void)reader->read(i, f);
      }
    }
    write_text(target, original);
  }
  EXPECT_TRUE(check_dataset(dir.str()).ok());
}

TEST(ScenarioGarbage, RandomBytesGiveErrorsNotCrashes) {
  const std::string good =
      "name: x\nworld: {size_m: [8, 5]}\nobstacles:\n  - {type: box, center: [1, 1]}\n";
  std::uint64_t state = 99;
  int errors = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::string text = good;
    for (int k = 0; k < 3; ++k) {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      text[(state >> 33) % text.size()] = static_cast<char>(32 + (state >> 58));
    }
    Scenario s;
    errors += !parse_scenario(text, "fuzz.yaml", &s).is_ok();
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace alight::drivers
