// Recorded datasets: the on-disk formats, the writer, the reader and the checker.
//
// Two layouts are read; DIR may also be a folder that holds mav0/.
// ==EuRoC/ASL layout== an unmodified EuRoC MAV mav0 folder (chosen when DIR has no calib.yaml
// and has cam0/sensor.yaml):
//   DIR/cam0/sensor.yaml, DIR/cam1/sensor.yaml   T_BS, pinhole intrinsics, radtan distortion
//                             (calibration_formats.hpp); the raw images are rectified at read
//   DIR/cam0/data.csv, DIR/cam1/data.csv   "#timestamp [ns],filename"; 8-bit grey PNGs
//   DIR/state_groundtruth_estimate0/data.csv   t, p_RS_R xyz, q_RS wxyz, (v, biases: ignored):
//                             the IMU in the world; T_W_B = T_W_IMU · T_B_IMU⁻¹ with T_B_IMU
//                             from DIR/imu0/sensor.yaml (identity if absent)
//   No colour camera, depth or labels: the rig's rgb camera is the rectified left camera.
// ==alight layout== (what the writer writes; full description in docs/simulator.md)
//   DIR/calib.yaml            rig calibration (read_calibration / write_calibration)
//   DIR/cam0/data.csv         "#timestamp [ns],filename"; images in DIR/cam0/data/<t>.png
//   DIR/cam1/...              right stereo image, same timestamps as cam0 (8-bit grey PNG)
//   DIR/rgb/...               colour image, 8-bit BGR PNG (optional)
//   DIR/depth/...             depth along S.z of cam0 (optional): 16-bit PNG in millimetres
//                             (0 = none, saturates at 65.535 m) or 32-bit float TIFF in metres
//   DIR/labels/...            SemanticClass per RGB pixel, 8-bit PNG (optional)
//   DIR/pose/data.csv         "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w,q_x,q_y,q_z": T_W_B
//   DIR/ground_truth/         map.png, classes.png, map.yaml (simulated sets; simulator.hpp)
// Timestamps are strictly increasing integers (ns); a frame is a cam0 row.
// ==Replay rules== (both layouts) a cam0 row without a cam1 row of the same stamp is skipped
// and counted (when cam1 exists at all); a frame outside the poses' time range is skipped and
// counted; a dataset without poses is an error unless DatasetReadOptions::poses_none (then
// every frame has T_W_B = identity, for a rig that does not move). Without an rgb stream the
// rig's rgb camera is its left camera (T_RGB_S = identity): the segment stage labels the left
// image.
//
// ==Thread safety== one writer or reader per thread. ==Memory== the reader holds the CSV
// indices (a few hundred bytes per frame) and reuses the Frame's image buffers; the image
// decoder itself allocates.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "alight/drivers/calibration_formats.hpp"
#include "alight/drivers/simulator.hpp"
#include "alight/frame.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

Status write_calibration(const std::string& path, const RigCalibration& calib);
// Errors name "file:line: key: what"; checks sizes, focal lengths, baseline and that the
// transforms are rigid.
Status read_calibration(const std::string& path, RigCalibration* out);

enum class DepthFormat : unsigned char { kPng16Mm, kTiffFloat };

class DatasetWriter {
 public:
  struct Config {
    bool write_rgb = true;
    bool write_depth = true;
    bool write_labels = true;
    bool write_poses = true;  // pose/data.csv (false: a source without odometry; no poses)
    DepthFormat depth_format = DepthFormat::kPng16Mm;
    int png_compression = 1;  // 0-9; 1 is fast and still lossless
  };

  // Creates DIR (and parents) and writes calib.yaml. DIR may exist but must hold no dataset.
  static Status open(const std::string& dir, const RigCalibration& calib, const Config& config,
                     std::unique_ptr<DatasetWriter>* out);
  ~DatasetWriter();

  // Writes the frame's images (streams whose Mat is empty are skipped) and one row per stream.
  // Stamps must increase strictly.
  Status write_frame(const Frame& frame);
  // Appends to pose/data.csv; stamps must increase strictly. kFailedPrecondition without
  // write_poses.
  Status write_pose(const Pose& pose);
  Status write_ground_truth(const GroundTruthMap& map);
  // Flushes and closes the CSV files; the destructor calls it too.
  Status close();
  std::size_t frames_written() const { return frames_; }

 private:
  DatasetWriter() = default;
  Status write_image(int stream, TimeNs stamp, const cv::Mat& image);
  std::string dir_;
  Config config_;
  std::FILE* csv_[5] = {};
  std::FILE* pose_csv_ = nullptr;
  TimeNs last_frame_ns_ = -1, last_pose_ns_ = -1;
  std::size_t frames_ = 0;
  std::vector<int> png_params_;
};

enum class DatasetLayout : unsigned char { kAlight, kEuroc };

// Finds the layout of DIR (or DIR/mav0); *resolved is the folder that holds cam0/. Fails with
// a message naming what is missing.
Status find_dataset_layout(const std::string& dir, std::string* resolved, DatasetLayout* layout);

struct DatasetReadOptions {
  bool poses_none = false;  // no poses: every frame at T_W_B = identity (a rig that does not move)
  // A calibration instead of the dataset's own: a Kalibr camchain, or the left camera's EuRoC
  // sensor.yaml / ROS camera_info with calibration_right the right one's. The raw images are
  // rectified with it; rgb, depth and labels streams are then not read.
  std::string calibration, calibration_right;
};

class DatasetReader {
 public:
  // Opens DIR. Fails if the calibration, cam0/data.csv or the poses (see the replay rules) are
  // missing or bad; malformed CSV rows elsewhere are skipped and listed in issues().
  static Status open(const std::string& dir, std::unique_ptr<DatasetReader>* out);
  static Status open(const std::string& dir, const DatasetReadOptions& options,
                     std::unique_ptr<DatasetReader>* out);

  DatasetLayout layout() const { return layout_; }
  const std::string& dir() const { return dir_; }
  // The rig as downstream sees it (rectified when the reader rectifies).

  const RigCalibration& calibration() const { return calib_; }
  std::size_t num_frames() const { return frames_.size(); }
  TimeNs frame_stamp_ns(std::size_t i) const { return frames_[i].stamp_ns; }
  const std::vector<Pose>& poses() const { return poses_; }
  bool poses_none() const { return poses_none_; }
  // True when read() undistorts and rectifies the raw images (maps computed at open).
  bool rectifies() const { return rect_.remap; }
  const std::string& calibration_source() const { return calib_source_; }
  std::size_t skipped_without_right() const { return skipped_no_right_; }
  std::size_t skipped_outside_poses() const { return skipped_no_pose_; }
  bool has_rgb() const { return has_[2]; }
  bool has_depth() const { return has_[3]; }
  bool has_labels() const { return has_[4]; }
  // Rows skipped at open: "file:line: what".
  const std::vector<std::string>& issues() const { return issues_; }

  // Reads frame i into out, reusing its buffers. A missing, corrupt or truncated image gives
  // kDataLoss naming the file and its CSV line; the caller may skip to i + 1. Streams absent
  // for this frame leave out's Mat empty. out.pose is interpolated from pose/data.csv.
  Status read(std::size_t i, Frame& out);
  // T_W_B at t (linear + slerp between neighbours, clamped at the ends); false if no poses.
  bool pose_at(TimeNs t, Pose* out) const;

 private:
  DatasetReader() = default;
  struct Entry {
    TimeNs stamp_ns = 0;
    int row[5] = {-1, -1, -1, -1, -1};  // index into rows_[stream], -1 = absent
  };
  struct Row {
    TimeNs stamp_ns;
    std::string file;
    int line;
  };
  Status load_image(int stream, int row, int flags, cv::Mat& out);
  Status open_calibration(const DatasetReadOptions& options);
  Status load_poses();
  std::string dir_;
  DatasetLayout layout_ = DatasetLayout::kAlight;
  RigCalibration calib_;
  StereoRectification rect_;  // raw camera sizes; maps when rect_.remap
  std::string calib_source_;
  bool poses_none_ = false;
  std::size_t skipped_no_right_ = 0, skipped_no_pose_ = 0;
  cv::Mat raw_[2];  // raw left/right images before the remap
  bool has_[5] = {};
  std::vector<Row> rows_[5];
  std::vector<Entry> frames_;
  std::vector<Pose> poses_;
  std::vector<std::string> issues_;
  std::vector<unsigned char> file_buffer_;
  cv::Mat depth_u16_;
};

struct DatasetCheckOptions {
  bool decode_images = true;         // decode every image (finds truncated files; slower)
  bool poses_none = false;           // a dataset without poses is a warning, not an error
  double max_pose_gap_factor = 3.0;  // a pose gap > factor x median period is an error
};

struct DatasetReport {
  std::string layout;  // "alight" or "euroc" ("" when none was found)
  std::size_t frames = 0, poses = 0, images_checked = 0;
  std::size_t frames_without_right = 0, frames_outside_poses = 0;  // skipped at replay
  std::vector<std::string> errors;                                 // "file:line: what"
  std::vector<std::string> warnings;
  bool ok() const { return errors.empty(); }
};

DatasetReport check_dataset(const std::string& dir, const DatasetCheckOptions& options = {});

// Stream folder names, in the order used by the writer and reader.
inline constexpr const char* kDatasetStreams[5] = {"cam0", "cam1", "rgb", "depth", "labels"};

}  // namespace alight::drivers
