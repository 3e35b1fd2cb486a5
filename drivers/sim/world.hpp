// World: the simulator's 2.5D height map with a class, a colour and a source per vertex,
// plus the ray caster that renders it. Internal to drivers/sim.
//
// Vertex (i, j) sits at world (x0 + i * cell, y0 + j * cell). Heights between vertices are
// bilinear, so planes (floors, ramps) are represented exactly. A coarse grid of 16 x 16 cells
// holds the maximum height of each block, and a grid of 8 x 8 blocks the maximum of those,
// so that rays skip empty space.
#pragma once

#include <cstdint>
#include <vector>

#include "alight/drivers/scenario.hpp"
#include "alight/status.hpp"

namespace alight::drivers::sim {

enum VertexFlags : std::uint8_t { kTerrain = 0, kObstacle = 1 };

struct Hit {
  float t = 0;  // ray parameter: for z = 1 camera rays this is depth along the camera z
  float x = 0, y = 0, z = 0;
  int vertex = -1;       // vertex whose class labels the hit; -1 = outside the map
  bool steep = false;    // the hit lies on a steep face (labelled by the highest corner)
  int i = 0, j = 0;      // cell of the hit
  float fx = 0, fy = 0;  // position inside the cell, 0..1
  float grey = 0;        // shaded albedo at the hit, 0..255
  float r = 0, g = 0, b = 0;
};

class World {
 public:
  static constexpr int kBlock = 16;  // cells per block side
  static constexpr int kSuper = 8;   // blocks per super-block side

  Status build(const Scenario& scenario);

  // Casts o + t d (t > 0) against the height map. Returns false on a miss.
  bool cast(float ox, float oy, float oz, float dx, float dy, float dz, Hit* hit) const;
  // Fill the hit's label vertex and its grey (or RGB) colour, for a hit found by cast().
  void shade_grey(Hit* hit) const;
  void shade_rgb(Hit* hit) const;

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  float cell_m() const { return cell_; }
  double x0() const { return x0_; }
  double y0() const { return y0_; }
  float height(int i, int j) const { return h_[index(i, j)]; }
  SemanticClass cls(int i, int j) const { return static_cast<SemanticClass>(cls_[index(i, j)]); }
  bool obstacle(int i, int j) const { return flags_[index(i, j)] & kObstacle; }
  SemanticClass vertex_class(int v) const { return static_cast<SemanticClass>(cls_[v]); }
  float height_bilinear(double x, double y) const;
  const std::vector<Obstacle>& obstacles() const { return obstacles_; }

 private:
  int index(int i, int j) const { return j * nx_ + i; }
  void rasterize_obstacle(const Obstacle& o, int object_id);
  void expand_generators(const Scenario& s);
  void bake_colours(const Scenario& s);

  int nx_ = 0, ny_ = 0;
  float cell_ = 0.02f, inv_cell_ = 50.0f;
  double x0_ = 0, y0_ = 0;
  float x0f_ = 0, y0f_ = 0;
  float zmin_ = 0, zmax_ = 0;
  std::vector<float> h_;
  std::vector<float> cell_max_;  // (nx-1) x (ny-1)
  std::vector<float> block_max_, block_min_;
  int bnx_ = 0, bny_ = 0;
  std::vector<float> super_max_;
  int snx_ = 0, sny_ = 0;
  std::vector<std::uint8_t> cls_, flags_, palette_;
  std::vector<std::uint16_t> object_;  // 0 = terrain, else obstacle index + 1
  std::vector<std::uint8_t> rgb_;      // 3 per vertex, shaded
  std::vector<std::uint8_t> grey_;
  std::vector<Obstacle> obstacles_;  // explicit + generated
  std::vector<std::array<float, 3>> object_tint_;
};

// Colour palettes: two RGB colours mixed by noise.
struct PaletteColours {
  float a[3];
  float b[3];
};
PaletteColours palette_colours(Palette p, SemanticClass c);
Palette default_palette(SemanticClass c);

}  // namespace alight::drivers::sim
