// PointCloud: the hot-path point container of the point-cloud kernels (structure of arrays).
//
// Datasheet
//   Layout   x, y, z as separate float arrays (metres, relative to `origin_m`), plus optional
//            colour (packed 0xAARRGGBB, PCL's rgba), label (uint32) and normal + curvature
//            arrays. A field is present iff its flag is set; absent arrays stay empty.
//   Origin   `origin_m` (double) is added to every stored position to obtain the true position.
//            Clouds in large frames (UTM metres) keep millimetre precision in float by storing
//            positions relative to a nearby origin. Kernels preserve the origin of their input.
//   Organised  width × height == size() with height > 1 for image-ordered clouds; kernels that
//            drop points output unorganised clouds (height 1). NaN x marks an invalid point.
//   Memory   reserve() allocates once; resize() within capacity never allocates, so a kernel
//            whose outputs were reserved (or have reached their largest size) runs allocation-free.
//   Threads  a plain value type: no internal synchronisation.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace alight::kernels {

struct PointCloud {
  std::vector<float> x, y, z;
  std::vector<std::uint32_t> rgba;                  // present iff has_color
  std::vector<std::uint32_t> label;                 // present iff has_label
  std::vector<float> normal_x, normal_y, normal_z;  // present iff has_normals
  std::vector<float> curvature;                     // present iff has_normals
  bool has_color = false;
  bool has_label = false;
  bool has_normals = false;
  std::uint32_t width = 0;   // points per row (== size() when unorganised)
  std::uint32_t height = 1;  // rows; > 1 means organised
  Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();

  std::size_t size() const { return x.size(); }
  bool empty() const { return x.empty(); }
  bool is_organised() const { return height > 1; }
  std::size_t capacity() const { return x.capacity(); }

  bool is_finite(std::size_t i) const {
    return std::isfinite(x[i]) && std::isfinite(y[i]) && std::isfinite(z[i]);
  }
  Eigen::Vector3f point(std::size_t i) const { return {x[i], y[i], z[i]}; }

  // Allocates room for `n` points of the present fields (and of `with_*` fields to come).
  void reserve(std::size_t n) {
    x.reserve(n);
    y.reserve(n);
    z.reserve(n);
    if (has_color) rgba.reserve(n);
    if (has_label) label.reserve(n);
    if (has_normals) {
      normal_x.reserve(n);
      normal_y.reserve(n);
      normal_z.reserve(n);
      curvature.reserve(n);
    }
  }

  // Sets the size of every present field; allocates only beyond the capacity. Unorganised.
  void resize(std::size_t n) {
    x.resize(n);
    y.resize(n);
    z.resize(n);
    rgba.resize(has_color ? n : 0);
    label.resize(has_label ? n : 0);
    const std::size_t nn = has_normals ? n : 0;
    normal_x.resize(nn);
    normal_y.resize(nn);
    normal_z.resize(nn);
    curvature.resize(nn);
    width = static_cast<std::uint32_t>(n);
    height = 1;
  }

  void clear() { resize(0); }

  // Copies the field layout (flags and origin) of `other`, not its points.
  void copy_layout_from(const PointCloud& other) {
    has_color = other.has_color;
    has_label = other.has_label;
    origin_m = other.origin_m;
  }

  // Appends a point; allocates only beyond the capacity. Normal fields get NaN.
  void push_back(float px, float py, float pz) {
    x.push_back(px);
    y.push_back(py);
    z.push_back(pz);
    if (has_color) rgba.push_back(0);
    if (has_label) label.push_back(0);
    if (has_normals) {
      normal_x.push_back(NAN);
      normal_y.push_back(NAN);
      normal_z.push_back(NAN);
      curvature.push_back(NAN);
    }
    width = static_cast<std::uint32_t>(x.size());
    height = 1;
  }

  // Copies the optional attributes of point `src_index` of `src` onto point `dst_index`.
  void copy_attributes(const PointCloud& src, std::size_t src_index, std::size_t dst_index) {
    if (has_color && src.has_color) rgba[dst_index] = src.rgba[src_index];
    if (has_label && src.has_label) label[dst_index] = src.label[src_index];
  }

  std::size_t count_finite() const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < size(); ++i) n += is_finite(i) ? 1 : 0;
    return n;
  }
};

}  // namespace alight::kernels
