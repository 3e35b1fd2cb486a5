// Calibration files users already have: a Kalibr camchain, ROS camera_info pairs and EuRoC
// sensor.yaml pairs describing one rig give one rectified rig and the same maps; errors name
// the file, the line and the field; an already rectified pair is not remapped.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/calib3d.hpp>

#include "alight/drivers/calibration_formats.hpp"
#include "alight/drivers/dataset.hpp"
#include "euroc_test_util.hpp"

namespace alight::drivers {
namespace {

using testing::TempDir;

// EuRoC's MH_01 cam0/cam1 (as published), the body frame being the IMU.
StereoCalibration euroc_rig() {
  StereoCalibration c;
  c.left.camera = {752,
                   480,
                   458.654,
                   457.296,
                   367.215,
                   248.375,
                   {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0}};
  c.right.camera = {752,
                    480,
                    457.587,
                    456.134,
                    379.999,
                    255.238,
                    {-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05, 0}};
  Eigen::Matrix4d m0, m1;
  m0 << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008,
      0.0149672133247, 0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797,
      0.999660727178, 0.00981073058949, 0, 0, 0, 1;
  m1 << 0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556, 0.999598781151,
      0.0130119051815, 0.0251588363115, 0.0453689425024, -0.0253898008918, 0.0179005838253,
      0.999517347078, 0.00786212447038, 0, 0, 0, 1;
  auto rigid = [](const Eigen::Matrix4d& m) {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.topLeftCorner<3, 3>(),
                                                Eigen::ComputeFullU | Eigen::ComputeFullV);
    Transform T = Transform::Identity();
    T.linear() = svd.matrixU() * svd.matrixV().transpose();
    T.translation() = m.topRightCorner<3, 1>();
    return T;
  };
  c.left.T_B_C = rigid(m0);
  c.right.T_B_C = rigid(m1);
  return c;
}

std::string rows4(const Eigen::Matrix4d& m, const char* indent) {
  std::string s;
  char buf[200];
  for (int r = 0; r < 4; ++r) {
    std::snprintf(buf, sizeof buf, "%s- [%.17g, %.17g, %.17g, %.17g]\n", indent, m(r, 0), m(r, 1),
                  m(r, 2), m(r, 3));
    s += buf;
  }
  return s;
}

std::string kalibr_camera(const PinholeCamera& c) {
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "  camera_model: pinhole\n  distortion_coeffs: [%.17g, %.17g, %.17g, %.17g]\n"
                "  distortion_model: radtan\n  intrinsics: [%.17g, %.17g, %.17g, %.17g]\n"
                "  resolution: [%d, %d]\n",
                c.distortion[0], c.distortion[1], c.distortion[2], c.distortion[3], c.fx, c.fy,
                c.cx, c.cy, c.width, c.height);
  return buf;
}

// A camchain-imucam.yaml as Kalibr writes it.
void write_kalibr(const std::string& path, const StereoCalibration& c) {
  std::ofstream f(path);
  f << "cam0:\n  T_cam_imu:\n"
    << rows4(c.left.T_B_C.inverse().matrix(), "  ") << "  cam_overlaps: [1]\n"
    << kalibr_camera(c.left.camera) << "  rostopic: /cam0/image_raw\n";
  f << "cam1:\n  T_cam_imu:\n"
    << rows4(c.right.T_B_C.inverse().matrix(), "  ") << "  T_cn_cnm1:\n"
    << rows4((c.right.T_B_C.inverse() * c.left.T_B_C).matrix(), "  ") << "  cam_overlaps: [0]\n"
    << kalibr_camera(c.right.camera) << "  rostopic: /cam1/image_raw\n";
}

std::string list(const double* v, int n) {
  std::string s = "[";
  char buf[40];
  for (int k = 0; k < n; ++k) {
    std::snprintf(buf, sizeof buf, "%s%.17g", k ? ", " : "", v[k]);
    s += buf;
  }
  return s + "]";
}

// A camera_info YAML as camera_calibration_parsers writes it.
void write_camera_info(const std::string& path, const char* name, const PinholeCamera& c,
                       const cv::Mat& R, const cv::Mat& P) {
  const double K[9] = {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
  std::ofstream f(path);
  f << "image_width: " << c.width << "\nimage_height: " << c.height << "\ncamera_name: " << name
    << "\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: " << list(K, 9)
    << "\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: "
    << list(c.distortion.data(), 5)
    << "\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: " << list(R.ptr<double>(), 9)
    << "\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: " << list(P.ptr<double>(), 12) << "\n";
}

void expect_same_rig(const StereoRectification& a, const StereoRectification& b, double tol) {
  EXPECT_NEAR(a.rig.left.fx, b.rig.left.fx, tol);
  EXPECT_NEAR(a.rig.left.fy, b.rig.left.fy, tol);
  EXPECT_NEAR(a.rig.left.cx, b.rig.left.cx, tol);
  EXPECT_NEAR(a.rig.left.cy, b.rig.left.cy, tol);
  EXPECT_NEAR(a.rig.baseline_m, b.rig.baseline_m, tol);
  EXPECT_LT((a.rig.T_B_S.matrix() - b.rig.T_B_S.matrix()).norm(), tol);
  ASSERT_EQ(a.remap, b.remap);
  if (!a.remap) return;
  for (auto [ma, mb] : {std::pair{&a.left_map1, &b.left_map1}, {&a.right_map1, &b.right_map1}}) {
    cv::Mat d;
    cv::absdiff(*ma, *mb, d);
    double worst = 0;
    cv::minMaxLoc(d.reshape(1), nullptr, &worst);
    EXPECT_LE(worst, 1.0);  // whole pixels of the fixed-point map
  }
}

int line_of(const std::string& path, const std::string& needle) {
  std::ifstream in(path);
  std::string l;
  for (int n = 1; std::getline(in, l); ++n)
    if (l.find(needle) != std::string::npos) return n;
  return -1;
}

void replace_in(const std::string& path, const std::string& from, const std::string& to) {
  std::stringstream ss;
  ss << std::ifstream(path).rdbuf();
  std::string s = ss.str();
  const auto at = s.find(from);
  ASSERT_NE(at, std::string::npos) << from;
  s.replace(at, from.size(), to);
  std::ofstream(path) << s;
}

TEST(CalibrationFormats, EurocRigRectifies) {
  StereoRectification r;
  const StereoCalibration c = euroc_rig();
  ASSERT_TRUE(rectify_stereo(c, &r).is_ok());
  EXPECT_TRUE(r.remap);
  EXPECT_NEAR(r.rig.baseline_m, 0.110078, 1e-4);  // EuRoC's published 11.0 cm
  EXPECT_EQ(r.rig.left.width, 752);
  // S's axes are cam0's up to the small rectifying rotation.
  const Eigen::Matrix3d R_C0_S = c.left.T_B_C.linear().transpose() * r.rig.T_B_S.linear();
  EXPECT_LT(Eigen::AngleAxisd(R_C0_S).angle(), 0.02);
  EXPECT_LT((r.rig.T_B_S.translation() - c.left.T_B_C.translation()).norm(), 1e-12);
}

TEST(CalibrationFormats, KalibrRosAndEurocFilesGiveOneRig) {
  TempDir dir("calib_formats");
  const StereoCalibration c = euroc_rig();
  StereoRectification ref;
  ASSERT_TRUE(rectify_stereo(c, &ref).is_ok());

  // Kalibr.
  write_kalibr(dir.str() + "/camchain-imucam.yaml", c);
  StereoCalibration k;
  Status s = read_stereo_calibration(dir.str() + "/camchain-imucam.yaml", "", &k);
  ASSERT_TRUE(s.is_ok()) << s.message();
  StereoRectification rk;
  ASSERT_TRUE(rectify_stereo(k, &rk).is_ok());
  expect_same_rig(ref, rk, 1e-9);

  // EuRoC sensor.yaml pair.
  testing::write_sensor_yaml(dir.str() + "/l.yaml", "cam0", c.left.T_B_C, c.left.camera);
  testing::write_sensor_yaml(dir.str() + "/r.yaml", "cam1", c.right.T_B_C, c.right.camera);
  StereoCalibration e;
  s = read_stereo_calibration(dir.str() + "/l.yaml", dir.str() + "/r.yaml", &e);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_EQ(e.left.rate_hz, 20.0);
  StereoRectification re;
  ASSERT_TRUE(rectify_stereo(e, &re).is_ok());
  expect_same_rig(ref, re, 1e-6);  // the sensor.yaml prints 9-12 digits

  // ROS camera_info pair with the R and P of the same rectification.
  const cv::Matx33d K1(c.left.camera.fx, 0, c.left.camera.cx, 0, c.left.camera.fy, c.left.camera.cy,
                       0, 0, 1);
  const cv::Matx33d K2(c.right.camera.fx, 0, c.right.camera.cx, 0, c.right.camera.fy,
                       c.right.camera.cy, 0, 0, 1);
  const Transform T = c.right.T_B_C.inverse() * c.left.T_B_C;
  cv::Matx33d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = T.linear()(i, j);
  const cv::Vec3d t(T.translation().x(), T.translation().y(), T.translation().z());
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, cv::Mat(1, 5, CV_64F, const_cast<double*>(c.left.camera.distortion.data())),
                    K2,
                    cv::Mat(1, 5, CV_64F, const_cast<double*>(c.right.camera.distortion.data())),
                    cv::Size(752, 480), R, t, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0.0);
  write_camera_info(dir.str() + "/left.yaml", "left", c.left.camera, R1, P1);
  write_camera_info(dir.str() + "/right.yaml", "right", c.right.camera, R2, P2);
  StereoCalibration ros;
  s = read_stereo_calibration(dir.str() + "/left.yaml", dir.str() + "/right.yaml", &ros);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_TRUE(ros.left.has_rectification);
  StereoRectification rr;
  ASSERT_TRUE(rectify_stereo(ros, &rr).is_ok());
  // camera_info has no body frame: S is the rectified left camera in cam0's frame.
  StereoRectification ref_cam0 = ref;
  ref_cam0.rig.T_B_S = c.left.T_B_C.inverse() * ref.rig.T_B_S;
  expect_same_rig(ref_cam0, rr, 1e-9);
}

TEST(CalibrationFormats, AnAlreadyRectifiedPairIsNotRemapped) {
  StereoCalibration c;
  c.left.camera = {640, 480, 400, 400, 319.5, 239.5, {0, 0, 0, 0, 0}};
  c.right.camera = c.left.camera;
  c.right.T_B_C.translation() = Eigen::Vector3d(0.12, 0, 0);
  StereoRectification r;
  ASSERT_TRUE(rectify_stereo(c, &r).is_ok());
  EXPECT_FALSE(r.remap);
  EXPECT_DOUBLE_EQ(r.rig.baseline_m, 0.12);
  EXPECT_TRUE(r.rig.T_B_S.isApprox(Transform::Identity()));
  // Swapped cameras are an error, not a mirrored rig.
  std::swap(c.left, c.right);
  const Status s = rectify_stereo(c, &r);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("cam1 is to the left of cam0"), std::string::npos)
      << s.message();
}

TEST(CalibrationFormats, ErrorsNameFileLineAndField) {
  TempDir dir("calib_errors");
  const StereoCalibration c = euroc_rig();
  const std::string kal = dir.str() + "/camchain.yaml";
  auto expect_error = [](const Status& s, const std::string& want) {
    ASSERT_FALSE(s.is_ok()) << want;
    EXPECT_NE(std::string(s.message()).find(want), std::string::npos)
        << s.message() << "\n  wanted: " << want;
  };
  StereoCalibration out;

  write_kalibr(kal, c);
  replace_in(kal, "distortion_model: radtan", "distortion_model: equidistant");
  expect_error(read_kalibr_camchain(kal, &out),
               kal + ":" + std::to_string(line_of(kal, "equidistant")) +
                   ": cam0.distortion_model: 'equidistant' is not supported");

  write_kalibr(kal, c);
  replace_in(kal, "  T_cn_cnm1:", "  T_cn_cnm1_typo:");
  expect_error(read_kalibr_camchain(kal, &out), ": cam1.T_cn_cnm1: missing");

  write_kalibr(kal, c);
  replace_in(kal, "resolution: [752, 480]\n  rostopic: /cam1",
             "resolution: [752]\n  rostopic: /cam1");
  expect_error(read_kalibr_camchain(kal, &out),
               kal + ":" + std::to_string(line_of(kal, "resolution: [752]")) +
                   ": cam1.resolution: expected 2 numbers, found 1");

  write_kalibr(kal, c);
  replace_in(kal, "  T_cn_cnm1:\n  - [", "  T_cn_cnm1:\n  - [3");
  expect_error(read_kalibr_camchain(kal, &out),
               ": cam1.T_cn_cnm1: rotation part is not orthonormal");

  // ROS: a short projection matrix, a camera matrix with skew.
  const cv::Mat R = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat P = (cv::Mat_<double>(3, 4) << 400, 0, 320, 0, 0, 400, 240, 0, 0, 0, 1, 0);
  const std::string l = dir.str() + "/left.yaml", r = dir.str() + "/right.yaml";
  write_camera_info(l, "left", c.left.camera, R, P);
  write_camera_info(r, "right", c.right.camera, R, P);
  replace_in(r, "data: [400, 0, 320, 0, 0, 400, 240, 0, 0, 0, 1, 0]",
             "data: [400, 0, 320, 0, 0, 400, 240, 0, 0, 0, 1]");
  expect_error(read_stereo_calibration(l, r, &out),
               r + ":" + std::to_string(line_of(r, "240, 0, 0, 0, 1]")) +
                   ": projection_matrix.data: expected 12 numbers, found 11");
  write_camera_info(r, "right", c.right.camera, R, P);
  replace_in(r, "data: [457.58699999999999, 0,", "data: [457.58699999999999, 2,");
  expect_error(read_stereo_calibration(l, r, &out),
               r + ":" + std::to_string(line_of(r, "data: [457.58699999999999, 2,")) +
                   ": camera_matrix: expected");
  // P gives no baseline (Tx = 0 in the right camera).
  write_camera_info(r, "right", c.right.camera, R, P);
  ASSERT_TRUE(read_stereo_calibration(l, r, &out).is_ok());
  StereoRectification rect;
  expect_error(rectify_stereo(out, &rect), "a baseline of -0 m");
  // Not a calibration at all.
  std::ofstream(dir.str() + "/other.yaml") << "name: x\n";
  expect_error(read_stereo_calibration(dir.str() + "/other.yaml", "", &out),
               "other.yaml:1: not a calibration alight reads");
}

// Garbage in any calibration file gives an error naming the file, never a crash or an
// exception (yaml-cpp throws on malformed input; the readers catch it).
TEST(CalibrationFormats, RandomBytesGiveErrorsNotCrashes) {
  TempDir dir("calib_garbage");
  const StereoCalibration c = euroc_rig();
  const std::string kal = dir.str() + "/camchain.yaml", l = dir.str() + "/l.yaml",
                    r = dir.str() + "/r.yaml", ros = dir.str() + "/ros.yaml";
  write_kalibr(kal, c);
  testing::write_sensor_yaml(l, "cam0", c.left.T_B_C, c.left.camera);
  testing::write_sensor_yaml(r, "cam1", c.right.T_B_C, c.right.camera);
  write_camera_info(ros, "left", c.left.camera, cv::Mat::eye(3, 3, CV_64F),
                    (cv::Mat_<double>(3, 4) << 400, 0, 320, 0, 0, 400, 240, 0, 0, 0, 1, 0));
  std::uint64_t state = 4242;
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<unsigned>(state >> 33);
  };
  int errors = 0;
  for (const std::string& path : {kal, l, ros}) {
    std::stringstream ss;
    ss << std::ifstream(path).rdbuf();
    const std::string good = ss.str();
    for (int trial = 0; trial < 150; ++trial) {
      std::string bytes = good;
      for (int k = 0; k < 4; ++k) bytes[next() % bytes.size()] = static_cast<char>(next() % 128);
      std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
      StereoCalibration out;
      const Status s = read_stereo_calibration(path, path == kal ? "" : r, &out);
      if (!s.is_ok()) {
        ++errors;
        EXPECT_NE(std::string(s.message()).find(dir.str()), std::string::npos) << s.message();
        continue;
      }
      StereoRectification rect;
      (void)rectify_stereo(out, &rect);
    }
  }
  EXPECT_GT(errors, 100);
}

// replay_source's calibration override: a Kalibr camchain of the EuRoC folder's own rig
// replays the same images as its sensor.yaml files.
TEST(CalibrationFormats, ReplayWithAKalibrCamchainMatchesTheSensorYamls) {
  TempDir dir("calib_replay");
  testing::EurocTruth truth;
  testing::EurocOptions eo;
  eo.frames = 4;
  testing::make_euroc(dir.str(), eo, &truth);
  ASSERT_TRUE(truth.sim);
  const std::string mav = dir.str() + "/mav0";
  StereoCalibration from_yaml;
  ASSERT_TRUE(
      read_stereo_calibration(mav + "/cam0/sensor.yaml", mav + "/cam1/sensor.yaml", &from_yaml)
          .is_ok());
  write_kalibr(dir.str() + "/camchain.yaml", from_yaml);
  std::unique_ptr<DatasetReader> a, b;
  ASSERT_TRUE(DatasetReader::open(mav, &a).is_ok());
  DatasetReadOptions o;
  o.calibration = dir.str() + "/camchain.yaml";
  const Status s = DatasetReader::open(mav, o, &b);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_EQ(b->calibration_source(), o.calibration);
  ASSERT_EQ(a->num_frames(), b->num_frames());
  Frame fa, fb;
  for (std::size_t i = 0; i < a->num_frames(); ++i) {
    ASSERT_TRUE(a->read(i, fa).is_ok());
    ASSERT_TRUE(b->read(i, fb).is_ok());
    EXPECT_TRUE(testing::same_bytes(fa.left, fb.left)) << i;
    EXPECT_TRUE(testing::same_bytes(fa.right, fb.right)) << i;
  }
}

}  // namespace
}  // namespace alight::drivers
