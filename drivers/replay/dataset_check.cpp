// check_dataset: validates a dataset folder (either layout) and names the file and line of
// every problem.
#include <algorithm>
#include <cinttypes>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "alight/drivers/dataset.hpp"
#include "csv.hpp"

namespace alight::drivers {

using replay::CsvLine;

DatasetReport check_dataset(const std::string& dir_in, const DatasetCheckOptions& opt) {
  DatasetReport rep;
  auto err = [&](const std::string& where, const std::string& what) {
    rep.errors.push_back(where + ": " + what);
  };
  std::string dir;
  DatasetLayout layout = DatasetLayout::kAlight;
  if (Status s = find_dataset_layout(dir_in, &dir, &layout); !s.is_ok()) {
    rep.errors.push_back(s.message());
    return rep;
  }
  const bool euroc = layout == DatasetLayout::kEuroc;
  rep.layout = euroc ? "euroc" : "alight";
  // The cameras as captured (the images on disk have their sizes).
  RigCalibration calib;
  Status cs;
  std::string calib_name = "calib.yaml";
  if (euroc) {
    calib_name = "sensor.yaml";
    StereoCalibration stereo;
    StereoRectification rect;
    cs = read_stereo_calibration(dir + "/cam0/sensor.yaml", dir + "/cam1/sensor.yaml", &stereo);
    if (cs.is_ok()) cs = rectify_stereo(stereo, &rect);
    calib.left = rect.raw_left;
    calib.right = rect.raw_right;
    if (cs.is_ok() && replay::file_exists(dir + "/imu0/sensor.yaml")) {
      Transform T;
      cs = read_euroc_T_BS(dir + "/imu0/sensor.yaml", &T);
    }
  } else {
    cs = read_calibration(dir + "/calib.yaml", &calib);
  }
  const bool have_calib = cs.is_ok();
  if (!have_calib) rep.errors.push_back(cs.message());

  std::vector<TimeNs> stamps[5];
  std::vector<int> lines_of[5];
  bool have_csv[5] = {};
  for (int s = 0; s < (euroc ? 2 : 5); ++s) {
    const std::string csv = dir + "/" + kDatasetStreams[s] + "/data.csv";
    std::vector<CsvLine> lines;
    bool truncated = false;
    if (!replay::read_csv(csv, &lines, &truncated)) {
      if (s < 2) err(csv, "missing (required stream)");
      continue;
    }
    have_csv[s] = true;
    if (truncated)
      err(csv + ":" + std::to_string(lines.empty() ? 1 : lines.back().line),
          "last row has no line end (truncated file?)");
    const PinholeCamera& cam = (s == 0 || s == 3) ? calib.left : (s == 1 ? calib.right : calib.rgb);
    TimeNs last = -1;
    for (const CsvLine& l : lines) {
      const std::string where = csv + ":" + std::to_string(l.line);
      TimeNs t = 0;
      std::string file;
      const std::string why = replay::parse_image_row(l, &t, &file);
      if (!why.empty()) {
        err(where, why);
        continue;
      }
      if (t == last)
        err(where, "duplicate timestamp " + std::to_string(t));
      else if (t < last)
        err(where, "unsorted timestamp " + std::to_string(t) + " after " + std::to_string(last));
      last = std::max(last, t);
      stamps[s].push_back(t);
      lines_of[s].push_back(l.line);
      const std::string path = dir + "/" + kDatasetStreams[s] + "/data/" + file;
      if (!replay::file_exists(path)) {
        err(where, "missing image " + path);
        continue;
      }
      if (!opt.decode_images) continue;
      const cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
      ++rep.images_checked;
      if (img.empty()) {
        err(where, "corrupt or truncated image " + path);
        continue;
      }
      // Depth is read as its name says: a .tif/.tiff is float metres, anything else 16-bit mm.
      const bool tiff = file.ends_with(".tiff") || file.ends_with(".tif");
      const int want_type = s == 2 ? CV_8UC3 : (s == 3 ? (tiff ? CV_32FC1 : CV_16UC1) : CV_8UC1);
      if (img.type() != want_type)
        err(where, "image " + file + " has the wrong pixel type" +
                       (s == 3 ? std::string(tiff ? " (a .tiff depth is 32-bit float metres)"
                                                  : " (a depth image not named .tiff is 16-bit mm)")
                               : std::string()));
      if (have_calib && (img.cols != cam.width || img.rows != cam.height))
        err(where, "image " + file + " is " + std::to_string(img.cols) + "x" +
                       std::to_string(img.rows) + ", " + calib_name + " says " +
                       std::to_string(cam.width) + "x" + std::to_string(cam.height));
    }
  }
  rep.frames = stamps[0].size();
  // The right image must exist for every left one (EuRoC: the replay skips those frames). A
  // cam1/data.csv without rows leaves every frame without one.
  std::vector<bool> replayed(stamps[0].size(), true);
  {
    const std::set<TimeNs> right(stamps[1].begin(), stamps[1].end());
    for (std::size_t k = 0; k < stamps[0].size(); ++k)
      if (have_csv[1] && !right.count(stamps[0][k])) {
        replayed[k] = false;
        ++rep.frames_without_right;
        if (!euroc)
          err(dir + "/cam0/data.csv:" + std::to_string(lines_of[0][k]),
              "no cam1 image with timestamp " + std::to_string(stamps[0][k]));
      }
    if (euroc && rep.frames_without_right > 0)
      rep.warnings.push_back(dir + "/cam0/data.csv: " + std::to_string(rep.frames_without_right) +
                             " rows have no cam1 image of the same timestamp (skipped at replay)");
  }
  // Poses.
  const std::string pose_csv = replay::pose_csv_path(dir, euroc);
  std::vector<CsvLine> lines;
  bool truncated = false;
  std::vector<TimeNs> pt;
  std::vector<int> pl;
  if (!replay::read_csv(pose_csv, &lines, &truncated)) {
    if (opt.poses_none)
      rep.warnings.push_back(pose_csv + ": missing (replay with poses=none: T_W_B = identity)");
    else
      err(pose_csv, "missing (a dataset without poses replays only with poses=none)");
  } else {
    if (truncated)
      err(pose_csv + ":" + std::to_string(lines.empty() ? 1 : lines.back().line),
          "last row has no line end (truncated file?)");
    TimeNs last = -1;
    for (const CsvLine& l : lines) {
      Pose p;
      const std::string where = pose_csv + ":" + std::to_string(l.line);
      const std::string why = replay::parse_pose_row(l, &p, euroc);
      if (!why.empty()) {
        err(where, why);
        continue;
      }
      if (p.stamp_ns == last)
        err(where, "duplicate timestamp " + std::to_string(p.stamp_ns));
      else if (p.stamp_ns < last)
        err(where, "unsorted timestamp " + std::to_string(p.stamp_ns));
      if (p.stamp_ns > last) {
        pt.push_back(p.stamp_ns);
        pl.push_back(l.line);
      }
      last = std::max(last, p.stamp_ns);
    }
    rep.poses = pt.size();
    if (pt.size() >= 3) {
      std::vector<TimeNs> dts;
      for (std::size_t k = 1; k < pt.size(); ++k) dts.push_back(pt[k] - pt[k - 1]);
      std::vector<TimeNs> sorted = dts;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const double median = static_cast<double>(sorted[sorted.size() / 2]);
      for (std::size_t k = 0; k < dts.size(); ++k)
        if (static_cast<double>(dts[k]) > opt.max_pose_gap_factor * median)
          err(pose_csv + ":" + std::to_string(pl[k + 1]),
              "pose gap of " + std::to_string(dts[k] / 1'000'000) + " ms after line " +
                  std::to_string(pl[k]) + " (median period " +
                  std::to_string(static_cast<long long>(median / 1e6)) + " ms)");
    } else if (pt.empty()) {
      err(pose_csv, "no poses");
    }
    if (!pt.empty())
      for (std::size_t k = 0; k < stamps[0].size(); ++k)
        if (stamps[0][k] < pt.front() || stamps[0][k] > pt.back()) {
          replayed[k] = false;
          ++rep.frames_outside_poses;
          if (!euroc)
            err(dir + "/cam0/data.csv:" + std::to_string(lines_of[0][k]),
                "frame " + std::to_string(stamps[0][k]) + " outside the pose time range");
        }
    // EuRoC's ground truth starts after the cameras and ends before them.
    if (euroc && rep.frames_outside_poses > 0)
      rep.warnings.push_back(dir + "/cam0/data.csv: " + std::to_string(rep.frames_outside_poses) +
                             " frames outside the ground truth's time range (skipped at replay)");
  }
  if (euroc) {
    // No ground-truth map in an EuRoC folder.
  } else if (replay::file_exists(dir + "/ground_truth/map.yaml")) {
    GroundTruthMap gt;
    const Status s = read_ground_truth(dir + "/ground_truth", &gt);
    if (!s) rep.errors.push_back(s.message());
  } else {
    rep.warnings.push_back(dir + "/ground_truth: none (fine for recorded sets)");
  }
  if (rep.frames == 0) {
    err(dir + "/cam0/data.csv", "no frames");
  } else if (std::find(replayed.begin(), replayed.end(), true) == replayed.end()) {
    // The replay would have nothing to play (replay_source refuses such a dataset).
    err(dir + "/cam0/data.csv",
        "no frame to replay: each of its " + std::to_string(rep.frames) +
            " rows has no cam1 image of the same timestamp or lies outside the poses' time range");
  }
  return rep;
}

}  // namespace alight::drivers
