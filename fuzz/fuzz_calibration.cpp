// libFuzzer target for the calibration readers (calibration_formats.hpp): the first byte picks
// the format ('k' Kalibr camchain, 'e' EuRoC sensor.yaml, 'r' ROS camera_info; the right
// camera of a pair is a fixed valid file) and the rest is the file. Any text must give either
// a calibration or an error that names a file, and never a crash, an uncaught exception, a
// sanitizer report or a hang; a calibration that reads is also rectified. Built and run by
// tools/fuzz.sh, seeded with fuzz/corpus/calibration/.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include "alight/drivers/calibration_formats.hpp"

namespace {

std::string write_file(const char* name, const char* data, std::size_t size) {
  static const std::string dir = [] {
    char tmpl[] = "/tmp/alight_fuzz_calib_XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    return std::string(d ? d : "/tmp");
  }();
  const std::string path = dir + "/" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) __builtin_trap();
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}

const char kEurocRight[] =
    "sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0, 0.11, 0, 1, 0, 0, 0, 0, "
    "1, 0, 0, 0, 0, 1]\nrate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\n"
    "intrinsics: [458.6, 457.3, 367.2, 248.4]\ndistortion_model: radial-tangential\n"
    "distortion_coefficients: [-0.28, 0.07, 0.0002, 0.00002]\n";
const char kRosRight[] =
    "image_width: 752\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [458.6, 0, "
    "367.2, 0, 457.3, 248.4, 0, 0, 1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: "
    "{rows: 1, cols: 5, data: [-0.28, 0.07, 0.0002, 0.00002, 0]}\nrectification_matrix: {rows: "
    "3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\nprojection_matrix: {rows: 3, cols: 4, data: "
    "[435.2, 0, 367.4, -47.9, 0, 435.2, 252.2, 0, 0, 0, 1, 0]}\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const char kind = static_cast<char>(data[0]);
  const std::string left =
      write_file("left.yaml", reinterpret_cast<const char*>(data) + 1, size - 1);
  std::string right;
  if (kind == 'e') right = write_file("right.yaml", kEurocRight, sizeof kEurocRight - 1);
  if (kind == 'r') right = write_file("right.yaml", kRosRight, sizeof kRosRight - 1);
  alight::drivers::StereoCalibration calib;
  const alight::Status s = alight::drivers::read_stereo_calibration(left, right, &calib);
  if (!s.is_ok()) {
    // The error names the file it is about: the fuzzed one, or the fixed right one when the
    // fuzzed text reads as another format than that file's (a left file with T_BS is EuRoC's).
    if (std::strstr(s.message(), "left.yaml") == nullptr &&
        std::strstr(s.message(), "right.yaml") == nullptr)
      __builtin_trap();
    return 0;
  }
  // Rectification maps cost 12 bytes per pixel: leave the largest images out.
  if (static_cast<double>(calib.left.camera.width) * calib.left.camera.height > 2e6) return 0;
  alight::drivers::StereoRectification rect;
  (void)alight::drivers::rectify_stereo(calib, &rect);
  return 0;
}
