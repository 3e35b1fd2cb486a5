// Stereo calibration files that users already have, and the rectification computed from them.
//
// ==Formats==
//   EuRoC/ASL sensor.yaml (one per camera, mav0/camN/sensor.yaml):
//     T_BS: {rows: 4, cols: 4, data: [16 numbers, row-major]}   camera into body (T_B_C)
//     resolution: [w, h]   intrinsics: [fu, fv, cu, cv]   rate_hz: 20
//     camera_model (or projection_model): pinhole
//     distortion_model: radtan | radial-tangential | plumb_bob | none
//     distortion_coefficients: [k1, k2, p1, p2]
//   Kalibr camchain.yaml (one file, both cameras):
//     cam0: {camera_model: pinhole, intrinsics: [fu, fv, pu, pv], distortion_model: radtan,
//            distortion_coeffs: [k1, k2, r1, r2], resolution: [w, h],
//            T_cam_imu: 4x4 (optional; camchain-imucam.yaml): body (IMU) into cam0}
//     cam1: {..., T_cn_cnm1: 4x4 list of rows: cam0 into cam1}
//     Without T_cam_imu the body frame is cam0's.
//   ROS camera_info YAML (camera_calibration_parsers; one file per camera):
//     image_width, image_height, camera_matrix {rows, cols, data} (K),
//     distortion_model: plumb_bob, distortion_coefficients {data} (D: k1 k2 p1 p2 [k3]),
//     rectification_matrix {data} (R: camera into the rectified frame),
//     projection_matrix {data} (P: 3x4 of the rectified camera; right: P[0][3] = -fx' B)
//     The pair's rectification is taken from R and P as they are; the body frame is the left
//     camera's.
// Every error is "file:line: field: what".
//
// ==Rectification== rectify_stereo() builds the undistort-and-rectify maps once
// (cv::stereoRectify with alpha 0, so the rectified images hold valid pixels only, then
// cv::initUndistortRectifyMap) unless the pair is already rectified (no distortion, equal
// intrinsics, no rotation between the cameras, baseline along x): then no maps and no remap.
// The rectified rig is what downstream stages see: S is the rectified left camera,
// T_B_S = T_B_C0 · R_C0_S, no distortion, the right camera at +baseline_m along S.x. A stereo
// calibration names no colour camera: the rig's rgb camera is the rectified left camera
// (T_RGB_S = identity) and the segment stage labels the left image.
//
// ==Thread safety== pure functions. ==Memory== the maps: 6 bytes per pixel per camera.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <string>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

// One camera as captured: intrinsics with plumb-bob distortion and its pose in the body.
struct CameraSensor {
  PinholeCamera camera;
  Transform T_B_C = Transform::Identity();  // camera into body
  double rate_hz = 0.0;                     // 0 = not given
  // ROS camera_info: the rectification the file itself gives.
  bool has_rectification = false;
  Eigen::Matrix3d R_rect_C = Eigen::Matrix3d::Identity();  // camera into the rectified frame
  Eigen::Matrix<double, 3, 4> P = Eigen::Matrix<double, 3, 4>::Zero();
};

// A stereo pair as captured, whatever file it came from.
struct StereoCalibration {
  CameraSensor left, right;  // cam0, cam1
  std::string source;        // the file(s), for messages
};

Status read_euroc_sensor(const std::string& path, CameraSensor* out);
// An EuRoC sensor.yaml's T_BS alone (imu0/sensor.yaml: the IMU into the body).
Status read_euroc_T_BS(const std::string& path, Transform* T_B_S);
Status read_kalibr_camchain(const std::string& path, StereoCalibration* out);
Status read_ros_camera_info(const std::string& path, CameraSensor* out);

// Reads a stereo calibration by its content: a Kalibr camchain (keys cam0 and cam1) in `path`
// alone, or a pair of EuRoC sensor.yaml or ROS camera_info files (path = left, right_path =
// right).
Status read_stereo_calibration(const std::string& path, const std::string& right_path,
                               StereoCalibration* out);

struct StereoRectification {
  RigCalibration rig;                 // the rectified rig (see above)
  bool remap = false;                 // false: the input is already rectified
  cv::Mat left_map1, left_map2;       // cv::remap maps (CV_16SC2, CV_16UC1); empty if !remap
  cv::Mat right_map1, right_map2;     // same for the right camera
  PinholeCamera raw_left, raw_right;  // the captured cameras (image sizes to check)
};

// Errors name the calibration's source: unequal image sizes, a baseline that is not along
// +x of the left camera (cameras swapped), a baseline outside (0, 10) m.
Status rectify_stereo(const StereoCalibration& in, StereoRectification* out);

}  // namespace alight::drivers
