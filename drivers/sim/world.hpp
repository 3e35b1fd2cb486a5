// World: the simulator's 2.5D height map with a class, a colour and a source per vertex,
// plus the ray caster that renders it. Internal to drivers/sim.
//
// Vertex (i, j) sits at world (x0 + i * cell, y0 + j * cell). Heights between vertices are
// bilinear, so planes (floors, ramps) are represented exactly. A coarse grid of 16 x 16 cells
// holds the maximum height of each block, and a grid of 8 x 8 blocks the maximum of those,
// so that rays skip empty space. A grid of 4 x 4 cells bounds the heights under a pixel tile's
// footprint (tile_top), so that a tile's rays start marching just above what they can hit;
// tile_top tests its descent slices in groups against the block maxima first.
// cast_packet casts a packet of rays with a SIMD set-up and march (four SSE2 lanes, or eight AVX2
// lanes where the CPU has them, each refilled with the packet's next ray when its own ends),
// bit-identical to cast().
// Walkers (add_walker, place_walker) are people who move: cylinders rasterized over the static
// world and moved without a rebuild. A place_walker restores the vertices the walker covered
// from a copy of the static world (taken per 32 x 32 vertex tile the first time a walker
// reaches it), rasterizes every walker over that region again, re-shades it and updates the
// acceleration grids of that region only; the result is, byte for byte, the world a build with
// the walkers as static cylinders appended to the obstacles (each standing on the static
// world) would give.
#pragma once

#include <Eigen/Core>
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
  static constexpr int kQuad = 4;    // cells per quad side (footprint bounds)

  // colours = false builds the heights, classes and acceleration grids only (no shading, so
  // shade_* must not be called): keep_flight_clear's geometry, at a fraction of the cost.
  Status build(const Scenario& scenario, bool colours = true);

  // Casts o + t d (t > 0) against the height map. Returns false on a miss. z_top is an upper
  // bound on the heights the ray can meet (tile_top(); zmax() when unknown): the march starts
  // where the ray comes down to it.
  bool cast(float ox, float oy, float oz, float dx, float dy, float dz, float z_top,
            Hit* hit) const;
  // cast() for n <= kPacket rays from one origin: ray k has direction (dx, dy, dz)[k] and bound
  // z_top[k]; hits[k] and is_hit[k] (0 / 1) receive what cast() would return, bit for bit. The
  // per-ray set-up and the short march run four (SSE2) or eight (AVX2) rays at a time, with the
  // same float operations.
  static constexpr int kPacket = 64;
  // The packet set-up and march (and the renderer's texture and sensor-noise passes) run eight
  // lanes with AVX2 where the CPU has it (checked once at run time), else four with SSE2; both
  // give the same bits. set_march_width(4) forces the SSE2 paths (for tests comparing the two),
  // set_march_width(0) restores the default. Process-wide.
  static void set_march_width(int lanes);
  static bool use_avx2();
  void cast_packet(const float o[3], const float* dx, const float* dy, const float* dz,
                   const float* z_top, int n, Hit* hits, std::uint8_t* is_hit) const;
  // The plain hierarchical march from the top of the map: the reference cast() must agree with.
  bool cast_reference(float ox, float oy, float oz, float dx, float dy, float dz, Hit* hit) const {
    return cast_hierarchical(ox, oy, oz, dx, dy, dz, zmax_, hit);
  }
  // An upper bound on the height at which any ray o + t d (t > 0), d in the cone spanned by the
  // four corner directions, can first meet the map: the descent is cut into horizontal slices
  // (about kSliceCells cells of travel each) and the first slice whose footprint holds a height
  // at or above the slice's bottom gives min(that height, slice top). Below zmin() when no ray
  // can hit; zmax() when a corner does not point down. Exact, not a heuristic: a slice's
  // footprint is the convex hull of the corner rays at its two heights plus a one-cell margin,
  // and the quad / block maxima bound every bilinear height inside. The slices are tested in
  // groups first (one box over up to 16 slices against the block maxima); grouped = false tests
  // every slice on its own, the reference the grouped test must agree with bit for bit.
  float tile_top(const float o[3], const float corner_dirs[4][3], bool grouped = true) const;
  // Maximum height of the cells that meet [gx0, gx1] x [gy0, gy1] (grid coordinates: vertex units
  // from x0, y0); below zmin() when the box is outside the map.
  float max_height_in_box(float gx0, float gy0, float gx1, float gy1) const;
  // The maximum of the blocks that hold the cells max_height_in_box reads: an upper bound on its
  // answer, and *exact when the box is large enough for max_height_in_box to read the blocks.
  float block_bound_in_box(float gx0, float gy0, float gx1, float gy1, bool* exact) const;
  float zmin() const { return zmin_; }
  float zmax() const { return zmax_; }
  // Fill the hit's label vertex and its grey (or RGB) colour, for a hit found by cast().
  void shade_grey(Hit* hit) const;
  void shade_rgb(Hit* hit) const;
  // shade_rgb (rgb) or shade_grey of hits[k] for each k < n with is_hit[k].
  void shade_packet(Hit* hits, const std::uint8_t* is_hit, int n, bool rgb) const;

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  float cell_m() const { return cell_; }
  double x0() const { return x0_; }
  double y0() const { return y0_; }
  float height(int i, int j) const { return h_[index(i, j)]; }
  SemanticClass cls(int i, int j) const { return static_cast<SemanticClass>(cls_[index(i, j)]); }
  bool obstacle(int i, int j) const { return flags_[index(i, j)] & kObstacle; }
  // The object whose top vertex (i, j) is: obstacles()[object_at(i, j) - 1], or 0 for the
  // terrain (floor, ramps, rough ground, pits).
  int object_at(int i, int j) const { return object_[index(i, j)]; }
  SemanticClass vertex_class(int v) const { return static_cast<SemanticClass>(cls_[v]); }
  float height_bilinear(double x, double y) const;
  const std::vector<Obstacle>& obstacles() const { return obstacles_; }

  // Walkers: a person (a cylinder of class people_animals, an obstacle for the truth, the
  // person palette) that place_walker moves. Walker k is rasterized as if it were one more
  // obstacle after all the others (walls included: object id obstacles().size() + 1 + k, and
  // that obstacle's tint), standing on the static world (its base is the world's height under
  // its centre without any walker), so a world with walker k at (x, y) is byte for byte the
  // world built with that cylinder appended to the obstacles. Walkers do not move the static
  // world's obstacles; where two overlap the higher top wins, as for obstacles.
  // add_walker after build(); returns k. A new walker is not placed (it covers nothing).
  int add_walker(double radius_m, double height_m);
  // Moves walker k to (x, y) (any point: a footprint outside the map covers nothing). Costs
  // a few tens of microseconds for a person at 2 cm cells; not thread-safe against renders.
  void place_walker(int k, double x, double y);
  int num_walkers() const { return static_cast<int>(walkers_.size()); }
  // The static world (no walker) at vertex (i, j): what a build without walkers holds.
  float static_height(int i, int j) const;
  bool static_obstacle(int i, int j) const;

 private:
  static constexpr int kShortCells = 24;  // cells cast_short marches before giving up
  static constexpr int kSliceCells = 8;   // horizontal length of a tile_top slice, cells
  static constexpr int kMaxSlices = 64;
  int index(int i, int j) const { return j * nx_ + i; }
  void shade_grey_inline(Hit* hit) const;  // shade_grey, inlined into shade_packet
  void shade_rgb_inline(Hit* hit) const;
  // Plain cell march for descending rays: 1 hit, 0 miss, -1 gave up after kShortCells cells.
  int cast_short(float ox, float oy, float oz, float dx, float dy, float dz, float z_top,
                 Hit* hit) const;
  // cast_short's state for a packet of rays after its set-up (slabs, first cell, DDA axes; t0 =
  // start of the current cell, fa = the ray's height above the map there when have_fa, steps =
  // cells done). mode: 0 miss, 1 short march, 2 hierarchical cast (the ray does not descend);
  // march_stream sets 3 (hit), 4 (miss) or 5 (gave up: hierarchical cast).
  struct ShortRays {
    float gdx[kPacket], gdy[kPacket], t0[kPacket], t1[kPacket], fa[kPacket];
    float x_next[kPacket], x_delta[kPacket], y_next[kPacket], y_delta[kPacket];
    std::int32_t i[kPacket], j[kPacket], x_step[kPacket], y_step[kPacket], mode[kPacket];
    std::int32_t have_fa[kPacket], steps[kPacket];
  };
  void setup_short(float gx, float gy, float oz, float dx, float dy, float dz, float z_top,
                   ShortRays* r, int k) const;
  void setup_short4(float gx, float gy, float oz, const float* dx, const float* dy, const float* dz,
                    const float* z_top, ShortRays* r, int k) const;
  int march_short(float ox, float oy, float oz, float gx, float gy, float dx, float dy, float dz,
                  const ShortRays& r, int k, Hit* hit) const;
  // march_short for the rays queue[0..queued) (mode 1) four lanes at a time (SSE2), a lane taking
  // the next queued ray when its own finishes: mode 3 (hit, in hits[k]), 4 (miss) or 5 (gave up
  // after kShortCells cells: the hierarchical caster takes over).
  void march_stream(const float o[3], float gx, float gy, const float* dx, const float* dy,
                    const float* dz, ShortRays* r, const std::int32_t* queue, int queued,
                    Hit* hits) const;
  void setup_short8(float gx, float gy, float oz, const float* dx, const float* dy, const float* dz,
                    const float* z_top, ShortRays* r, int k) const;  // setup_short4, AVX2
  void march_stream8(const float o[3], float gx, float gy, const float* dx, const float* dy,
                     const float* dz, ShortRays* r, const std::int32_t* queue, int queued,
                     Hit* hits) const;  // march_stream with eight AVX2 lanes
  bool cast_hierarchical(float ox, float oy, float oz, float dx, float dy, float dz, float z_top,
                         Hit* hit) const;
  // A vertex box [i0, i1] x [j0, j1]; empty when i1 < i0 or j1 < j0.
  struct VertexBox {
    int i0 = 0, i1 = -1, j0 = 0, j1 = -1;
    bool empty() const { return i1 < i0 || j1 < j0; }
  };
  // Rasterizes o standing at `base`, into the vertices of its footprint inside `clip`.
  void rasterize_obstacle(const Obstacle& o, int object_id, float base, const VertexBox& clip);
  // The vertices an obstacle of footprint radius r at (cx, cy) can cover, clipped to the map.
  VertexBox footprint_box(double cx, double cy, double r) const;
  void expand_generators(const Scenario& s);
  void bake_colours(const Scenario& s);
  void bake_vertex(int i, int j);  // one vertex of bake_colours, from shade_
  // Walkers: the static world's vertices under them, per kBaseTile x kBaseTile tile.
  static constexpr int kBaseTile = 32;
  struct BaseVertex {
    float h;
    std::uint16_t object;
    std::uint8_t cls, flags, palette;
  };
  void snapshot_base(const VertexBox& b);             // copies the tiles of b not yet copied
  const BaseVertex* base_vertex(int i, int j) const;  // nullptr: the tile was never touched
  float static_height_bilinear(double x, double y) const;
  void refresh_region(const VertexBox& b);     // restore, re-rasterize, re-shade, re-bound
  void update_bounds(const VertexBox& cells);  // acceleration grids over these cells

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
  std::vector<float> quad_max_;  // max height per kQuad x kQuad cells
  int qnx_ = 0, qny_ = 0;
  int snx_ = 0, sny_ = 0;
  std::vector<std::uint8_t> cls_, flags_, palette_;
  std::vector<std::uint16_t> object_;  // 0 = terrain, else obstacle index + 1
  // Shaded colour per vertex: r, g, b, grey (one 4-byte word: the shading of a hit reads
  // one cache line per vertex row, and the RGB lanes load with one aligned 32-bit load).
  std::vector<std::uint8_t> colour_;
  std::vector<Obstacle> obstacles_;  // explicit + generated
  std::vector<std::array<float, 3>> object_tint_;
  // bake_colours' scene-wide terms, kept for re-shading vertices under walkers.
  struct Shade {
    bool baked = false;
    std::uint64_t seed = 0;  // the scenario's
    float lx = 0, ly = 0, lz = 0, ambient = 0, inv2c = 0;
    float gain[3] = {0, 0, 0};
    std::uint32_t noise_seed = 0;
    float jitter[kNumSemanticClasses + 8][3] = {};
  } shade_;
  struct WalkerBody {
    Obstacle shape;  // a cylinder; shape.center is where it stands
    bool placed = false;
    VertexBox box;  // the vertices it may cover where it stands
  };
  std::vector<WalkerBody> walkers_;
  std::vector<int> base_tile_;  // per tile: index into base_, or -1
  int tnx_ = 0, tny_ = 0;
  std::vector<std::vector<BaseVertex>> base_;
  std::vector<float> was_h_;  // refresh_region's scratch, kept to save allocations
  std::vector<std::uint32_t> was_key_;
  std::vector<std::uint8_t> changed_;
};

// The flight as a polyline at constant altitude (or the waypoints' own heights); the
// simulator's poses run along it at constant speed (simulator.cpp).
std::vector<Eigen::Vector3d> path_polyline(const PathSpec& p);

// Colour palettes: two RGB colours mixed by noise.
struct PaletteColours {
  float a[3];
  float b[3];
};
PaletteColours palette_colours(Palette p, SemanticClass c);
Palette default_palette(SemanticClass c);

}  // namespace alight::drivers::sim
