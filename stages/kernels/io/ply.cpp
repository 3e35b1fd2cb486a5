#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "alight/kernels/cloud_io.hpp"

namespace alight::kernels {

Status write_ply(const std::string& path, const PointCloud& cloud) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) n += cloud.is_finite(i) ? 1 : 0;
  const bool color = cloud.has_color && cloud.rgba.size() == cloud.size();
  const bool normals = cloud.has_normals && cloud.normal_x.size() == cloud.size();
  std::string h = "ply\nformat binary_little_endian 1.0\ncomment written by alight\n";
  h += "element vertex " + std::to_string(n) + "\n";
  h += "property float x\nproperty float y\nproperty float z\n";
  if (color) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (normals) h += "property float nx\nproperty float ny\nproperty float nz\n";
  h += "end_header\n";
  const std::size_t row = 12 + (color ? 3 : 0) + (normals ? 12 : 0);
  std::vector<char> body(row * n);
  char* p = body.data();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.is_finite(i)) continue;
    const float xyz[3] = {cloud.x[i], cloud.y[i], cloud.z[i]};
    std::memcpy(p, xyz, 12);
    p += 12;
    if (color) {
      const std::uint32_t c = cloud.rgba[i];
      *p++ = static_cast<char>((c >> 16) & 0xff);
      *p++ = static_cast<char>((c >> 8) & 0xff);
      *p++ = static_cast<char>(c & 0xff);
    }
    if (normals) {
      const float nrm[3] = {cloud.normal_x[i], cloud.normal_y[i], cloud.normal_z[i]};
      std::memcpy(p, nrm, 12);
      p += 12;
    }
  }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::make(StatusCode::kNotFound, "%s: cannot create", path.c_str());
  f.write(h.data(), static_cast<std::streamsize>(h.size()));
  f.write(body.data(), static_cast<std::streamsize>(body.size()));
  if (!f) return Status::make(StatusCode::kDataLoss, "%s: write failed", path.c_str());
  return Status::ok();
}

}  // namespace alight::kernels
