#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "alight/kernels/cloud_io.hpp"
#include "test_cloud_util.hpp"

namespace alight::kernels {
namespace {

PointCloud sample_cloud() {
  PointCloud c;
  c.has_color = c.has_label = c.has_normals = true;
  for (int i = 0; i < 12; ++i) {
    c.push_back(0.1f * i, -0.37f * i + 1e-3f, 1.0f / (i + 1));
    c.rgba.back() = 0xff000000u | (i * 0x010203u);
    c.label.back() = static_cast<std::uint32_t>(i % 5);
    c.normal_x.back() = 0.0f;
    c.normal_y.back() = 0.6f;
    c.normal_z.back() = 0.8f;
    c.curvature.back() = 0.001f * i;
  }
  c.x[3] = c.y[3] = c.z[3] = NAN;  // an invalid point of an organised cloud
  c.width = 4;
  c.height = 3;
  return c;
}

void expect_same_float(const std::vector<float>& a, const std::vector<float>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::isnan(a[i])) {
      EXPECT_TRUE(std::isnan(b[i])) << i;
    } else {
      EXPECT_EQ(a[i], b[i]) << i;
    }
  }
}

class PcdRoundTrip : public ::testing::TestWithParam<PcdEncoding> {};

TEST_P(PcdRoundTrip, AllFieldsSurvive) {
  const PointCloud c = sample_cloud();
  std::string bytes;
  ASSERT_TRUE(serialise_pcd(c, GetParam(), bytes).is_ok());
  PointCloud r;
  const Status s = parse_pcd(bytes, r, "roundtrip");
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_EQ(r.width, 4u);
  EXPECT_EQ(r.height, 3u);
  ASSERT_TRUE(r.has_color && r.has_label && r.has_normals);
  expect_same_float(c.x, r.x);
  expect_same_float(c.y, r.y);
  expect_same_float(c.z, r.z);
  expect_same_float(c.normal_y, r.normal_y);
  expect_same_float(c.curvature, r.curvature);
  EXPECT_EQ(c.rgba, r.rgba);
  EXPECT_EQ(c.label, r.label);
}

TEST_P(PcdRoundTrip, XyzOnlyUnorganisedThroughAFile) {
  auto c = testing::noisy_sphere({0, 0, 1}, 0.5, 1000, 0.01, 1);
  const std::string path =
      (std::filesystem::temp_directory_path() /
       ("alight_pcd_rt_" + std::to_string(static_cast<int>(GetParam())) + ".pcd"))
          .string();
  ASSERT_TRUE(write_pcd(path, c, GetParam()).is_ok());
  PointCloud r;
  ASSERT_TRUE(read_pcd(path, r).is_ok());
  EXPECT_FALSE(r.has_color || r.has_label || r.has_normals);
  EXPECT_EQ(r.height, 1u);
  expect_same_float(c.x, r.x);
  expect_same_float(c.z, r.z);
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Encodings, PcdRoundTrip,
                         ::testing::Values(PcdEncoding::kAscii, PcdEncoding::kBinary,
                                           PcdEncoding::kBinaryCompressed));

std::string header(const std::string& fields, const std::string& size, const std::string& type,
                   const std::string& count, int width, int height, int points,
                   const std::string& data) {
  return "VERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " + type + "\nCOUNT " +
         count + "\nWIDTH " + std::to_string(width) + "\nHEIGHT " + std::to_string(height) +
         "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(points) + "\nDATA " + data + "\n";
}

TEST(PcdReader, ReadsAsciiWithPaddingCountsAndPclFloatColour) {
  // PCL's ascii colour: the packed bits of rgb printed as a float; an extra COUNT 2 field.
  float rgb;
  const std::uint32_t packed = 0x00ff8000u;
  std::memcpy(&rgb, &packed, 4);
  char rgb_text[64];
  std::snprintf(rgb_text, sizeof(rgb_text), "%.9g", rgb);
  const std::string text =
      header("x y z rgb extra", "4 4 4 4 2", "F F F F U", "1 1 1 1 2", 2, 1, 2, "ascii") +
      "1 2 3 " + rgb_text + " 7 8\nnan nan nan 0 0 0\n";
  PointCloud r;
  const Status s = parse_pcd(text, r, "t");
  ASSERT_TRUE(s.is_ok()) << s.message();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r.z[0], 3.0f);
  EXPECT_EQ(r.rgba[0], packed);
  EXPECT_TRUE(std::isnan(r.x[1]));
}

void expect_error(const std::string& bytes, const char* needle) {
  PointCloud r;
  const Status s = parse_pcd(bytes, r, "bad.pcd");
  ASSERT_FALSE(s.is_ok()) << "accepted: " << needle;
  EXPECT_NE(std::string(s.message()).find(needle), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("bad.pcd"), std::string::npos) << s.message();
}

TEST(PcdReader, BrokenFilesGiveClearErrors) {
  const std::string h3 = header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, 3, "ascii");
  expect_error(h3 + "1 2 3\n4 5 6\n", "truncated");
  expect_error(h3 + "1 2 3\n4 5\n7 8 9\n", "wrong counts");
  expect_error(h3 + "1 2 3\n4 x 6\n7 8 9\n", "cannot parse");
  expect_error(header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, 4, "ascii"), "wrong counts");
  expect_error(header("x y z", "4 4", "F F F", "1 1 1", 3, 1, 3, "ascii"), "wrong counts");
  expect_error(header("x y z", "4 4 4", "F Q F", "1 1 1", 1, 1, 1, "ascii"), "unknown type");
  expect_error(header("x y z", "4 4 2", "F F F", "1 1 1", 1, 1, 1, "ascii"), "unknown type");
  expect_error(header("x y", "4 4", "F F", "1 1", 1, 1, 1, "ascii") + "1 2\n", "x, y and z");
  expect_error(header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, 1, "lzma"), "unknown encoding");
  expect_error("VERSION 0.7\nFIELDS x y z\n", "no DATA");
  std::string bin = header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, 3, "binary");
  expect_error(bin + std::string(20, '\0'), "truncated");

  // A valid compressed cloud, then damaged copies.
  auto c = testing::noisy_sphere({0, 0, 1}, 0.5, 500, 0.0, 1);
  std::string good;
  ASSERT_TRUE(serialise_pcd(c, PcdEncoding::kBinaryCompressed, good).is_ok());
  PointCloud ok;
  ASSERT_TRUE(parse_pcd(good, ok, "good").is_ok());
  const std::size_t payload = good.find("binary_compressed\n") + 18;
  expect_error(good.substr(0, payload + 40), "truncated");
  std::string corrupt = good;
  for (std::size_t i = payload + 8; i < corrupt.size(); i += 3) corrupt[i] = char(0xff);
  expect_error(corrupt, "LZF");
  std::string wrong_size = good;
  wrong_size[payload + 4] ^= 0x10;  // uncompressed size no longer matches the header
  expect_error(wrong_size, "wrong counts");
}

TEST(PcdReader, MissingFileIsNotFound) {
  PointCloud r;
  EXPECT_EQ(read_pcd("/nonexistent/x.pcd", r).code(), StatusCode::kNotFound);
}

TEST(PcdReader, ReadsPclTableSceneCompressed) {
  const std::string path = testing::shared_pcl_file("table_scene_mug_stereo_textured.pcd");
  ALIGHT_REQUIRE_SHARED_FILE(path);
  PointCloud c;
  const Status s = read_pcd(path, c);
  ASSERT_TRUE(s.is_ok()) << s.message();
  EXPECT_EQ(c.width, 640u);
  EXPECT_EQ(c.height, 480u);
  EXPECT_TRUE(c.has_color);
  EXPECT_EQ(c.count_finite(), 209280u);
}

// A payload far larger than the LZF decoder's 64 KiB ring buffer (elements straddle its wrap
// and its flushes), every field present; and the positions-only read of the same bytes.
TEST(PcdReader, LargeCompressedCloudRoundTripsAndPositionsOnlySkipsTheRest) {
  PointCloud c;
  c.has_color = c.has_label = c.has_normals = true;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  for (int i = 0; i < 50001; ++i) {  // odd: field columns do not start ring-aligned
    c.push_back(u(rng), u(rng), i % 7 == 0 ? NAN : u(rng));
    c.rgba.back() = static_cast<std::uint32_t>(rng());
    c.label.back() = static_cast<std::uint32_t>(i % 13);
    c.normal_x.back() = 0.0f;  // compressible columns: LZF back-references
    c.normal_y.back() = u(rng);
    c.normal_z.back() = 1.0f;
    c.curvature.back() = 0.001f * static_cast<float>(i % 5);
  }
  std::string bytes;
  ASSERT_TRUE(serialise_pcd(c, PcdEncoding::kBinaryCompressed, bytes).is_ok());
  ASSERT_LT(bytes.size(), c.size() * 24);  // compressed: 32 bytes a point uncompressed
  PointCloud all, xyz;
  ASSERT_TRUE(parse_pcd(bytes, all, "large").is_ok());
  expect_same_float(c.x, all.x);
  expect_same_float(c.y, all.y);
  expect_same_float(c.z, all.z);
  expect_same_float(c.normal_x, all.normal_x);
  expect_same_float(c.curvature, all.curvature);
  EXPECT_EQ(c.rgba, all.rgba);
  EXPECT_EQ(c.label, all.label);
  ASSERT_TRUE(parse_pcd(bytes, xyz, "large", {.positions_only = true}).is_ok());
  EXPECT_FALSE(xyz.has_color || xyz.has_label || xyz.has_normals);
  EXPECT_TRUE(xyz.rgba.empty() && xyz.label.empty() && xyz.normal_x.empty());
  expect_same_float(c.x, xyz.x);
  expect_same_float(c.z, xyz.z);
}

TEST(PlyWriter, WritesAHeaderAndOneRowPerFinitePoint) {
  const PointCloud c = sample_cloud();
  const std::string path = (std::filesystem::temp_directory_path() / "alight_test.ply").string();
  ASSERT_TRUE(write_ply(path, c).is_ok());
  std::ifstream f(path, std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const std::size_t end = all.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(all.find("element vertex 11"), std::string::npos);
  EXPECT_EQ(all.size() - end - 11, 11u * (12 + 3 + 12));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace alight::kernels
