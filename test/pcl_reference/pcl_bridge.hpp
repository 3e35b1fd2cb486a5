// Conversions between alight's PointCloud and PCL clouds, for the reference tests and benches.
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "alight/kernels/point_cloud.hpp"

namespace alight::pcl_reference {

inline pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const kernels::PointCloud& c) {
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  out->resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) (*out)[i] = pcl::PointXYZ(c.x[i], c.y[i], c.z[i]);
  out->width = static_cast<std::uint32_t>(c.size());
  out->height = 1;
  out->is_dense = c.count_finite() == c.size();
  return out;
}

// With colour: alight's packed 0xAARRGGBB is PCL's rgba field.
inline pcl::PointCloud<pcl::PointXYZRGBA>::Ptr to_pcl_rgba(const kernels::PointCloud& c) {
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZRGBA>>();
  out->resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) {
    pcl::PointXYZRGBA& p = (*out)[i];
    p.x = c.x[i];
    p.y = c.y[i];
    p.z = c.z[i];
    p.rgba = c.has_color ? c.rgba[i] : 0u;
  }
  out->width = static_cast<std::uint32_t>(c.size());
  out->height = 1;
  out->is_dense = c.count_finite() == c.size();
  return out;
}

inline kernels::PointCloud from_pcl(const pcl::PointCloud<pcl::PointXYZ>& c) {
  kernels::PointCloud out;
  out.reserve(c.size());
  for (const auto& p : c) out.push_back(p.x, p.y, p.z);
  return out;
}

// The finite points only, unorganised (what both libraries' chains work on after the voxel).
inline kernels::PointCloud finite_only(const kernels::PointCloud& c) {
  kernels::PointCloud out;
  out.reserve(c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c.is_finite(i)) out.push_back(c.x[i], c.y[i], c.z[i]);
  return out;
}

}  // namespace alight::pcl_reference
