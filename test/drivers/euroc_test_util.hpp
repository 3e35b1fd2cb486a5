// A synthetic, unmodified-layout EuRoC mav0 folder for the tests: the simulator renders an
// ideal rectified pair, and each raw image is what a real camera with its own rotation and
// EuRoC-like radtan distortion sees of it. Written as EuRoC writes it: cam0/ and cam1/ with
// sensor.yaml and data.csv (CRLF line ends), imu0/sensor.yaml, and
// state_groundtruth_estimate0/data.csv (the IMU's pose, 17 columns).
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "alight/drivers/simulator.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers::testing {

struct EurocOptions {
  int frames = 12;
  int missing_cam1_frame = 5;   // this cam0 row has no cam1 row or image; -1 = none
  int frames_before_truth = 2;  // the ground truth starts at this frame
  bool write_truth = true;
};

// What the folder was made from, for the checks.
struct EurocTruth {
  std::unique_ptr<Simulator> sim;
  PinholeCamera raw[2];                       // the raw cameras (with distortion)
  Eigen::Matrix3d R_ideal_raw[2];             // raw camera i into its ideal (rendered) camera
  Transform T_B_IMU = Transform::Identity();  // imu0/sensor.yaml
  std::vector<TimeNs> stamps;                 // cam0 rows
};

inline Eigen::Matrix3d axis_angle(double deg, Eigen::Vector3d axis) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
}

inline std::string euroc_matrix(const Eigen::Matrix4d& m) {
  std::string s = "  cols: 4\n  rows: 4\n  data: [";
  char buf[64];
  for (int k = 0; k < 16; ++k) {
    std::snprintf(buf, sizeof buf, "%s%.12g", k ? (k % 4 ? ", " : ",\n         ") : "",
                  m(k / 4, k % 4));
    s += buf;
  }
  return s + "]\n";
}

inline void write_sensor_yaml(const std::string& path, const char* comment, const Transform& T_BS,
                              const PinholeCamera& c) {
  std::ofstream f(path);
  char buf[512];
  f << "# General sensor definitions.\nsensor_type: camera\ncomment: " << comment
    << "\n\n# Sensor extrinsics wrt. the body-frame.\nT_BS:\n"
    << euroc_matrix(T_BS.matrix()) << "\n# Camera specific definitions.\nrate_hz: 20\n";
  std::snprintf(buf, sizeof buf,
                "resolution: [%d, %d]\ncamera_model: pinhole\n"
                "intrinsics: [%.9g, %.9g, %.9g, %.9g] #fu, fv, cu, cv\n"
                "distortion_model: radial-tangential\n"
                "distortion_coefficients: [%.9g, %.9g, %.9g, %.9g]\n\n",
                c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.distortion[0], c.distortion[1],
                c.distortion[2], c.distortion[3]);
  f << buf;
}

// Writes DIR/mav0 and returns what it was made from. Raw size 376 x 240 (EuRoC's 752 x 480
// halved), EuRoC's cam0 intrinsics and distortion halved, an 11 cm baseline.
inline void make_euroc(const std::string& dir, const EurocOptions& opt, EurocTruth* out) {
  namespace fs = std::filesystem;
  EurocTruth t;
  // The raw cameras: EuRoC's cam0 and cam1 at half resolution.
  t.raw[0] = {376,
              240,
              229.327,
              228.648,
              183.6075,
              124.1875,
              {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0}};
  t.raw[1] = {376,
              240,
              228.6,
              227.9,
              181.5,
              126.6,
              {-0.28368365, 0.07451284, -0.00010473, -3.555907e-05, 0}};
  t.R_ideal_raw[0] = axis_angle(1.2, {0.3, 1.0, 0.2});
  t.R_ideal_raw[1] = axis_angle(0.9, {-0.2, 0.5, 1.0});
  // The ideal camera covers every raw pixel's ray, at the raw focal length.
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (int c = 0; c < 2; ++c) {
    std::vector<cv::Point2f> px, und;
    for (int v = 0; v < t.raw[c].height; v += 4)
      for (int u = 0; u < t.raw[c].width; u += 4) px.emplace_back(u, v);
    for (int v : {0, t.raw[c].height - 1})
      for (int u = 0; u < t.raw[c].width; ++u) px.emplace_back(u, v);
    for (int u : {0, t.raw[c].width - 1})
      for (int v = 0; v < t.raw[c].height; ++v) px.emplace_back(u, v);
    const cv::Matx33d K(t.raw[c].fx, 0, t.raw[c].cx, 0, t.raw[c].fy, t.raw[c].cy, 0, 0, 1);
    const cv::Mat D(1, 5, CV_64F, t.raw[c].distortion.data());
    cv::Matx33d R;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) R(i, j) = t.R_ideal_raw[c](i, j);
    cv::undistortPoints(px, und, K, D, R);
    for (const auto& p : und) {
      x0 = std::min<double>(x0, p.x);
      x1 = std::max<double>(x1, p.x);
      y0 = std::min<double>(y0, p.y);
      y1 = std::max<double>(y1, p.y);
    }
  }
  const double f = 229.0;
  Scenario s = flat_scenario();
  s.rig.fx = s.rig.fy = f;
  s.rig.cx = -x0 * f + 3;
  s.rig.cy = -y0 * f + 3;
  s.rig.width = s.rig.rgb_width = static_cast<int>(std::ceil((x1 - x0) * f)) + 6;
  s.rig.height = s.rig.rgb_height = static_cast<int>(std::ceil((y1 - y0) * f)) + 6;
  s.rig.rgb_fx = s.rig.rgb_fy = f;
  s.rig.rgb_cx = s.rig.cx;
  s.rig.rgb_cy = s.rig.cy;
  s.rig.baseline_m = 0.11;
  s.image_noise = 1.0;
  s.path.camera_rate_hz = 20.0;
  s.path.pose_rate_hz = 200.0;
  s.path.speed_mps = 0.6;
  ObstacleGenerator g;
  g.count = 6;
  g.types = {ObstacleType::kBox, ObstacleType::kCylinder};
  s.generators.push_back(g);
  if (!Simulator::create(s, &t.sim).is_ok()) return;
  const RigCalibration& rig = t.sim->calibration();

  const std::string mav = dir + "/mav0";
  for (const char* d : {"cam0/data", "cam1/data", "imu0", "state_groundtruth_estimate0"})
    fs::create_directories(mav + "/" + d);
  // The raw cameras in the body: cam0 = S·R_S_raw0, cam1 = S·(B, 0, 0)·R_R_raw1.
  Transform T_S_R = Transform::Identity();
  T_S_R.translation() = Eigen::Vector3d(rig.baseline_m, 0, 0);
  Transform T_ideal_raw[2];
  for (int c = 0; c < 2; ++c) {
    T_ideal_raw[c] = Transform::Identity();
    T_ideal_raw[c].linear() = t.R_ideal_raw[c];
  }
  write_sensor_yaml(mav + "/cam0/sensor.yaml", "VI-Sensor cam0 (MT9M034)",
                    rig.T_B_S * T_ideal_raw[0], t.raw[0]);
  write_sensor_yaml(mav + "/cam1/sensor.yaml", "VI-Sensor cam1 (MT9M034)",
                    rig.T_B_S * T_S_R * T_ideal_raw[1], t.raw[1]);
  // An IMU that is not the body frame, to check the composition.
  t.T_B_IMU.linear() = axis_angle(3.0, {1, 0, 0});
  t.T_B_IMU.translation() = Eigen::Vector3d(-0.02, 0.01, 0.03);
  {
    std::ofstream f(mav + "/imu0/sensor.yaml");
    f << "#Default imu sensor yaml file\nsensor_type: imu\ncomment: VI-Sensor IMU (ADIS16448)\n"
         "T_BS:\n"
      << euroc_matrix(t.T_B_IMU.matrix()) << "rate_hz: 200\n";
  }
  // Maps from each raw pixel into the ideal image.
  cv::Mat map[2];
  for (int c = 0; c < 2; ++c) {
    const PinholeCamera& r = t.raw[c];
    std::vector<cv::Point2f> px, ideal;
    for (int v = 0; v < r.height; ++v)
      for (int u = 0; u < r.width; ++u) px.emplace_back(u, v);
    const cv::Matx33d K(r.fx, 0, r.cx, 0, r.fy, r.cy, 0, 0, 1);
    const cv::Matx33d P(rig.left.fx, 0, rig.left.cx, 0, rig.left.fy, rig.left.cy, 0, 0, 1);
    const cv::Mat D(1, 5, CV_64F, t.raw[c].distortion.data());
    cv::Matx33d R;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) R(i, j) = t.R_ideal_raw[c](i, j);
    cv::undistortPoints(px, ideal, K, D, R, P);
    map[c] = cv::Mat(r.height, r.width, CV_32FC2, ideal.data()).clone();
  }
  std::ofstream csv0(mav + "/cam0/data.csv", std::ios::binary);
  std::ofstream csv1(mav + "/cam1/data.csv", std::ios::binary);
  csv0 << "#timestamp [ns],filename\r\n";
  csv1 << "#timestamp [ns],filename\r\n";
  Frame fr;
  cv::Mat raw;
  for (int i = 0; i < opt.frames && i < static_cast<int>(t.sim->num_frames()); ++i) {
    if (!t.sim->render(static_cast<std::size_t>(i), fr).is_ok()) return;
    const std::string name = std::to_string(fr.stamp_ns) + ".png";
    t.stamps.push_back(fr.stamp_ns);
    cv::remap(fr.left, raw, map[0], cv::noArray(), cv::INTER_LINEAR);
    cv::imwrite(mav + "/cam0/data/" + name, raw);
    csv0 << fr.stamp_ns << "," << name << "\r\n";
    if (i == opt.missing_cam1_frame) continue;
    cv::remap(fr.right, raw, map[1], cv::noArray(), cv::INTER_LINEAR);
    cv::imwrite(mav + "/cam1/data/" + name, raw);
    csv1 << fr.stamp_ns << "," << name << "\r\n";
  }
  if (opt.write_truth) {
    std::ofstream gt(mav + "/state_groundtruth_estimate0/data.csv", std::ios::binary);
    gt << "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
          "q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], "
          "b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
          "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\r\n";
    const TimeNs first = t.stamps[static_cast<std::size_t>(opt.frames_before_truth)];
    char buf[512];
    for (const Pose& p : t.sim->true_poses()) {
      if (p.stamp_ns < first) continue;
      const Transform T_W_IMU = p.T_W_B * t.T_B_IMU;
      const Eigen::Quaterniond q(T_W_IMU.linear());
      const Eigen::Vector3d x = T_W_IMU.translation();
      std::snprintf(buf, sizeof buf,
                    "%lld,%.9f,%.9f,%.9f,%.12f,%.12f,%.12f,%.12f,0.1,-0.2,0.01,-0.002,0.02,0.07,"
                    "-0.01,0.1,0.08\r\n",
                    static_cast<long long>(p.stamp_ns), x.x(), x.y(), x.z(), q.w(), q.x(), q.y(),
                    q.z());
      gt << buf;
    }
  }
  *out = std::move(t);
}

}  // namespace alight::drivers::testing
