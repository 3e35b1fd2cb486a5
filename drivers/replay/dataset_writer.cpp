// DatasetWriter (format in include/alight/drivers/dataset.hpp).
#include <cinttypes>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "alight/drivers/dataset.hpp"

namespace alight::drivers {

namespace fs = std::filesystem;

DatasetWriter::~DatasetWriter() {
  (void)close();
}

Status DatasetWriter::open(const std::string& dir, const RigCalibration& calib,
                           const Config& config, std::unique_ptr<DatasetWriter>* out) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    return Status::make(StatusCode::kNotFound, "%s: cannot create: %s", dir.c_str(),
                        ec.message().c_str());
  if (fs::exists(dir + "/cam0/data.csv") || fs::exists(dir + "/calib.yaml"))
    return Status::make(StatusCode::kFailedPrecondition,
                        "%s: already holds a dataset; choose an empty folder", dir.c_str());
  auto w = std::unique_ptr<DatasetWriter>(new DatasetWriter());
  w->dir_ = dir;
  w->config_ = config;
  w->png_params_ = {cv::IMWRITE_PNG_COMPRESSION, config.png_compression};
  ALIGHT_RETURN_IF_ERROR(write_calibration(dir + "/calib.yaml", calib));
  const bool enabled[5] = {true, true, config.write_rgb, config.write_depth, config.write_labels};
  for (int s = 0; s < 5; ++s) {
    if (!enabled[s]) continue;
    const std::string sd = dir + "/" + kDatasetStreams[s];
    fs::create_directories(sd + "/data", ec);
    if (ec) return Status::make(StatusCode::kNotFound, "%s: cannot create", sd.c_str());
    w->csv_[s] = std::fopen((sd + "/data.csv").c_str(), "w");
    if (!w->csv_[s])
      return Status::make(StatusCode::kNotFound, "%s/data.csv: cannot create", sd.c_str());
    std::fputs("#timestamp [ns],filename\n", w->csv_[s]);
  }
  if (config.write_poses) {
    fs::create_directories(dir + "/pose", ec);
    w->pose_csv_ = std::fopen((dir + "/pose/data.csv").c_str(), "w");
    if (!w->pose_csv_)
      return Status::make(StatusCode::kNotFound, "%s/pose/data.csv: cannot create", dir.c_str());
    std::fputs("#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w,q_x,q_y,q_z\n", w->pose_csv_);
  }
  *out = std::move(w);
  return Status::ok();
}

Status DatasetWriter::write_image(int s, TimeNs stamp, const cv::Mat& image) {
  const bool tiff = s == 3 && config_.depth_format == DepthFormat::kTiffFloat;
  char name[48];
  std::snprintf(name, sizeof(name), "%" PRId64 ".%s", static_cast<std::int64_t>(stamp),
                tiff ? "tiff" : "png");
  const std::string path = dir_ + "/" + kDatasetStreams[s] + "/data/" + name;
  bool ok = false;
  if (s == 3) {
    if (image.type() != CV_32FC1)
      return Status::make(StatusCode::kInvalidArgument, "depth: expected CV_32FC1");
    if (tiff) {
      ok = cv::imwrite(path, image);
    } else {
      cv::Mat mm(image.rows, image.cols, CV_16UC1);
      for (int r = 0; r < image.rows; ++r) {
        const float* in = image.ptr<float>(r);
        std::uint16_t* o = mm.ptr<std::uint16_t>(r);
        for (int c = 0; c < image.cols; ++c) {
          const float v = in[c] * 1000.0f;
          o[c] = !(v > 0.f) ? 0 : (v >= 65535.f ? 65535 : static_cast<std::uint16_t>(v + 0.5f));
        }
      }
      ok = cv::imwrite(path, mm, png_params_);
    }
  } else {
    ok = cv::imwrite(path, image, png_params_);
  }
  if (!ok) return Status::make(StatusCode::kNotFound, "%s: cannot write", path.c_str());
  std::fprintf(csv_[s], "%" PRId64 ",%s\n", static_cast<std::int64_t>(stamp), name);
  return Status::ok();
}

Status DatasetWriter::write_frame(const Frame& f) {
  if (!csv_[0]) return Status(StatusCode::kFailedPrecondition, "dataset writer: closed");
  if (f.stamp_ns <= last_frame_ns_)
    return Status::make(
        StatusCode::kInvalidArgument, "dataset writer: frame stamp %" PRId64 " not after %" PRId64,
        static_cast<std::int64_t>(f.stamp_ns), static_cast<std::int64_t>(last_frame_ns_));
  if (f.left.empty() || f.right.empty())
    return Status(StatusCode::kInvalidArgument, "dataset writer: frame without stereo images");
  const cv::Mat* images[5] = {&f.left, &f.right, &f.rgb, &f.depth, &f.labels};
  for (int s = 0; s < 5; ++s)
    if (csv_[s] && !images[s]->empty())
      ALIGHT_RETURN_IF_ERROR(write_image(s, f.stamp_ns, *images[s]));
  last_frame_ns_ = f.stamp_ns;
  ++frames_;
  return Status::ok();
}

Status DatasetWriter::write_pose(const Pose& p) {
  if (!pose_csv_)
    return Status(StatusCode::kFailedPrecondition, "dataset writer: closed, or no write_poses");
  if (p.stamp_ns <= last_pose_ns_)
    return Status::make(
        StatusCode::kInvalidArgument, "dataset writer: pose stamp %" PRId64 " not after %" PRId64,
        static_cast<std::int64_t>(p.stamp_ns), static_cast<std::int64_t>(last_pose_ns_));
  const Eigen::Quaterniond q(p.T_W_B.linear());
  const Eigen::Vector3d t = p.T_W_B.translation();
  std::fprintf(pose_csv_, "%" PRId64 ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
               static_cast<std::int64_t>(p.stamp_ns), t.x(), t.y(), t.z(), q.w(), q.x(), q.y(),
               q.z());
  last_pose_ns_ = p.stamp_ns;
  return Status::ok();
}

Status DatasetWriter::write_ground_truth(const GroundTruthMap& map) {
  std::error_code ec;
  fs::create_directories(dir_ + "/ground_truth", ec);
  return drivers::write_ground_truth(map, dir_ + "/ground_truth");
}

Status DatasetWriter::close() {
  bool ok = true;
  for (auto& f : csv_)
    if (f) {
      ok &= std::fclose(f) == 0;
      f = nullptr;
    }
  if (pose_csv_) {
    ok &= std::fclose(pose_csv_) == 0;
    pose_csv_ = nullptr;
  }
  if (!ok) return Status::make(StatusCode::kDataLoss, "%s: error closing CSV files", dir_.c_str());
  return Status::ok();
}

}  // namespace alight::drivers
