// libFuzzer target for the PCD reader: any byte string must give a Status, never a crash, a
// sanitizer report or an out-of-memory. Built and run by tools/fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "alight/kernels/cloud_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  alight::kernels::PointCloud cloud;
  const alight::Status s = alight::kernels::parse_pcd(
      std::string_view(reinterpret_cast<const char*>(data), size), cloud, "fuzz");
  if (s.is_ok()) {
    // A parsed cloud must be self-consistent.
    if (cloud.y.size() != cloud.size() || cloud.z.size() != cloud.size()) __builtin_trap();
    if (cloud.has_color && cloud.rgba.size() != cloud.size()) __builtin_trap();
    if (std::size_t{cloud.width} * cloud.height != cloud.size()) __builtin_trap();
  }
  return 0;
}
