// Helpers shared by the driver tests: small scenarios and a byte hash.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "alight/drivers/scenario.hpp"
#include "alight/frame.hpp"

namespace alight::drivers::testing {

// A flat outdoor world without walls or obstacles, camera looking down, small images.
inline Scenario flat_scenario(int width = 80, int height = 60) {
  Scenario s;
  s.name = "flat";
  s.world.size_m = {10.0, 6.0};
  s.world.indoor = false;
  s.world.walls = false;
  s.rig.width = s.rig.rgb_width = width;
  s.rig.height = s.rig.rgb_height = height;
  const double scale = width / 640.0;
  s.rig.fx = s.rig.fy = 430.0 * scale;
  s.rig.cx = (width - 1) / 2.0;
  s.rig.cy = (height - 1) / 2.0;
  s.rig.rgb_fx = s.rig.rgb_fy = 470.0 * scale;
  s.rig.rgb_cx = s.rig.cx + 1.3;
  s.rig.rgb_cy = s.rig.cy - 0.8;
  s.path.type = PathType::kWaypoints;
  s.path.points = {{{2.0, 3.0, 2.0}}, {{8.0, 3.0, 2.0}}};
  s.image_noise = 0.0;
  return s;
}

// flat_scenario at 64 x 48 with sensor noise and six boxes and cylinders: the small recorded
// dataset the dataset and driver-stage tests write and replay.
inline Scenario recording_scenario() {
  Scenario s = flat_scenario(64, 48);
  s.image_noise = 2.0;
  ObstacleGenerator g;
  g.count = 6;
  g.types = {ObstacleType::kBox, ObstacleType::kCylinder};
  s.generators.push_back(g);
  return s;
}

// FNV-1a over bytes.
inline std::uint64_t fnv1a(const void* data, std::size_t n,
                           std::uint64_t h = 1469598103934665603ULL) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ULL;
  return h;
}

inline std::uint64_t hash_mat(const cv::Mat& m, std::uint64_t h) {
  for (int r = 0; r < m.rows; ++r) h = fnv1a(m.ptr(r), m.cols * m.elemSize(), h);
  return h;
}

inline std::uint64_t hash_frame(const Frame& f, std::uint64_t h = 1469598103934665603ULL) {
  for (const cv::Mat* m : {&f.left, &f.right, &f.rgb, &f.depth, &f.labels}) h = hash_mat(*m, h);
  const Eigen::Matrix4d T = f.pose.T_W_B.matrix();
  h = fnv1a(T.data(), sizeof(double) * 16, h);
  return fnv1a(&f.stamp_ns, sizeof(f.stamp_ns), h);
}

inline bool same_bytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int r = 0; r < a.rows; ++r)
    if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
  return true;
}

// A fresh temporary folder, removed by the destructor.
struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& tag) {
    path = std::filesystem::temp_directory_path() /
           ("alight_" + tag + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string str() const { return path.string(); }
};

}  // namespace alight::drivers::testing
