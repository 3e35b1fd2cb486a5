// The vocabulary of alight: time, frames of reference, poses, cameras and classes.
//
// Conventions (see ../shared/DESIGN.md):
//  - T_A_B maps points from frame B into frame A; point sets are named points_A.
//  - Frames: W (world = map, z up against gravity), B (body), S (left stereo camera,
//    x right, y down, z forward), RGB (colour camera, same axis convention as S).
//  - SI units everywhere; radians in code, degrees only in configuration (`_deg`).
//  - The engine's clock is integer nanoseconds.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string_view>

namespace alight {

using TimeNs = std::int64_t;  // nanoseconds, monotonic or recorded sensor time
constexpr TimeNs kNsPerMs = 1'000'000;
constexpr TimeNs kNsPerSec = 1'000'000'000;

using Transform = Eigen::Isometry3d;  // a rigid transform T_A_B

// A timestamped odometry pose of the body in the world.
struct Pose {
  TimeNs stamp_ns = 0;
  Transform T_W_B = Transform::Identity();
};

// A pinhole camera with plumb-bob (OpenCV k1 k2 p1 p2 k3) distortion.
struct PinholeCamera {
  int width = 640;
  int height = 480;
  double fx = 500.0, fy = 500.0;
  double cx = 319.5, cy = 239.5;
  std::array<double, 5> distortion{0, 0, 0, 0, 0};

  // Projects a point in this camera's frame to pixel coordinates (no distortion).
  // Returns false for points at or behind the image plane.
  bool project(const Eigen::Vector3d& p, double& u, double& v) const {
    if (p.z() <= 1e-9) return false;
    u = fx * p.x() / p.z() + cx;
    v = fy * p.y() / p.z() + cy;
    return true;
  }
  bool contains(double u, double v) const {
    return u >= -0.5 && v >= -0.5 && u < width - 0.5 && v < height - 0.5;
  }
};

// The camera rig: a stereo pair (left = S) and an RGB camera that is not aligned with it.
struct RigCalibration {
  PinholeCamera left;
  PinholeCamera right;
  PinholeCamera rgb;
  double baseline_m = 0.05;                   // right camera sits at +baseline along S.x
  Transform T_RGB_S = Transform::Identity();  // left stereo frame into the RGB frame
  Transform T_B_S = Transform::Identity();    // left stereo frame into the body frame
};

// The paper's 11 semantic classes. The numeric values are the label values written to
// label images and datasets; kUnknown marks pixels or points without a class.
enum class SemanticClass : std::uint8_t {
  kWater = 0,
  kPeopleAnimals = 1,
  kSky = 2,
  kTrees = 3,
  kManMadeObstacles = 4,
  kNatureObstacles = 5,
  kSafeLanding = 6,
  kLight = 7,
  kVehicles = 8,
  kBackground = 9,
  kBuildings = 10,
  kUnknown = 255,
};
constexpr int kNumSemanticClasses = 11;

constexpr std::array<std::string_view, kNumSemanticClasses> kSemanticClassNames = {
    "water",
    "people_animals",
    "sky",
    "trees",
    "man_made_obstacles",
    "nature_obstacles",
    "safe_landing_site",
    "light",
    "vehicles",
    "background",
    "buildings"};

inline std::string_view class_name(SemanticClass c) {
  const auto i = static_cast<int>(c);
  return i < kNumSemanticClasses ? kSemanticClassNames[i] : std::string_view("unknown");
}

// Only one class is a landing site in the paper's taxonomy.
constexpr bool is_safe_class(SemanticClass c) {
  return c == SemanticClass::kSafeLanding;
}

}  // namespace alight
