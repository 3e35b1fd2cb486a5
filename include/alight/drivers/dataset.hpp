// Recorded datasets: the on-disk format, its writer, its reader and its checker.
//
// ==Format== (EuRoC/ASL-like; full description in docs/simulator.md)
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
//
// ==Thread safety== one writer or reader per thread. ==Memory== the reader holds the CSV
// indices (a few hundred bytes per frame) and reuses the Frame's image buffers; the image
// decoder itself allocates.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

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
  // Appends to pose/data.csv; stamps must increase strictly.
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

class DatasetReader {
 public:
  // Opens DIR. Fails only if calib.yaml or cam0/data.csv is missing or bad; malformed CSV
  // rows elsewhere are skipped and listed in issues().
  static Status open(const std::string& dir, std::unique_ptr<DatasetReader>* out);

  const RigCalibration& calibration() const { return calib_; }
  std::size_t num_frames() const { return frames_.size(); }
  TimeNs frame_stamp_ns(std::size_t i) const { return frames_[i].stamp_ns; }
  const std::vector<Pose>& poses() const { return poses_; }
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
  std::string dir_;
  RigCalibration calib_;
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
  double max_pose_gap_factor = 3.0;  // a pose gap > factor x median period is an error
};

struct DatasetReport {
  std::size_t frames = 0, poses = 0, images_checked = 0;
  std::vector<std::string> errors;  // "file:line: what"
  std::vector<std::string> warnings;
  bool ok() const { return errors.empty(); }
};

DatasetReport check_dataset(const std::string& dir, const DatasetCheckOptions& options = {});

// Stream folder names, in the order used by the writer and reader.
inline constexpr const char* kDatasetStreams[5] = {"cam0", "cam1", "rgb", "depth", "labels"};

}  // namespace alight::drivers
