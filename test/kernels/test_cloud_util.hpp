// Shared helpers of the point-cloud kernel tests: analytic clouds and data-file lookup.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "alight/kernels/point_cloud.hpp"

namespace alight::kernels::testing {

inline std::string shared_pcl_file(const char* name) {
  return std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/" + name;
}

#define ALIGHT_REQUIRE_SHARED_FILE(path)                                                   \
  do {                                                                                     \
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data missing: " << (path); \
  } while (0)

// A square patch of side `side_m` on the plane through `centre` with unit normal `normal`,
// Gaussian noise of `sigma_m` along the normal.
inline PointCloud noisy_plane(const Eigen::Vector3d& centre, const Eigen::Vector3d& normal,
                              double side_m, int n, double sigma_m, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.5 * side_m, 0.5 * side_m);
  std::normal_distribution<double> g(0.0, sigma_m > 0 ? sigma_m : 1.0);
  const Eigen::Vector3d nn = normal.normalized();
  const Eigen::Vector3d a = nn.unitOrthogonal(), b = nn.cross(a);
  PointCloud c;
  c.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double noise = sigma_m > 0 ? g(rng) : 0.0;
    const Eigen::Vector3d p = centre + u(rng) * a + u(rng) * b + noise * nn;
    c.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  return c;
}

inline PointCloud noisy_sphere(const Eigen::Vector3d& centre, double radius_m, int n,
                               double sigma_m, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  PointCloud c;
  c.reserve(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d d(g(rng), g(rng), g(rng));
    d.normalize();
    const Eigen::Vector3d p = centre + (radius_m + sigma_m * g(rng)) * d;
    c.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  return c;
}

inline void append(PointCloud& dst, const PointCloud& src) {
  for (std::size_t i = 0; i < src.size(); ++i) dst.push_back(src.x[i], src.y[i], src.z[i]);
}

}  // namespace alight::kernels::testing
