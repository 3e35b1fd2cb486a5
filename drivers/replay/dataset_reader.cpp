// DatasetReader (formats and replay rules in include/alight/drivers/dataset.hpp).
#include <algorithm>
#include <cinttypes>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "alight/drivers/dataset.hpp"
#include "csv.hpp"

namespace alight::drivers {

using replay::CsvLine;

Status find_dataset_layout(const std::string& dir, std::string* resolved, DatasetLayout* layout) {
  for (const std::string& d : {dir, dir + "/mav0"}) {
    if (replay::file_exists(d + "/calib.yaml")) {
      *resolved = d;
      *layout = DatasetLayout::kAlight;
      return Status::ok();
    }
    if (replay::file_exists(d + "/cam0/sensor.yaml")) {
      *resolved = d;
      *layout = DatasetLayout::kEuroc;
      return Status::ok();
    }
  }
  return Status::make(StatusCode::kNotFound,
                      "%s: no dataset: neither calib.yaml (alight layout) nor cam0/sensor.yaml "
                      "(EuRoC layout), here or in mav0/",
                      dir.c_str());
}

Status DatasetReader::open(const std::string& dir, std::unique_ptr<DatasetReader>* out) {
  return open(dir, DatasetReadOptions{}, out);
}

Status DatasetReader::open_calibration(const DatasetReadOptions& opt) {
  StereoCalibration stereo;
  if (!opt.calibration.empty()) {
    ALIGHT_RETURN_IF_ERROR(
        read_stereo_calibration(opt.calibration, opt.calibration_right, &stereo));
  } else if (layout_ == DatasetLayout::kEuroc) {
    ALIGHT_RETURN_IF_ERROR(
        read_stereo_calibration(dir_ + "/cam0/sensor.yaml", dir_ + "/cam1/sensor.yaml", &stereo));
  } else {
    calib_source_ = dir_ + "/calib.yaml";
    ALIGHT_RETURN_IF_ERROR(read_calibration(calib_source_, &calib_));
    rect_.raw_left = calib_.left;
    rect_.raw_right = calib_.right;
    return Status::ok();
  }
  calib_source_ = stereo.source;
  ALIGHT_RETURN_IF_ERROR(rectify_stereo(stereo, &rect_));
  calib_ = rect_.rig;
  return Status::ok();
}

Status DatasetReader::load_poses() {
  const bool euroc = layout_ == DatasetLayout::kEuroc;
  const std::string pose_csv = replay::pose_csv_path(dir_, euroc);
  if (poses_none_) return Status::ok();
  // EuRoC's ground truth is the IMU's pose; the body frame is imu0/sensor.yaml's B.
  Transform T_IMU_B = Transform::Identity();
  if (euroc && replay::file_exists(dir_ + "/imu0/sensor.yaml")) {
    Transform T_B_IMU;
    ALIGHT_RETURN_IF_ERROR(read_euroc_T_BS(dir_ + "/imu0/sensor.yaml", &T_B_IMU));
    T_IMU_B = T_B_IMU.inverse();
  }
  std::vector<CsvLine> lines;
  bool truncated = false;
  const char* how = "no poses (a rig that does not move replays with poses=none)";
  if (!replay::read_csv(pose_csv, &lines, &truncated))
    return Status::make(StatusCode::kFailedPrecondition, "%s: missing: %s", pose_csv.c_str(), how);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    Pose p;
    std::string why = replay::parse_pose_row(lines[k], &p, euroc);
    if (why.empty() && k + 1 == lines.size() && truncated) why = "truncated last row";
    if (why.empty() && !poses_.empty() && p.stamp_ns <= poses_.back().stamp_ns)
      why =
          p.stamp_ns == poses_.back().stamp_ns ? "duplicate timestamp" : "timestamp not increasing";
    if (!why.empty()) {
      issues_.push_back(pose_csv + ":" + std::to_string(lines[k].line) + ": " + why +
                        "; row skipped");
      continue;
    }
    p.T_W_B = p.T_W_B * T_IMU_B;
    poses_.push_back(p);
  }
  if (poses_.empty())
    return Status::make(StatusCode::kFailedPrecondition, "%s: no valid rows: %s", pose_csv.c_str(),
                        how);
  return Status::ok();
}

Status DatasetReader::open(const std::string& dir, const DatasetReadOptions& opt,
                           std::unique_ptr<DatasetReader>* out) {
  auto r = std::unique_ptr<DatasetReader>(new DatasetReader());
  ALIGHT_RETURN_IF_ERROR(find_dataset_layout(dir, &r->dir_, &r->layout_));
  r->poses_none_ = opt.poses_none;
  ALIGHT_RETURN_IF_ERROR(r->open_calibration(opt));
  // Raw images that are rectified here have no rgb, depth or labels aligned with them.
  const int streams = r->layout_ == DatasetLayout::kEuroc || !opt.calibration.empty() ? 2 : 5;
  for (int s = 0; s < streams; ++s) {
    const std::string csv = r->dir_ + "/" + kDatasetStreams[s] + "/data.csv";
    std::vector<CsvLine> lines;
    bool truncated = false;
    if (!replay::read_csv(csv, &lines, &truncated)) {
      if (s == 0) return Status::make(StatusCode::kNotFound, "%s: cannot open", csv.c_str());
      if (s == 1) r->issues_.push_back(csv + ": missing; frames have no right image");
      continue;
    }
    TimeNs last = -1;
    for (std::size_t k = 0; k < lines.size(); ++k) {
      const CsvLine& l = lines[k];
      Row row;
      row.line = l.line;
      std::string why = replay::parse_image_row(l, &row.stamp_ns, &row.file);
      if (why.empty() && k + 1 == lines.size() && truncated) why = "truncated last row";
      if (why.empty() && row.stamp_ns <= last)
        why = row.stamp_ns == last ? "duplicate timestamp" : "timestamp not increasing";
      if (!why.empty()) {
        r->issues_.push_back(csv + ":" + std::to_string(l.line) + ": " + why + "; row skipped");
        continue;
      }
      last = row.stamp_ns;
      r->rows_[s].push_back(std::move(row));
    }
    // A stream is there when its CSV is (cam1) or holds rows (rgb, depth, labels).
    r->has_[s] = s < 2 || !r->rows_[s].empty();
  }
  if (!r->has_[2]) {
    // No colour camera: the left camera stands in (calibration_formats.hpp).
    r->calib_.rgb = r->calib_.left;
    r->calib_.T_RGB_S = Transform::Identity();
  }
  ALIGHT_RETURN_IF_ERROR(r->load_poses());
  // Frames are cam0 rows; other streams join by equal timestamp.
  std::size_t cursor[5] = {};
  for (std::size_t k = 0; k < r->rows_[0].size(); ++k) {
    Entry e;
    e.stamp_ns = r->rows_[0][k].stamp_ns;
    e.row[0] = static_cast<int>(k);
    for (int s = 1; s < 5; ++s) {
      auto& rows = r->rows_[s];
      while (cursor[s] < rows.size() && rows[cursor[s]].stamp_ns < e.stamp_ns) ++cursor[s];
      if (cursor[s] < rows.size() && rows[cursor[s]].stamp_ns == e.stamp_ns)
        e.row[s] = static_cast<int>(cursor[s]);
    }
    if (r->has_[1] && e.row[1] < 0) {
      ++r->skipped_no_right_;
      continue;
    }
    if (!r->poses_.empty() &&
        (e.stamp_ns < r->poses_.front().stamp_ns || e.stamp_ns > r->poses_.back().stamp_ns)) {
      ++r->skipped_no_pose_;
      continue;
    }
    r->frames_.push_back(e);
  }
  if (r->skipped_no_right_ > 0)
    r->issues_.push_back(r->dir_ + "/cam0/data.csv: " + std::to_string(r->skipped_no_right_) +
                         " rows without a cam1 image of the same timestamp; skipped");
  if (r->skipped_no_pose_ > 0)
    r->issues_.push_back(r->dir_ + "/cam0/data.csv: " + std::to_string(r->skipped_no_pose_) +
                         " rows outside the poses' time range; skipped");
  *out = std::move(r);
  return Status::ok();
}

bool DatasetReader::pose_at(TimeNs t, Pose* out) const {
  if (poses_.empty()) return false;
  auto it = std::lower_bound(poses_.begin(), poses_.end(), t,
                             [](const Pose& p, TimeNs v) { return p.stamp_ns < v; });
  if (it == poses_.end()) {
    *out = poses_.back();
  } else if (it->stamp_ns == t || it == poses_.begin()) {
    *out = *it;
  } else {
    const Pose& a = *(it - 1);
    const Pose& b = *it;
    const double u =
        static_cast<double>(t - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
    const Eigen::Quaterniond qa(a.T_W_B.linear()), qb(b.T_W_B.linear());
    out->T_W_B = Transform::Identity();
    out->T_W_B.linear() = qa.slerp(u, qb).toRotationMatrix();
    out->T_W_B.translation() = (1.0 - u) * a.T_W_B.translation() + u * b.T_W_B.translation();
  }
  out->stamp_ns = t;
  return true;
}

Status DatasetReader::load_image(int s, int row_index, int flags, cv::Mat& out) {
  const Row& row = rows_[s][row_index];
  const std::string path = dir_ + "/" + kDatasetStreams[s] + "/data/" + row.file;
  // A folder opens as a stream too, and its end lies at LLONG_MAX: only a regular file is read.
  std::ifstream in;
  if (replay::file_exists(path)) in.open(path, std::ios::binary | std::ios::ate);
  if (!in.is_open() || !in)
    return Status::make(StatusCode::kDataLoss, "%s/%s/data.csv:%d: image %s missing", dir_.c_str(),
                        kDatasetStreams[s], row.line, row.file.c_str());
  const std::streamsize size = in.tellg();
  in.seekg(0);
  file_buffer_.resize(static_cast<std::size_t>(std::max<std::streamsize>(size, 0)));
  if (size <= 0 || !in.read(reinterpret_cast<char*>(file_buffer_.data()), size))
    return Status::make(StatusCode::kDataLoss, "%s/%s/data.csv:%d: image %s empty or unreadable",
                        dir_.c_str(), kDatasetStreams[s], row.line, row.file.c_str());
  // imdecode leaves `out` untouched when no decoder accepts the bytes or the header is bad,
  // and `out` holds the previous frame's image (its buffer is reused): check the signature
  // first, or a garbage file would replay the previous image silently.
  static const unsigned char kPng[16] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n',
                                         0,    0,   0,   13,  'I',  'H',  'D',  'R'};
  const std::size_t n = file_buffer_.size();
  const unsigned char* b = file_buffer_.data();
  const bool png = n > 24 && std::equal(kPng, kPng + 16, b);
  const bool tiff = n > 8 && ((b[0] == 'I' && b[1] == 'I' && b[2] == 42 && b[3] == 0) ||
                              (b[0] == 'M' && b[1] == 'M' && b[2] == 0 && b[3] == 42));
  if (png || tiff) cv::imdecode(file_buffer_, flags, &out);
  if (!(png || tiff) || out.empty())
    return Status::make(StatusCode::kDataLoss, "%s/%s/data.csv:%d: image %s corrupt or truncated",
                        dir_.c_str(), kDatasetStreams[s], row.line, row.file.c_str());
  return Status::ok();
}

Status DatasetReader::read(std::size_t i, Frame& out) {
  if (i >= frames_.size())
    return Status::make(StatusCode::kOutOfRange, "%s: frame %zu of %zu", dir_.c_str(), i,
                        frames_.size());
  const Entry& e = frames_[i];
  out.seq = i;
  out.stamp_ns = e.stamp_ns;
  auto check = [&](int s, const cv::Mat& m, const PinholeCamera& cam, int type) -> Status {
    if (m.cols != cam.width || m.rows != cam.height || m.type() != type)
      return Status::make(StatusCode::kDataLoss,
                          "%s/%s/data.csv:%d: image %s is %dx%d type %d; the calibration says "
                          "%dx%d",
                          dir_.c_str(), kDatasetStreams[s], rows_[s][e.row[s]].line,
                          rows_[s][e.row[s]].file.c_str(), m.cols, m.rows, m.type(), cam.width,
                          cam.height);
    return Status::ok();
  };
  if (rect_.remap) {
    // Raw images, undistorted and rectified with the maps computed at open.
    ALIGHT_RETURN_IF_ERROR(load_image(0, e.row[0], cv::IMREAD_GRAYSCALE, raw_[0]));
    ALIGHT_RETURN_IF_ERROR(check(0, raw_[0], rect_.raw_left, CV_8UC1));
    cv::remap(raw_[0], out.left, rect_.left_map1, rect_.left_map2, cv::INTER_LINEAR);
  } else {
    ALIGHT_RETURN_IF_ERROR(load_image(0, e.row[0], cv::IMREAD_GRAYSCALE, out.left));
    ALIGHT_RETURN_IF_ERROR(check(0, out.left, calib_.left, CV_8UC1));
  }
  if (e.row[1] >= 0 && rect_.remap) {
    ALIGHT_RETURN_IF_ERROR(load_image(1, e.row[1], cv::IMREAD_GRAYSCALE, raw_[1]));
    ALIGHT_RETURN_IF_ERROR(check(1, raw_[1], rect_.raw_right, CV_8UC1));
    cv::remap(raw_[1], out.right, rect_.right_map1, rect_.right_map2, cv::INTER_LINEAR);
  } else if (e.row[1] >= 0) {
    ALIGHT_RETURN_IF_ERROR(load_image(1, e.row[1], cv::IMREAD_GRAYSCALE, out.right));
    ALIGHT_RETURN_IF_ERROR(check(1, out.right, calib_.right, CV_8UC1));
  } else {
    out.right.release();
  }
  if (e.row[2] >= 0) {
    ALIGHT_RETURN_IF_ERROR(load_image(2, e.row[2], cv::IMREAD_COLOR, out.rgb));
    ALIGHT_RETURN_IF_ERROR(check(2, out.rgb, calib_.rgb, CV_8UC3));
  } else {
    out.rgb.release();
  }
  if (e.row[3] >= 0) {
    const bool tiff =
        rows_[3][e.row[3]].file.ends_with(".tiff") || rows_[3][e.row[3]].file.ends_with(".tif");
    if (tiff) {
      ALIGHT_RETURN_IF_ERROR(load_image(3, e.row[3], cv::IMREAD_UNCHANGED, out.depth));
    } else {
      ALIGHT_RETURN_IF_ERROR(load_image(3, e.row[3], cv::IMREAD_UNCHANGED, depth_u16_));
      if (depth_u16_.type() != CV_16UC1)
        return Status::make(StatusCode::kDataLoss, "%s/depth/data.csv:%d: %s is not 16-bit",
                            dir_.c_str(), rows_[3][e.row[3]].line, rows_[3][e.row[3]].file.c_str());
      depth_u16_.convertTo(out.depth, CV_32FC1, 0.001);
    }
    ALIGHT_RETURN_IF_ERROR(check(3, out.depth, calib_.left, CV_32FC1));
  } else {
    out.depth.release();
  }
  if (e.row[4] >= 0) {
    ALIGHT_RETURN_IF_ERROR(load_image(4, e.row[4], cv::IMREAD_GRAYSCALE, out.labels));
    ALIGHT_RETURN_IF_ERROR(check(4, out.labels, calib_.rgb, CV_8UC1));
  } else {
    out.labels.release();
  }
  if (!pose_at(e.stamp_ns, &out.pose)) {
    out.pose.stamp_ns = e.stamp_ns;
    out.pose.T_W_B = Transform::Identity();
  }
  return Status::ok();
}

}  // namespace alight::drivers
