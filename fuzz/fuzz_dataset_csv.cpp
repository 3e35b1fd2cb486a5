// libFuzzer target for the recorded-dataset CSV readers (dataset.hpp): the checker behind
// `alight dataset check` (check_dataset) and the reader behind replay_source
// (DatasetReader::open, then read() on the first frames).
//
// Input: the first byte picks the layout and options ('a' alight, 'e' EuRoC, upper case with
// poses=none; any other byte: bit 0 EuRoC, bit 1 poses=none); the rest is the dataset's CSV
// files, one after the other, each ended by a line "%%": alight's cam0, cam1, pose, rgb, depth
// and labels data.csv, or EuRoC's cam0/data.csv, cam1/data.csv and
// state_groundtruth_estimate0/data.csv. A file whose turn does not come is absent. The
// calibration (calib.yaml, or the two sensor.yaml) is a fixed valid one, and each stream's
// data/ folder holds the same few small images, good and bad, that the rows may name: g8.png
// (8-bit grey, the calibration's size), c8.png (colour), g16.png (16-bit), f32.tiff (float),
// f32.png (a float TIFF named .png), g16.tiff, small.png (the wrong size), bad.png (not an
// image) and cut.png (a truncated PNG).
//
// Oracle: never a crash, an uncaught exception, a sanitizer report or a hang; every error,
// warning and skipped-row note names a file of the dataset, and a line number it gives is a
// line of that file; and the two agree: a dataset that the checker passes (images decoded) is
// one that the reader opens, replays at least one frame of, and reads every frame of.
// Built and run by tools/fuzz.sh, seeded with fuzz/corpus/dataset_csv/.
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "alight/drivers/dataset.hpp"

namespace {

using alight::drivers::DatasetReader;

void write_file(const std::string& path, const char* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) __builtin_trap();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
}
void write_file(const std::string& path, const std::string& text) {
  write_file(path, text.data(), text.size());
}
void make_dir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) != 0 && errno != EEXIST) __builtin_trap();
}

constexpr int kW = 32, kH = 24;  // every camera of the fixed calibrations

const char kCalib[] =
    "cam0: {width: 32, height: 24, fx: 30, fy: 30, cx: 15.5, cy: 11.5, distortion: [0, 0, 0, 0, "
    "0]}\n"
    "cam1: {width: 32, height: 24, fx: 30, fy: 30, cx: 15.5, cy: 11.5, distortion: [0, 0, 0, 0, "
    "0]}\n"
    "rgb: {width: 32, height: 24, fx: 30, fy: 30, cx: 15.5, cy: 11.5, distortion: [0, 0, 0, 0, "
    "0]}\n"
    "baseline_m: 0.05\n"
    "T_RGB_S: [1, 0, 0, 0.02, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    "T_B_S: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n";

std::string sensor_yaml(double tx) {
  return "sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0, " +
         std::to_string(tx) +
         ", 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\nrate_hz: 20\nresolution: [32, 24]\n"
         "camera_model: pinhole\nintrinsics: [30.1, 30.0, 15.4, 11.6]\n"
         "distortion_model: radial-tangential\n"
         "distortion_coefficients: [-0.28, 0.07, 0.0002, 0.00002]\n";
}

// The images every stream's data/ folder holds.
void write_images(const std::string& dir) {
  make_dir(dir);
  cv::Mat g8(kH, kW, CV_8UC1), c8(kH, kW, CV_8UC3), g16(kH, kW, CV_16UC1), f32(kH, kW, CV_32FC1);
  cv::randu(g8, 0, 255);
  cv::randu(c8, 0, 255);
  cv::randu(g16, 0, 20000);
  cv::randu(f32, 0.5, 20.0);
  if (!cv::imwrite(dir + "/g8.png", g8) || !cv::imwrite(dir + "/c8.png", c8) ||
      !cv::imwrite(dir + "/g16.png", g16) || !cv::imwrite(dir + "/f32.tiff", f32) ||
      !cv::imwrite(dir + "/g16.tiff", g16) || !cv::imwrite(dir + "/small.png", g8.rowRange(0, 8)))
    __builtin_trap();
  if (std::rename((dir + "/f32.tiff").c_str(), (dir + "/f32.png").c_str()) != 0) __builtin_trap();
  if (!cv::imwrite(dir + "/f32.tiff", f32)) __builtin_trap();
  write_file(dir + "/bad.png", "not an image\n");
  std::vector<unsigned char> png;
  cv::imencode(".png", g8, png);
  write_file(dir + "/cut.png", reinterpret_cast<const char*>(png.data()), png.size() / 2);
}

struct Layout {
  std::string dir;                 // what check_dataset and DatasetReader::open are given
  std::string root;                // the folder that holds cam0/
  std::vector<std::string> files;  // the fuzzed CSV files, in input order
};

Layout make_layout(const std::string& base, bool euroc) {
  Layout l;
  if (euroc) {
    // A sequence folder: the reader finds mav0/ in it.
    l.dir = base + "/euroc";
    l.root = l.dir + "/mav0";
    make_dir(l.dir);
    make_dir(l.root);
    for (const char* s : {"cam0", "cam1", "state_groundtruth_estimate0"})
      make_dir(l.root + "/" + s);
    write_file(l.root + "/cam0/sensor.yaml", sensor_yaml(0));
    write_file(l.root + "/cam1/sensor.yaml", sensor_yaml(0.11));
    for (const char* s : {"cam0", "cam1"}) write_images(l.root + "/" + s + "/data");
    l.files = {l.root + "/cam0/data.csv", l.root + "/cam1/data.csv",
               l.root + "/state_groundtruth_estimate0/data.csv"};
  } else {
    l.dir = l.root = base + "/alight";
    make_dir(l.root);
    write_file(l.root + "/calib.yaml", kCalib, sizeof kCalib - 1);
    make_dir(l.root + "/pose");
    for (const char* s : alight::drivers::kDatasetStreams) {
      make_dir(l.root + "/" + s);
      write_images(l.root + "/" + s + "/data");
    }
    l.files = {l.root + "/cam0/data.csv", l.root + "/cam1/data.csv",  l.root + "/pose/data.csv",
               l.root + "/rgb/data.csv",  l.root + "/depth/data.csv", l.root + "/labels/data.csv"};
  }
  return l;
}

const Layout& layout(bool euroc) {
  static const std::string base = [] {
    char tmpl[] = "/tmp/alight_fuzz_dataset_XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    if (!d) __builtin_trap();
    cv::setNumThreads(1);
    return std::string(d);
  }();
  static const Layout alight_layout = make_layout(base, false);
  static const Layout euroc_layout = make_layout(base, true);
  return euroc ? euroc_layout : alight_layout;
}

// The lines of each file as written: a line number in a message must be one of them.
struct Written {
  std::string path;
  int lines = 0;
};

// A message must start with a file of the dataset (its folder, for the folder-wide ones), and
// "FILE:N:" must give a line N of that file.
void check_message(const std::string& m, const Layout& l, const std::vector<Written>& written) {
  if (m.compare(0, l.dir.size(), l.dir) != 0) {
    std::fprintf(stderr, "message names no file of the dataset: %s\n", m.c_str());
    __builtin_trap();
  }
  for (const Written& w : written) {
    if (m.compare(0, w.path.size(), w.path) != 0 || m.size() <= w.path.size() + 1 ||
        m[w.path.size()] != ':' || m[w.path.size() + 1] < '0' || m[w.path.size() + 1] > '9')
      continue;
    const long line = std::strtol(m.c_str() + w.path.size() + 1, nullptr, 10);
    if (line < 1 || line > w.lines) {
      std::fprintf(stderr, "line %ld is not a line of %s (%d lines): %s\n", line, w.path.c_str(),
                   w.lines, m.c_str());
      __builtin_trap();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const unsigned char mode = data[0];
  bool euroc = (mode & 1) != 0, poses_none = (mode & 2) != 0;
  if (mode == 'a' || mode == 'e' || mode == 'A' || mode == 'E') {
    euroc = mode == 'e' || mode == 'E';
    poses_none = mode == 'A' || mode == 'E';
  }
  const Layout& l = layout(euroc);
  for (const std::string& f : l.files) ::unlink(f.c_str());

  // Split the rest at each "%%" line; each piece keeps its own line ends.
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::vector<Written> written;
  std::size_t pos = 0;
  while (pos < text.size() && written.size() < l.files.size()) {
    std::size_t sep = pos;
    for (;;) {
      sep = text.find("%%\n", sep);
      if (sep == std::string::npos || sep == pos || text[sep - 1] == '\n') break;
      ++sep;
    }
    const std::size_t end = sep == std::string::npos ? text.size() : sep;
    const std::string piece = text.substr(pos, end - pos);
    Written w{l.files[written.size()], 0};
    for (char c : piece) w.lines += c == '\n';
    if (!piece.empty() && piece.back() != '\n') ++w.lines;
    write_file(w.path, piece);
    written.push_back(w);
    pos = sep == std::string::npos ? text.size() : sep + 3;
  }

  alight::drivers::DatasetCheckOptions copt;
  copt.poses_none = poses_none;
  const alight::drivers::DatasetReport rep = alight::drivers::check_dataset(l.dir, copt);
  for (const std::string& m : rep.errors) check_message(m, l, written);
  for (const std::string& m : rep.warnings) check_message(m, l, written);

  alight::drivers::DatasetReadOptions ropt;
  ropt.poses_none = poses_none;
  std::unique_ptr<DatasetReader> reader;
  const alight::Status s = DatasetReader::open(l.dir, ropt, &reader);
  if (!s.is_ok()) {
    check_message(s.message(), l, written);
    if (rep.ok()) {
      std::fprintf(stderr, "the checker passes what the reader refuses: %s\n", s.message());
      __builtin_trap();
    }
    return 0;
  }
  for (const std::string& m : reader->issues()) check_message(m, l, written);
  const std::size_t n = reader->num_frames();
  if (n > rep.frames) __builtin_trap();
  if (rep.ok() && n == 0) {
    std::fprintf(stderr, "the checker passes a dataset with no frame to replay (%zu rows)\n",
                 rep.frames);
    __builtin_trap();
  }
  alight::Frame frame;
  for (std::size_t i = 0; i < n && i < 8; ++i) {
    const alight::Status r = reader->read(i, frame);
    if (!r.is_ok()) {
      check_message(r.message(), l, written);
      if (rep.ok()) {
        std::fprintf(stderr, "the checker passes a frame the reader cannot read: %s\n",
                     r.message());
        __builtin_trap();
      }
    }
  }
  return 0;
}
