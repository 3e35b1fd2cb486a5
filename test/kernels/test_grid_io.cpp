#include "alight/kernels/grid_io.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <unistd.h>

namespace alight::kernels {
namespace {

namespace fs = std::filesystem;

class GridIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::path(::testing::TempDir()) /
          ("alight_grid_io_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir);
    ASSERT_TRUE(grid.configure(GridMap::Config{}));
  }
  void TearDown() override { fs::remove_all(dir); }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  void write(const std::string& name, const std::string& text) {
    std::ofstream(path(name), std::ios::binary) << text;
  }
  // A 3 × 2 map_server image: row 0 is the top (higher y).
  void write_small_pgm(const std::string& name) {
    const unsigned char pix[6] = {0, 254, 205, 128, 250, 10};
    std::ofstream f(path(name), std::ios::binary);
    f << "P5\n# comment\n3 2\n255\n";
    f.write(reinterpret_cast<const char*>(pix), 6);
  }
  std::string expect_error(const std::string& yaml, const char* fragment) {
    GridMap g;
    EXPECT_TRUE(g.configure(GridMap::Config{}));
    const Status s = load_map(path(yaml), &g);
    EXPECT_FALSE(s);
    EXPECT_NE(std::string(s.message()).find(fragment), std::string::npos) << s.message();
    return s.message();
  }
  fs::path dir;
  GridMap grid;
};

TEST_F(GridIoTest, RoundTripIsExact) {
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> q(grid.clamp_min_q(), grid.clamp_max_q());
  std::uniform_int_distribution<int> hcm(-300, 900);
  for (int y = -70; y < 40; ++y)
    for (int x = -20; x < 90; ++x) {
      if (rng() % 5 == 0) continue;  // some unknown cells
      ASSERT_TRUE(
          grid.set_cell(x, y, static_cast<std::int16_t>(q(rng)),
                        rng() % 3 ? static_cast<std::int16_t>(hcm(rng)) : GridMap::kUnknownHeight));
    }
  ASSERT_TRUE(save_map(grid, path("map.yaml")));
  EXPECT_TRUE(fs::exists(path("map.pgm")));
  EXPECT_TRUE(fs::exists(path("map.logodds")));
  GridMap loaded;
  ASSERT_TRUE(loaded.configure(GridMap::Config{}));
  ASSERT_TRUE(load_map(path("map.yaml"), &loaded));
  const CellBox b = grid.tiles_box();
  for (int y = b.min_y; y <= b.max_y; ++y)
    for (int x = b.min_x; x <= b.max_x; ++x) {
      ASSERT_EQ(loaded.logodds_q(x, y), grid.logodds_q(x, y)) << x << "," << y;
      const double h0 = grid.height_m(x, y), h1 = loaded.height_m(x, y);
      ASSERT_EQ(std::isnan(h0), std::isnan(h1));
      if (!std::isnan(h0)) {
        ASSERT_EQ(h0, h1);
      }
    }
}

TEST_F(GridIoTest, PgmFollowsTheMapServerConvention) {
  ASSERT_TRUE(grid.set_cell(0, 0, grid.clamp_max_q(), 0));  // bottom-left of tile (0, 0)
  ASSERT_TRUE(grid.set_cell(1, 0, grid.clamp_min_q(), 0));
  ASSERT_TRUE(save_map(grid, path("m.yaml")));
  std::ifstream f(path("m.pgm"), std::ios::binary);
  std::string magic, comment;
  std::getline(f, magic);
  std::getline(f, comment);
  int w, h, maxval;
  f >> w >> h >> maxval;
  f.get();
  EXPECT_EQ(magic, "P5");
  EXPECT_EQ(w, 64);
  EXPECT_EQ(h, 64);
  std::string pix(64 * 64, '\0');
  f.read(pix.data(), pix.size());
  const auto at = [&](int x, int y) { return static_cast<unsigned char>(pix[(63 - y) * 64 + x]); };
  EXPECT_EQ(at(0, 0), std::lround(255 * 0.971));  // p(safe) 0.971 → occupancy 0.029
  EXPECT_EQ(at(1, 0), std::lround(255 * 0.1192));
  EXPECT_EQ(at(5, 5), kPgmUnknown);
  // A known cell never lands on the unknown grey.
  for (int q = -8000; q < 14000; ++q) ASSERT_NE(pgm_value_of(static_cast<std::int16_t>(q)), 205);
  std::ifstream y(path("m.yaml"));
  const std::string yaml((std::istreambuf_iterator<char>(y)), std::istreambuf_iterator<char>());
  EXPECT_NE(yaml.find("image: m.pgm"), std::string::npos);
  EXPECT_NE(yaml.find("origin: [0, 0, 0.0]"), std::string::npos);
  EXPECT_NE(yaml.find("negate: 0"), std::string::npos);
}

TEST_F(GridIoTest, LoadsPlainMapServerMapsInBothModes) {
  write_small_pgm("small.pgm");
  write("tri.yaml",
        "image: small.pgm\nresolution: 0.1\norigin: [-0.3, 0.2, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  GridMap g;
  ASSERT_TRUE(g.configure(GridMap::Config{}));
  ASSERT_TRUE(load_map(path("tri.yaml"), &g));
  // origin cell (-3, 2); image row 0 is y = 3.
  EXPECT_EQ(g.logodds_q(-3, 3), g.clamp_min_q());  // 0 → occupied
  EXPECT_EQ(g.logodds_q(-2, 3), g.clamp_max_q());  // 254 → free
  EXPECT_FALSE(g.is_known(-1, 3));                 // 205 → unknown
  EXPECT_FALSE(g.is_known(-3, 2));                 // 128 → between the thresholds
  EXPECT_EQ(g.logodds_q(-2, 2), g.clamp_max_q());
  EXPECT_EQ(g.logodds_q(-1, 2), g.clamp_min_q());

  write("scale.yaml",
        "image: small.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: scale\n");
  ASSERT_TRUE(load_map(path("scale.yaml"), &g));
  EXPECT_NEAR(g.probability_safe(0, 0), 1.0 - 128 / 255.0, 1e-3);  // negate: occ = v / 255
  EXPECT_NEAR(g.probability_safe(2, 0), 1.0 - 10 / 255.0, 1e-3);
  EXPECT_NEAR(g.probability_safe(0, 1), 0.971, 1e-3);  // 0 → p(safe) 1, clamped
  EXPECT_FALSE(g.is_known(2, 1));
}

TEST_F(GridIoTest, BadYamlNamesFileLineAndKey) {
  write_small_pgm("small.pgm");
  write("a.yaml",
        "image: small.pgm\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  const std::string m = expect_error("a.yaml", "resolution: missing");
  EXPECT_NE(m.find("a.yaml"), std::string::npos);
  write("b.yaml",
        "image: small.pgm\nresolution: ten\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("b.yaml", "b.yaml:2: resolution: 'ten' is not a number");
  write("c.yaml",
        "image: small.pgm\nresolution: 0.1\norigin: [0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("c.yaml", "c.yaml:3: origin");
  write("d.yaml",
        "image: small.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: raw\n");
  expect_error("d.yaml", "d.yaml:7: mode");
  write("e.yaml",
        "image: small.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("e.yaml", "resolution: 0.05 does not match");
  write("f.yaml",
        "image: small.pgm\nresolution: 0.1\norigin: [0.05, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("f.yaml", "not on the 0.1 m cell grid");
  write("g.yaml", "image small.pgm\n");
  expect_error("g.yaml", "g.yaml:1: expected 'key: value'");
  expect_error("missing.yaml", "missing.yaml: cannot open");
}

TEST_F(GridIoTest, BadPgmOrSidecarIsReported) {
  write("p2.pgm", "P2\n3 2\n255\n0 0 0 0 0 0\n");
  write("a.yaml",
        "image: p2.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("a.yaml", "p2.pgm: not a binary PGM");
  write("short.pgm", std::string("P5\n3 2\n255\n") + std::string(4, '\x10'));
  write("b.yaml",
        "image: short.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n");
  expect_error("b.yaml", "short.pgm: truncated");
  ASSERT_TRUE(grid.set_cell(3, 3, 100, 0));
  ASSERT_TRUE(save_map(grid, path("m.yaml")));
  fs::resize_file(path("m.logodds"), 40);
  expect_error("m.yaml", "m.logodds: truncated");
}

TEST_F(GridIoTest, EmptyGridCannotBeSaved) {
  EXPECT_EQ(save_map(grid, path("empty.yaml")).code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace alight::kernels
