// Point-cloud files: PCD (read + write) and PLY (write), for tests, tools and datasets.
//
// Datasheet
//   read_pcd     PCD v0.7 (and older headers without VERSION): DATA ascii, binary and
//                binary_compressed (LZF, field-major payload). Fields x y z (F4 or F8) are
//                required; rgb/rgba (any 4-byte type, stored as packed 0xAARRGGBB), label
//                (integer types), normal_x/y/z + curvature are read when present; any other
//                field (including '_' padding and COUNT > 1) is skipped. Organised clouds keep
//                width/height; NaN points are kept as NaN. PcdReadOptions::positions_only
//                reads x, y, z alone (the other fields are skipped while decoding).
//                A malformed file (truncated data, counts that disagree, unknown TYPE or SIZE,
//                corrupt LZF, non-numeric ASCII) gives a kDataLoss / kInvalidArgument Status naming
//                the file, the header line or data line and the field — never a crash.
//   write_pcd    the present fields of a PointCloud (colour as rgba U4, label U4, normals F4) in
//                any of the three encodings. Positions are written as stored, relative to
//                origin_m, which PCD cannot hold (its VIEWPOINT is a sensor pose, not an offset);
//                read clouds have origin_m = 0.
//   write_ply    binary little-endian PLY (x y z float, red green blue uchar, nx ny nz float)
//                for MeshLab, CloudCompare and Blender; NaN points are skipped.
//   Memory       these allocate (files are not hot-path); reading reuses `out`'s capacity.
//                read_pcd holds the file bytes (one read of the file's size) and the cloud;
//                binary_compressed is LZF-decoded straight into the cloud's arrays through a
//                64 KiB ring buffer, never as a whole decompressed copy.
//   Threads      reentrant.
#pragma once

#include <string>
#include <string_view>

#include "alight/kernels/point_cloud.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

enum class PcdEncoding { kAscii, kBinary, kBinaryCompressed };

struct PcdReadOptions {
  bool positions_only = false;  // read x, y, z only (what a PointXYZ pipeline keeps)
};

Status read_pcd(const std::string& path, PointCloud& out, const PcdReadOptions& options = {});
// Parses PCD bytes already in memory; `name` is used in error messages.
Status parse_pcd(std::string_view bytes, PointCloud& out, const char* name = "<memory>",
                 const PcdReadOptions& options = {});

Status write_pcd(const std::string& path, const PointCloud& cloud, PcdEncoding encoding);
// Serialises into `bytes` (for tests and in-memory round trips).
Status serialise_pcd(const PointCloud& cloud, PcdEncoding encoding, std::string& bytes);

Status write_ply(const std::string& path, const PointCloud& cloud);

}  // namespace alight::kernels
