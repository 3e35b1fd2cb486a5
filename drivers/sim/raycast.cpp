// The height-map ray caster: a coarse DDA over 16 x 16-cell blocks that skips blocks the ray
// passes above, then a fine DDA over cells with a sign test of (ray z - bilinear height) at
// each cell boundary. The crossing is found by linear interpolation, which is exact on
// planes. Float arithmetic only (+ - * /), so results are bit-identical across x86-64.
// The march starts where the ray comes down to z_top, a bound on the heights under the ray's
// pixel tile (tile_top): for most rays that is just above the surface they hit, so a plain
// cell march (cast_short) finds the hit in a few cells; rays that need more than kShortCells
// cells go through the hierarchy. Both find the first crossing after the start: the hierarchy
// only skips cells whose maximum lies below the ray. cast_packet casts a packet of rays: the
// short march's set-up runs four rays at a time with SSE2 (setup_short4), and the march itself
// four lanes at a time (march_stream), a lane taking the packet's next ray as soon as its own
// ends (hit, miss or kShortCells cells), so the lanes stay busy however unequal the rays'
// lengths. Where the CPU has AVX2 (use_avx2(), checked once at run time) the set-up and the
// march run eight lanes (setup_short8, march_stream8), else four with SSE2; the eight-lane march
// refills a lane in registers (each field broadcast and blended into it), the four-lane one
// through memory (MarchLanes). Each lane does the scalar code's float operations in the same
// order (std::min(a, b) is _mm_min_ps(b, a), and so on; no FMA), so a packet's hits are
// bit-identical to cast()'s on either path.
#include <algorithm>
#include <cstring>

#include "sse2_lanes.hpp"
#include "world.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if ALIGHT_SIM_AVX2
#include <immintrin.h>

#include <atomic>
#endif

namespace alight::drivers::sim {
namespace {

constexpr float kInf = 3.0e38f;

inline int floor_int(float v) {
  const int i = static_cast<int>(v);
  return (v < static_cast<float>(i)) ? i - 1 : i;
}

// A height-map hit at ray parameter t in cell (i, j), at fractions (fx, fy) inside it.
inline void set_hit(Hit* hit, float t, float ox, float oy, float oz, float dx, float dy, float dz,
                    int i, int j, float fx, float fy) {
  hit->t = t;
  hit->x = ox + t * dx;
  hit->y = oy + t * dy;
  hit->z = oz + t * dz;
  hit->i = i;
  hit->j = j;
  hit->fx = fx;
  hit->fy = fy;
}

inline float clamp01(float v) {
  return v < 0.f ? 0.f : (v > 1.f ? 1.f : v);
}

struct Axis {
  int step = 0;
  float t_next = kInf, t_delta = kInf;
  // inv_dir = 1 / dir (kInf when dir == 0), precomputed once per ray.
  void init(float origin, float dir, float inv_dir, float t, int cell) {
    if (dir > 0.f) {
      step = 1;
      t_delta = inv_dir;
      t_next = (static_cast<float>(cell + 1) - origin) * inv_dir;
    } else if (dir < 0.f) {
      step = -1;
      t_delta = -inv_dir;
      t_next = (static_cast<float>(cell) - origin) * inv_dir;
    } else {
      step = 0;
      t_next = kInf;
      t_delta = kInf;
    }
    if (t_next < t) t_next = t;
  }
};

// The state of march_stream's N lanes while they are refilled (the SSE2 path, N = 4;
// march_stream8 refills in registers).
template <int N>
struct MarchLanes {
  alignas(4 * N) float dz[N], gdx[N], gdy[N], t1[N], x_delta[N], y_delta[N];
  alignas(4 * N) float x_next[N], y_next[N], sa[N], fa[N];
  alignas(4 * N) std::int32_t x_step[N], y_step[N], y_vstep[N];
  alignas(4 * N) std::int32_t i[N], j[N], vtx[N], have_fa[N], steps[N], active[N];
};

// Puts the next queued rays (their cast_short state in `r`) into the lanes whose bit in
// `busy` is clear, and records which ray each lane holds. Plain copies.
template <int N, typename ShortRays>
inline void refill_lanes(MarchLanes<N>& L, int busy, const std::int32_t* queue, int queued,
                         int& next, const float* dz, const ShortRays& r, int nx,
                         std::int32_t* ray) {
  for (int l = 0; l < N && next < queued; ++l) {
    if ((busy >> l) & 1) continue;
    const int k = queue[next++];
    L.dz[l] = dz[k];
    L.gdx[l] = r.gdx[k];
    L.gdy[l] = r.gdy[k];
    L.t1[l] = r.t1[k];
    L.x_delta[l] = r.x_delta[k];
    L.y_delta[l] = r.y_delta[k];
    L.x_next[l] = r.x_next[k];
    L.y_next[l] = r.y_next[k];
    L.sa[l] = r.t0[k];
    L.fa[l] = r.fa[k];
    L.x_step[l] = r.x_step[k];
    L.y_step[l] = r.y_step[k];
    L.y_vstep[l] = r.y_step[k] * nx;
    L.i[l] = r.i[k];
    L.j[l] = r.j[k];
    L.vtx[l] = r.j[k] * nx + r.i[k];
    L.have_fa[l] = r.have_fa[k] != 0 ? -1 : 0;
    L.steps[l] = r.steps[k];
    L.active[l] = -1;
    ray[l] = k;
  }
}

}  // namespace

float World::max_height_in_box(float gx0, float gy0, float gx1, float gy1) const {
  const int ncx = nx_ - 1, ncy = ny_ - 1;
  if (!(gx1 >= 0.f && gy1 >= 0.f && gx0 <= static_cast<float>(ncx) &&
        gy0 <= static_cast<float>(ncy)))
    return -1e30f;  // outside the map (or NaN)
  const int i0 = std::clamp(floor_int(gx0), 0, ncx - 1),
            i1 = std::clamp(floor_int(gx1), 0, ncx - 1);
  const int j0 = std::clamp(floor_int(gy0), 0, ncy - 1),
            j1 = std::clamp(floor_int(gy1), 0, ncy - 1);
  float m = -1e30f;
  const int qi0 = i0 / kQuad, qi1 = i1 / kQuad, qj0 = j0 / kQuad, qj1 = j1 / kQuad;
  // The maximum of a rectangle of a grid (exact in any order: heights are never NaN).
  auto grid_max = [&m](const std::vector<float>& grid, int stride, int ga, int gb, int ra, int rb) {
#if defined(__SSE2__)
    __m128 m4 = _mm_set1_ps(m);
    for (int j = ra; j <= rb; ++j) {
      const float* row = &grid[static_cast<std::size_t>(j) * stride];
      int i = ga;
      for (; i + 4 <= gb + 1; i += 4) m4 = _mm_max_ps(m4, _mm_loadu_ps(row + i));
      for (; i <= gb; ++i) m4 = _mm_max_ps(m4, _mm_set1_ps(row[i]));
    }
    m4 = _mm_max_ps(m4, _mm_shuffle_ps(m4, m4, _MM_SHUFFLE(1, 0, 3, 2)));
    m4 = _mm_max_ps(m4, _mm_shuffle_ps(m4, m4, _MM_SHUFFLE(2, 3, 0, 1)));
    m = _mm_cvtss_f32(m4);
#else
    for (int j = ra; j <= rb; ++j) {
      const float* row = &grid[static_cast<std::size_t>(j) * stride];
      for (int i = ga; i <= gb; ++i) m = std::max(m, row[i]);
    }
#endif
  };
  if ((qi1 - qi0 + 1) * (qj1 - qj0 + 1) <= 64)
    grid_max(quad_max_, qnx_, qi0, qi1, qj0, qj1);
  else
    grid_max(block_max_, bnx_, i0 / kBlock, i1 / kBlock, j0 / kBlock, j1 / kBlock);
  return m;
}

float World::block_bound_in_box(float gx0, float gy0, float gx1, float gy1, bool* exact) const {
  const int ncx = nx_ - 1, ncy = ny_ - 1;
  *exact = true;
  if (!(gx1 >= 0.f && gy1 >= 0.f && gx0 <= static_cast<float>(ncx) &&
        gy0 <= static_cast<float>(ncy)))
    return -1e30f;  // outside the map (or NaN): max_height_in_box's answer
  const int i0 = std::clamp(floor_int(gx0), 0, ncx - 1),
            i1 = std::clamp(floor_int(gx1), 0, ncx - 1);
  const int j0 = std::clamp(floor_int(gy0), 0, ncy - 1),
            j1 = std::clamp(floor_int(gy1), 0, ncy - 1);
  const int qi0 = i0 / kQuad, qi1 = i1 / kQuad, qj0 = j0 / kQuad, qj1 = j1 / kQuad;
  *exact = (qi1 - qi0 + 1) * (qj1 - qj0 + 1) > 64;  // max_height_in_box reads the blocks too
  float m = -1e30f;
  for (int bj = j0 / kBlock; bj <= j1 / kBlock; ++bj) {
    const float* row = &block_max_[static_cast<std::size_t>(bj) * bnx_];
    for (int bi = i0 / kBlock; bi <= i1 / kBlock; ++bi) m = std::max(m, row[bi]);
  }
  return m;
}

float World::tile_top(const float o[3], const float corner_dirs[4][3], bool grouped) const {
  // Cells of horizontal travel per metre of descent, at most, over the tile's rays.
  float run = 0.f, inv_dz[4];
  for (int k = 0; k < 4; ++k) {
    const float* d = corner_dirs[k];
    if (!(d[2] < 0.f)) return zmax_;
    inv_dz[k] = 1.f / d[2];
    const float ax = d[0] < 0.f ? -d[0] : d[0], ay = d[1] < 0.f ? -d[1] : d[1];
    run = std::max(run, (ax + ay) / -d[2]);
  }
  run *= inv_cell_;
  const float zlo = zmin_ - 1e-3f;
  // Slices of the descent about kSliceCells cells long (at most kMaxSlices of them).
  float slice_m = zmax_ + 1e-3f - zlo;
  if (run * slice_m > static_cast<float>(kSliceCells))
    slice_m = std::max(static_cast<float>(kSliceCells) / run, slice_m / kMaxSlices);
  float z_b = std::min(zmax_ + 1e-3f, o[2]);
  if (z_b <= zlo) return zmax_;  // camera below the map's lowest point: no bound
  // The corner rays' grid positions at height z (t clamped at 0: a corner above the camera's
  // height sits at the camera); the top of a slice is the bottom of the one above it.
  float px[4], py[4];
  auto corners_at = [&](float z, float* gx, float* gy) {
#if defined(__SSE2__)
    const __m128 inv = _mm_loadu_ps(inv_dz);
    const __m128 t = _mm_max_ps(_mm_mul_ps(_mm_set1_ps(z - o[2]), inv), _mm_setzero_ps());
    const __m128 dx =
        _mm_set_ps(corner_dirs[3][0], corner_dirs[2][0], corner_dirs[1][0], corner_dirs[0][0]);
    const __m128 dy =
        _mm_set_ps(corner_dirs[3][1], corner_dirs[2][1], corner_dirs[1][1], corner_dirs[0][1]);
    const __m128 ic = _mm_set1_ps(inv_cell_);
    _mm_storeu_ps(gx, _mm_mul_ps(_mm_sub_ps(_mm_add_ps(_mm_set1_ps(o[0]), _mm_mul_ps(t, dx)),
                                            _mm_set1_ps(x0f_)),
                                 ic));
    _mm_storeu_ps(gy, _mm_mul_ps(_mm_sub_ps(_mm_add_ps(_mm_set1_ps(o[1]), _mm_mul_ps(t, dy)),
                                            _mm_set1_ps(y0f_)),
                                 ic));
#else
    for (int k = 0; k < 4; ++k) {
      const float* d = corner_dirs[k];
      const float t = std::max(0.f, (z - o[2]) * inv_dz[k]);
      gx[k] = (o[0] + t * d[0] - x0f_) * inv_cell_;
      gy[k] = (o[1] + t * d[1] - y0f_) * inv_cell_;
    }
#endif
  };
  corners_at(z_b, px, py);
  // Slices are tested in groups: the corner positions are monotone in z (each float operation
  // of corners_at is), so the box of a group's top and bottom corners holds every slice's box,
  // and when the block maxima over it lie below the group's bottom no slice of the group can
  // meet the map. A group that may meet it is retried at half the size; a single slice is the
  // exact test (max_height_in_box over its own box). The slice heights z_b, z_a are computed
  // one slice at a time, as always, so the answer does not depend on the grouping.
  constexpr int kMaxGroup = 16;
  int group = grouped ? kMaxGroup : 1;
  while (z_b > zlo) {
    float z_a = z_b;
    int slices = 0;
    while (slices < group && z_a > zlo) {
      z_a = std::max(zlo, z_a - slice_m);
      ++slices;
    }
    float qx[4], qy[4];
    corners_at(z_a, qx, qy);
    float bx0 = kInf, by0 = kInf, bx1 = -kInf, by1 = -kInf;
    for (int k = 0; k < 4; ++k) {
      bx0 = std::min(bx0, std::min(px[k], qx[k]));
      bx1 = std::max(bx1, std::max(px[k], qx[k]));
      by0 = std::min(by0, std::min(py[k], qy[k]));
      by1 = std::max(by1, std::max(py[k], qy[k]));
    }
    // One cell of margin covers the rounding of the corner rays against the pixels' own.
    // The block maxima bound the quad maxima of the same box from above (and when the box is
    // large enough for max_height_in_box to read the block grid, they are its answer).
    const float gx0 = bx0 - 1.f, gy0 = by0 - 1.f, gx1 = bx1 + 1.f, gy1 = by1 + 1.f;
    bool exact = true;
    float h = (grouped && slices > 1) ? block_bound_in_box(gx0, gy0, gx1, gy1, &exact)
                                      : max_height_in_box(gx0, gy0, gx1, gy1);
    if (h >= z_a) {
      if (slices > 1) {  // some slice of the group may meet the map: retry with half of it
        group = slices / 2;
        continue;
      }
      if (!exact) h = max_height_in_box(gx0, gy0, gx1, gy1);
      if (h >= z_a) return std::min(h, z_b);  // the first slice where a ray may meet the map
    }
    z_b = z_a;
    std::copy(qx, qx + 4, px);
    std::copy(qy, qy + 4, py);
  }
  return -1e30f;  // every slice passes above the heights under it: no ray hits the map
}

bool World::cast(float ox, float oy, float oz, float dx, float dy, float dz, float z_top,
                 Hit* hit) const {
  if (z_top < zmin_) return false;  // tile_top: the rays' footprint misses the map
  if (dz < 0.f) {
    const int r = cast_short(ox, oy, oz, dx, dy, dz, z_top, hit);
    if (r >= 0) return r != 0;
  }
  return cast_hierarchical(ox, oy, oz, dx, dy, dz, z_top, hit);
}

int World::cast_short(float ox, float oy, float oz, float dx, float dy, float dz, float z_top,
                      Hit* hit) const {
  const float gx = (ox - x0f_) * inv_cell_, gy = (oy - y0f_) * inv_cell_;
  ShortRays r;
  setup_short(gx, gy, oz, dx, dy, dz, z_top, &r, 0);
  if (r.mode[0] == 0) return 0;
  return march_short(ox, oy, oz, gx, gy, dx, dy, dz, r, 0, hit);
}

void World::setup_short(float gx, float gy, float oz, float dx, float dy, float dz, float z_top,
                        ShortRays* r, int k) const {
  if (z_top < zmin_) {
    r->mode[k] = 0;
    return;
  }
  if (!(dz < 0.f)) {
    r->mode[k] = 2;
    return;
  }
  const float gdx = dx * inv_cell_, gdy = dy * inv_cell_;
  const float inv_gdx = gdx != 0.f ? 1.f / gdx : kInf;
  const float inv_gdy = gdy != 0.f ? 1.f / gdy : kInf;
  const float inv_dz = 1.f / dz;
  float t0 = std::max(1e-4f, (std::min(z_top, zmax_) + 1e-3f - oz) * inv_dz);
  float t1 = (zmin_ - 1e-3f - oz) * inv_dz;
  auto slab = [&](float o, float d, float inv_d, float hi) {
    if (d == 0.f) return o >= 0.f && o <= hi;
    float ta = -o * inv_d, tb = (hi - o) * inv_d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    return t0 <= t1;
  };
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  if (!slab(gx, gdx, inv_gdx, static_cast<float>(ncx)) ||
      !slab(gy, gdy, inv_gdy, static_cast<float>(ncy))) {
    r->mode[k] = 0;
    return;
  }
  const int i = std::clamp(floor_int(gx + t0 * gdx), 0, ncx - 1);
  const int j = std::clamp(floor_int(gy + t0 * gdy), 0, ncy - 1);
  Axis ax, ay;
  ax.init(gx, gdx, inv_gdx, t0, i);
  ay.init(gy, gdy, inv_gdy, t0, j);
  r->mode[k] = 1;
  r->gdx[k] = gdx;
  r->gdy[k] = gdy;
  r->t0[k] = t0;
  r->t1[k] = t1;
  r->i[k] = i;
  r->j[k] = j;
  r->x_step[k] = ax.step;
  r->x_next[k] = ax.t_next;
  r->x_delta[k] = ax.t_delta;
  r->y_step[k] = ay.step;
  r->y_next[k] = ay.t_next;
  r->y_delta[k] = ay.t_delta;
  r->fa[k] = 0.f;
  r->have_fa[k] = 0;
  r->steps[k] = 0;
}

#if defined(__SSE2__)
namespace {
// std::clamp(v, 0, hi) lane-wise.
inline __m128i clamp4(__m128i v, int hi) {
  const __m128i vhi = _mm_set1_epi32(hi);
  v = _mm_andnot_si128(_mm_srai_epi32(v, 31), v);
  return select(_mm_cmpgt_epi32(v, vhi), vhi, v);
}
// Axis::init for four rays; inv_dir is kInf where dir == 0. The scalar branches, merged: the
// next boundary is float(cell + 1) ahead and float(cell) behind, the step is the
// direction's sign, t_delta = |inv_dir| (kInf for a zero direction), and
// (t_next < t) ? t : t_next is _mm_max_ps(t, t_next) (same result, NaN included).
inline void axis_init4(float origin, __m128 dir, __m128 inv_dir, __m128 t, __m128i cell,
                       __m128i* step, __m128* t_next, __m128* t_delta) {
  const __m128 zero = _mm_setzero_ps();
  const __m128 pos = _mm_cmpgt_ps(dir, zero), neg = _mm_cmplt_ps(dir, zero);
  const __m128i boundary = _mm_sub_epi32(cell, _mm_castps_si128(pos));  // cell + 1 ahead
  const __m128 tn = _mm_mul_ps(_mm_sub_ps(_mm_cvtepi32_ps(boundary), _mm_set1_ps(origin)), inv_dir);
  const __m128 moving = _mm_or_ps(pos, neg);
  *t_delta = _mm_andnot_ps(_mm_set1_ps(-0.f), inv_dir);
  *step = _mm_sub_epi32(_mm_castps_si128(neg), _mm_castps_si128(pos));
  *t_next = _mm_max_ps(t, select(moving, tn, _mm_set1_ps(kInf)));
}
}  // namespace
#endif

void World::setup_short4(float gx, float gy, float oz, const float* dx, const float* dy,
                         const float* dz, const float* z_top, ShortRays* r, int k) const {
#if defined(__SSE2__)
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.f), inf = _mm_set1_ps(kInf);
  const __m128 vdx = _mm_loadu_ps(dx + k), vdy = _mm_loadu_ps(dy + k), vdz = _mm_loadu_ps(dz + k);
  const __m128 vtop = _mm_loadu_ps(z_top + k);
  const __m128 ic = _mm_set1_ps(inv_cell_);
  const __m128 gdx = _mm_mul_ps(vdx, ic), gdy = _mm_mul_ps(vdy, ic);
  const __m128 gdx_zero = _mm_cmpeq_ps(gdx, zero), gdy_zero = _mm_cmpeq_ps(gdy, zero);
  const __m128 inv_gdx = select(gdx_zero, inf, _mm_div_ps(one, gdx));
  const __m128 inv_gdy = select(gdy_zero, inf, _mm_div_ps(one, gdy));
  const __m128 inv_dz = _mm_div_ps(one, vdz);
  const __m128 voz = _mm_set1_ps(oz);
  __m128 t0 = _mm_mul_ps(
      _mm_sub_ps(_mm_add_ps(_mm_min_ps(_mm_set1_ps(zmax_), vtop), _mm_set1_ps(1e-3f)), voz),
      inv_dz);
  t0 = _mm_max_ps(t0, _mm_set1_ps(1e-4f));
  __m128 t1 = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(zmin_ - 1e-3f), voz), inv_dz);
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  // The slab test of setup_short, lane-wise; a ray along the axis keeps t0, t1.
  auto slab = [&](float o, __m128 d_zero, __m128 inv_d, float hi) {
    const __m128 ta = _mm_mul_ps(_mm_set1_ps(-o), inv_d);
    const __m128 tb = _mm_mul_ps(_mm_set1_ps(hi - o), inv_d);
    // (ta > tb) ? tb : ta and (ta > tb) ? ta : tb.
    const __m128 lo = _mm_min_ps(tb, ta), up = _mm_max_ps(ta, tb);
    t0 = select(d_zero, t0, _mm_max_ps(lo, t0));
    t1 = select(d_zero, t1, _mm_min_ps(up, t1));
    const __m128 inside = (o >= 0.f && o <= hi) ? _mm_castsi128_ps(_mm_set1_epi32(-1)) : zero;
    return select(d_zero, inside, _mm_cmple_ps(t0, t1));
  };
  const __m128 pass_x = slab(gx, gdx_zero, inv_gdx, static_cast<float>(ncx));
  const __m128 pass_y = slab(gy, gdy_zero, inv_gdy, static_cast<float>(ncy));
  const __m128 vgx = _mm_set1_ps(gx), vgy = _mm_set1_ps(gy);
  const __m128i i = clamp4(floor_int4(_mm_add_ps(vgx, _mm_mul_ps(t0, gdx))), ncx - 1);
  const __m128i j = clamp4(floor_int4(_mm_add_ps(vgy, _mm_mul_ps(t0, gdy))), ncy - 1);
  __m128i x_step, y_step;
  __m128 x_next, x_delta, y_next, y_delta;
  axis_init4(gx, gdx, inv_gdx, t0, i, &x_step, &x_next, &x_delta);
  axis_init4(gy, gdy, inv_gdy, t0, j, &y_step, &y_next, &y_delta);
  // mode: 0 when the tile misses the map or a slab fails, 2 when the ray does not descend.
  const __m128i miss = _mm_castps_si128(_mm_cmplt_ps(vtop, _mm_set1_ps(zmin_)));
  const __m128i descends = _mm_castps_si128(_mm_cmplt_ps(vdz, zero));
  const __m128i pass = _mm_castps_si128(_mm_and_ps(pass_x, pass_y));
  const __m128i mode = _mm_andnot_si128(
      miss, select(descends, _mm_and_si128(pass, _mm_set1_epi32(1)), _mm_set1_epi32(2)));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->mode + k), mode);
  _mm_storeu_ps(r->gdx + k, gdx);
  _mm_storeu_ps(r->gdy + k, gdy);
  _mm_storeu_ps(r->t0 + k, t0);
  _mm_storeu_ps(r->t1 + k, t1);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->i + k), i);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->j + k), j);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->x_step + k), x_step);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->y_step + k), y_step);
  _mm_storeu_ps(r->x_next + k, x_next);
  _mm_storeu_ps(r->x_delta + k, x_delta);
  _mm_storeu_ps(r->y_next + k, y_next);
  _mm_storeu_ps(r->y_delta + k, y_delta);
  _mm_storeu_ps(r->fa + k, zero);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->have_fa + k), _mm_setzero_si128());
  _mm_storeu_si128(reinterpret_cast<__m128i*>(r->steps + k), _mm_setzero_si128());
#else
  for (int l = k; l < k + 4; ++l) setup_short(gx, gy, oz, dx[l], dy[l], dz[l], z_top[l], r, l);
#endif
}

inline int World::march_short(float ox, float oy, float oz, float gx, float gy, float dx, float dy,
                              float dz, const ShortRays& r, int k, Hit* hit) const {
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  const float gdx = r.gdx[k], gdy = r.gdy[k], t1 = r.t1[k];
  int i = r.i[k], j = r.j[k];
  Axis ax, ay;
  ax.step = r.x_step[k];
  ax.t_next = r.x_next[k];
  ax.t_delta = r.x_delta[k];
  ay.step = r.y_step[k];
  ay.t_next = r.y_next[k];
  ay.t_delta = r.y_delta[k];
  float sa = r.t0[k], fa = r.fa[k];
  bool have_fa = r.have_fa[k] != 0;
  for (int step = r.steps[k]; step < kShortCells; ++step) {
    const float sb = std::min(std::min(ax.t_next, ay.t_next), t1);
    const float cmax = cell_max_[static_cast<std::size_t>(j) * ncx + i];
    const float zsa = oz + sa * dz, zsb = oz + sb * dz;
    if (zsb <= cmax) {  // descending: zsb is the lower end
      const float* h0 = &h_[static_cast<std::size_t>(j) * nx_ + i];
      const float* h1 = h0 + nx_;
      const float h00 = h0[0], h10 = h0[1], h01 = h1[0], h11 = h1[1];
      const float fi = static_cast<float>(i), fj = static_cast<float>(j);
      auto f_at = [&](float s, float z) {
        const float u = clamp01(gx + s * gdx - fi), v = clamp01(gy + s * gdy - fj);
        const float a = h00 + (h10 - h00) * u, b = h01 + (h11 - h01) * u;
        return z - (a + (b - a) * v);
      };
      if (!have_fa) fa = f_at(sa, zsa);
      const float fb = f_at(sb, zsb);
      if (fa <= 0.f || fb <= 0.f) {
        const float w = fa <= 0.f ? 0.f : fa / (fa - fb);
        const float t = sa + (sb - sa) * w;
        set_hit(hit, t, ox, oy, oz, dx, dy, dz, i, j, clamp01(gx + t * gdx - fi),
                clamp01(gy + t * gdy - fj));
        return 1;
      }
      fa = fb;
      have_fa = true;
    } else {
      have_fa = false;
    }
    if (sb >= t1) return 0;
    const bool step_x = ax.t_next <= ay.t_next;
    i += step_x ? ax.step : 0;
    j += step_x ? 0 : ay.step;
    ax.t_next += step_x ? ax.t_delta : 0.f;
    ay.t_next += step_x ? 0.f : ay.t_delta;
    if (i < 0 || i >= ncx || j < 0 || j >= ncy) return 0;
    sa = sb;
  }
  return -1;  // a long march: the hierarchical caster skips the empty blocks
}

void World::march_stream(const float o[3], float gx, float gy, const float* dx, const float* dy,
                         const float* dz, ShortRays* r, const std::int32_t* queue, int queued,
                         Hit* hits) const {
#if defined(__SSE2__)
  // march_short's loop body, lane-wise (each lane does the scalar code's float operations in
  // the same order), but each lane holds its own ray: a lane whose ray finishes (hit: mode 3,
  // miss: mode 4, kShortCells cells done: mode 5) takes the next ray of the queue, so the
  // lanes stay busy however unequal the rays' lengths. Besides march_short's state a lane
  // keeps its vertex index (j * nx + i), stepped with i and j, to address the cell.
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.f);
  const __m128i izero = _mm_setzero_si128();
  auto clamp01_4 = [one, zero](__m128 v) {  // v < 0 ? 0 : (v > 1 ? 1 : v), signed zero and NaN
    const __m128 m = _mm_min_ps(one, v);
    return _mm_andnot_ps(_mm_cmplt_ps(m, zero), m);
  };
  const float oz = o[2];
  const __m128 voz = _mm_set1_ps(oz), vgx = _mm_set1_ps(gx), vgy = _mm_set1_ps(gy);
  // The lanes' state, in memory while lanes are refilled.
  MarchLanes<4> L;
  std::memset(&L, 0, sizeof(L));
  alignas(16) std::int32_t ray[4] = {0, 0, 0, 0};
  auto loadf = [](const float* p) { return _mm_load_ps(p); };
  auto loadi = [](const std::int32_t* p) {
    return _mm_load_si128(reinterpret_cast<const __m128i*>(p));
  };
  auto storei = [](std::int32_t* p, __m128i v) {
    _mm_store_si128(reinterpret_cast<__m128i*>(p), v);
  };
  __m128 vdz = zero, gdx = zero, gdy = zero, t1 = zero, x_delta = zero, y_delta = zero;
  __m128 x_next = zero, y_next = zero, sa = zero, fa = zero, have_fa = zero, active = zero;
  __m128i x_step = izero, y_step = izero, y_vstep = izero, i = izero, j = izero, vtx = izero;
  __m128i steps = izero;
  const __m128i short_cells = _mm_set1_epi32(kShortCells);
  const __m128i last_i = _mm_set1_epi32(ncx - 1), last_j = _mm_set1_epi32(ncy - 1);
  int next = 0;
  for (;;) {
    int lanes = _mm_movemask_ps(active);
    if (lanes != 0xf && next < queued) {
      // Spill what the loop changes, put the next rays into the idle lanes, reload all.
      _mm_store_ps(L.x_next, x_next);
      _mm_store_ps(L.y_next, y_next);
      _mm_store_ps(L.sa, sa);
      _mm_store_ps(L.fa, fa);
      storei(L.i, i);
      storei(L.j, j);
      storei(L.vtx, vtx);
      storei(L.have_fa, _mm_castps_si128(have_fa));
      storei(L.steps, steps);
      storei(L.active, _mm_castps_si128(active));
      refill_lanes(L, lanes, queue, queued, next, dz, *r, nx_, ray);
      vdz = loadf(L.dz);
      gdx = loadf(L.gdx);
      gdy = loadf(L.gdy);
      t1 = loadf(L.t1);
      x_delta = loadf(L.x_delta);
      y_delta = loadf(L.y_delta);
      x_next = loadf(L.x_next);
      y_next = loadf(L.y_next);
      sa = loadf(L.sa);
      fa = loadf(L.fa);
      x_step = loadi(L.x_step);
      y_step = loadi(L.y_step);
      y_vstep = loadi(L.y_vstep);
      i = loadi(L.i);
      j = loadi(L.j);
      vtx = loadi(L.vtx);
      have_fa = _mm_castsi128_ps(loadi(L.have_fa));
      steps = loadi(L.steps);
      active = _mm_castsi128_ps(loadi(L.active));
      lanes = _mm_movemask_ps(active);
    }
    if (lanes == 0) break;
    const __m128 sb = _mm_min_ps(t1, _mm_min_ps(y_next, x_next));
    // Idle lanes may sit outside the map: they read vertex 0. The cell is vertex - j.
    const __m128i live = _mm_castps_si128(active);
    const __m128i vertex = _mm_and_si128(live, vtx);
    alignas(16) std::int32_t vi[4], ci[4];
    storei(vi, vertex);
    storei(ci, _mm_sub_epi32(vertex, _mm_and_si128(live, j)));
    const __m128 cmax =
        _mm_setr_ps(cell_max_[ci[0]], cell_max_[ci[1]], cell_max_[ci[2]], cell_max_[ci[3]]);
    const __m128 zsb = _mm_add_ps(voz, _mm_mul_ps(sb, vdz));
    const __m128 below = _mm_and_ps(active, _mm_cmple_ps(zsb, cmax));
    if (_mm_movemask_ps(below) != 0) {
      const float* h = h_.data();
      const __m128 p0 = _mm_loadh_pi(_mm_loadl_pi(zero, reinterpret_cast<const __m64*>(h + vi[0])),
                                     reinterpret_cast<const __m64*>(h + vi[1]));
      const __m128 p1 = _mm_loadh_pi(_mm_loadl_pi(zero, reinterpret_cast<const __m64*>(h + vi[2])),
                                     reinterpret_cast<const __m64*>(h + vi[3]));
      const float* hn = h + nx_;
      const __m128 q0 = _mm_loadh_pi(_mm_loadl_pi(zero, reinterpret_cast<const __m64*>(hn + vi[0])),
                                     reinterpret_cast<const __m64*>(hn + vi[1]));
      const __m128 q1 = _mm_loadh_pi(_mm_loadl_pi(zero, reinterpret_cast<const __m64*>(hn + vi[2])),
                                     reinterpret_cast<const __m64*>(hn + vi[3]));
      const __m128 a00 = _mm_shuffle_ps(p0, p1, _MM_SHUFFLE(2, 0, 2, 0));
      const __m128 a10 = _mm_shuffle_ps(p0, p1, _MM_SHUFFLE(3, 1, 3, 1));
      const __m128 a01 = _mm_shuffle_ps(q0, q1, _MM_SHUFFLE(2, 0, 2, 0));
      const __m128 a11 = _mm_shuffle_ps(q0, q1, _MM_SHUFFLE(3, 1, 3, 1));
      const __m128 fi = _mm_cvtepi32_ps(i), fj = _mm_cvtepi32_ps(j);
      auto f_at = [&](__m128 s, __m128 z) {
        const __m128 u = clamp01_4(_mm_sub_ps(_mm_add_ps(vgx, _mm_mul_ps(s, gdx)), fi));
        const __m128 v = clamp01_4(_mm_sub_ps(_mm_add_ps(vgy, _mm_mul_ps(s, gdy)), fj));
        const __m128 a = _mm_add_ps(a00, _mm_mul_ps(_mm_sub_ps(a10, a00), u));
        const __m128 b = _mm_add_ps(a01, _mm_mul_ps(_mm_sub_ps(a11, a01), u));
        return _mm_sub_ps(z, _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), v)));
      };
      // The entry value is evaluated only where some lane below lacks it (after a cell the ray
      // passed above), as march_short does.
      const __m128 need_fa = _mm_andnot_ps(have_fa, below);
      const __m128 fa_now =
          _mm_movemask_ps(need_fa) == 0
              ? fa
              : select(have_fa, fa, f_at(sa, _mm_add_ps(voz, _mm_mul_ps(sa, vdz))));
      const __m128 fb = f_at(sb, zsb);
      const __m128 fa_low = _mm_cmple_ps(fa_now, zero);
      const __m128 hit = _mm_and_ps(below, _mm_or_ps(fa_low, _mm_cmple_ps(fb, zero)));
      const int hit_bits = _mm_movemask_ps(hit);
      if (hit_bits != 0) {
        const __m128 w = select(fa_low, zero, _mm_div_ps(fa_now, _mm_sub_ps(fa_now, fb)));
        const __m128 t = _mm_add_ps(sa, _mm_mul_ps(_mm_sub_ps(sb, sa), w));
        const __m128 hfx = clamp01_4(_mm_sub_ps(_mm_add_ps(vgx, _mm_mul_ps(t, gdx)), fi));
        const __m128 hfy = clamp01_4(_mm_sub_ps(_mm_add_ps(vgy, _mm_mul_ps(t, gdy)), fj));
        alignas(16) float hit_t[4], hit_fx[4], hit_fy[4];
        alignas(16) std::int32_t hit_i[4], hit_j[4];
        _mm_store_ps(hit_t, t);
        _mm_store_ps(hit_fx, hfx);
        _mm_store_ps(hit_fy, hfy);
        storei(hit_i, i);
        storei(hit_j, j);
        for (int l = 0; l < 4; ++l)
          if ((hit_bits >> l) & 1) {
            const int k = ray[l];
            set_hit(&hits[k], hit_t[l], o[0], o[1], oz, dx[k], dy[k], dz[k], hit_i[l], hit_j[l],
                    hit_fx[l], hit_fy[l]);
            r->mode[k] = 3;
          }
        active = _mm_andnot_ps(hit, active);
      }
      fa = select(below, fb, fa);
      have_fa = below;
    } else {
      have_fa = zero;
    }
    // Lanes that did not hit: leave the map's depth range or step to the next cell.
    const __m128 done = _mm_and_ps(active, _mm_cmpge_ps(sb, t1));
    active = _mm_andnot_ps(done, active);
    const __m128 step_x = _mm_cmple_ps(x_next, y_next);
    const __m128i sx = _mm_castps_si128(step_x);
    const __m128i ia = _mm_castps_si128(active);
    const __m128i di = _mm_and_si128(ia, _mm_and_si128(sx, x_step));
    const __m128i dj = _mm_and_si128(ia, _mm_andnot_si128(sx, y_step));
    i = _mm_add_epi32(i, di);
    j = _mm_add_epi32(j, dj);
    vtx = _mm_add_epi32(vtx, _mm_or_si128(di, _mm_and_si128(ia, _mm_andnot_si128(sx, y_vstep))));
    x_next = select(active, _mm_add_ps(x_next, _mm_and_ps(step_x, x_delta)), x_next);
    y_next = select(active, _mm_add_ps(y_next, _mm_andnot_ps(step_x, y_delta)), y_next);
    const __m128i out =
        _mm_or_si128(_mm_or_si128(_mm_cmplt_epi32(i, izero), _mm_cmpgt_epi32(i, last_i)),
                     _mm_or_si128(_mm_cmplt_epi32(j, izero), _mm_cmpgt_epi32(j, last_j)));
    const __m128 missed = _mm_or_ps(done, _mm_and_ps(active, _mm_castsi128_ps(out)));
    active = _mm_andnot_ps(missed, active);
    sa = select(active, sb, sa);
    steps = _mm_sub_epi32(steps, _mm_castps_si128(active));
    const __m128 gave_up =
        _mm_and_ps(active, _mm_castsi128_ps(_mm_cmpeq_epi32(steps, short_cells)));
    active = _mm_andnot_ps(gave_up, active);
    const int missed_bits = _mm_movemask_ps(missed), gave_up_bits = _mm_movemask_ps(gave_up);
    if ((missed_bits | gave_up_bits) != 0)
      for (int l = 0; l < 4; ++l) {
        if ((missed_bits >> l) & 1) r->mode[ray[l]] = 4;
        if ((gave_up_bits >> l) & 1) r->mode[ray[l]] = 5;
      }
  }
#else
  (void)o, (void)gx, (void)gy, (void)dx, (void)dy, (void)dz, (void)r, (void)queue, (void)queued,
      (void)hits;
#endif
}

#if ALIGHT_SIM_AVX2
// march_stream with eight lanes (AVX2), chosen at run time (use_avx2()): the same per-lane
// operations (no FMA: the target adds AVX2 only, and drivers/ builds with -ffp-contract=off),
// so both widths give the same bits. The compares keep SSE's ordered predicates (false on NaN).
#pragma GCC push_options
#pragma GCC target("avx2")
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // the lambdas below are inlined, never an ABI edge
void World::march_stream8(const float o[3], float gx, float gy, const float* dx, const float* dy,
                          const float* dz, ShortRays* r, const std::int32_t* queue, int queued,
                          Hit* hits) const {
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f);
  const __m256i izero = _mm256_setzero_si256();
  auto le = [](__m256 a, __m256 b) { return _mm256_cmp_ps(a, b, _CMP_LE_OS); };
  auto sel = [](__m256 mask, __m256 a, __m256 b) {
    return _mm256_or_ps(_mm256_and_ps(mask, a), _mm256_andnot_ps(mask, b));
  };
  auto clamp01_8 = [one, zero](__m256 v) {  // v < 0 ? 0 : (v > 1 ? 1 : v), as clamp01_4
    const __m256 m = _mm256_min_ps(one, v);
    return _mm256_andnot_ps(_mm256_cmp_ps(m, zero, _CMP_LT_OS), m);
  };
  const float oz = o[2];
  const __m256 voz = _mm256_set1_ps(oz), vgx = _mm256_set1_ps(gx), vgy = _mm256_set1_ps(gy);
  alignas(32) std::int32_t ray[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  const __m256i lane_ids = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
  const __m256i vnx = _mm256_set1_epi32(nx_);
  auto storei = [](std::int32_t* p, __m256i v) {
    _mm256_store_si256(reinterpret_cast<__m256i*>(p), v);
  };
  __m256 vdz = zero, gdx = zero, gdy = zero, t1 = zero, x_delta = zero, y_delta = zero;
  __m256 x_next = zero, y_next = zero, sa = zero, fa = zero, have_fa = zero, active = zero;
  __m256i x_step = izero, y_step = izero, i = izero, j = izero;
  __m256i steps = izero;
  const __m256i short_cells = _mm256_set1_epi32(kShortCells);
  const __m256i last_i = _mm256_set1_epi32(ncx - 1), last_j = _mm256_set1_epi32(ncy - 1);
  int next = 0;
  for (;;) {
    int lanes = _mm256_movemask_ps(active);
    if (lanes != 0xff && next < queued) {
      // Put the next rays into the idle lanes, in registers: each field of a new lane is
      // broadcast and blended into its lane (no round trip through memory, whose scalar
      // stores and wide reloads stall store forwarding). fa, have_fa and steps start at 0
      // (the set-up's values), and x_step, y_step are the signs of gdx, gdy (as the set-up
      // computes them), so those are set for all new lanes at once below.
      const int idle = ~lanes & 0xff;
      int fresh = 0;
      for (int bits = idle; bits != 0 && next < queued; bits &= bits - 1) {
        const int l = __builtin_ctz(static_cast<unsigned>(bits));
        const int k = queue[next++];
        fresh |= 1 << l;
        const __m256 m = _mm256_castsi256_ps(_mm256_cmpeq_epi32(lane_ids, _mm256_set1_epi32(l)));
        auto putf = [m](__m256& v, float x) { v = _mm256_blendv_ps(v, _mm256_set1_ps(x), m); };
        auto puti = [m](__m256i& v, std::int32_t x) {
          v = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(v),
                                                   _mm256_castsi256_ps(_mm256_set1_epi32(x)), m));
        };
        putf(vdz, dz[k]);
        putf(gdx, r->gdx[k]);
        putf(gdy, r->gdy[k]);
        putf(t1, r->t1[k]);
        putf(x_delta, r->x_delta[k]);
        putf(y_delta, r->y_delta[k]);
        putf(x_next, r->x_next[k]);
        putf(y_next, r->y_next[k]);
        putf(sa, r->t0[k]);
        puti(i, r->i[k]);
        puti(j, r->j[k]);
        ray[l] = k;
      }
      const __m256 fresh_mask = _mm256_castsi256_ps(
          _mm256_cmpgt_epi32(_mm256_and_si256(_mm256_set1_epi32(fresh), lane_bits), izero));
      fa = _mm256_andnot_ps(fresh_mask, fa);
      have_fa = _mm256_andnot_ps(fresh_mask, have_fa);
      steps = _mm256_andnot_si256(_mm256_castps_si256(fresh_mask), steps);
      active = _mm256_or_ps(active, fresh_mask);
      // (dir < 0) - (dir > 0) as ints: axis_init8's step (the same for the lanes kept).
      x_step = _mm256_sub_epi32(_mm256_castps_si256(_mm256_cmp_ps(gdx, zero, _CMP_LT_OS)),
                                _mm256_castps_si256(_mm256_cmp_ps(gdx, zero, _CMP_GT_OS)));
      y_step = _mm256_sub_epi32(_mm256_castps_si256(_mm256_cmp_ps(gdy, zero, _CMP_LT_OS)),
                                _mm256_castps_si256(_mm256_cmp_ps(gdy, zero, _CMP_GT_OS)));
      lanes = _mm256_movemask_ps(active);
    }
    if (lanes == 0) break;
    const __m256 sb = _mm256_min_ps(t1, _mm256_min_ps(y_next, x_next));
    const __m256i live = _mm256_castps_si256(active);
    // The vertex j * nx + i (idle lanes: 0); the cell is vertex - j.
    const __m256i vertex = _mm256_and_si256(live, _mm256_add_epi32(_mm256_mullo_epi32(j, vnx), i));
    alignas(32) std::int32_t vi[8], ci[8];
    storei(vi, vertex);
    storei(ci, _mm256_sub_epi32(vertex, _mm256_and_si256(live, j)));
    const float* cm = cell_max_.data();
    const __m256 cmax = _mm256_setr_ps(cm[ci[0]], cm[ci[1]], cm[ci[2]], cm[ci[3]], cm[ci[4]],
                                       cm[ci[5]], cm[ci[6]], cm[ci[7]]);
    const __m256 zsb = _mm256_add_ps(voz, _mm256_mul_ps(sb, vdz));
    const __m256 below = _mm256_and_ps(active, le(zsb, cmax));
    if (_mm256_movemask_ps(below) != 0) {
      const float* h = h_.data();
      // (h[v], h[v + 1]) pairs: lanes 0-3 in the low half, 4-7 in the high half.
      auto pairs = [](const float* p, const std::int32_t* v, int l0) {
        const __m128 lo =
            _mm_loadh_pi(_mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p + v[l0])),
                         reinterpret_cast<const __m64*>(p + v[l0 + 1]));
        const __m128 hi = _mm_loadh_pi(
            _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p + v[l0 + 4])),
            reinterpret_cast<const __m64*>(p + v[l0 + 5]));
        return _mm256_set_m128(hi, lo);
      };
      const __m256 p0 = pairs(h, vi, 0), p1 = pairs(h, vi, 2);
      const __m256 q0 = pairs(h + nx_, vi, 0), q1 = pairs(h + nx_, vi, 2);
      const __m256 a00 = _mm256_shuffle_ps(p0, p1, _MM_SHUFFLE(2, 0, 2, 0));
      const __m256 a10 = _mm256_shuffle_ps(p0, p1, _MM_SHUFFLE(3, 1, 3, 1));
      const __m256 a01 = _mm256_shuffle_ps(q0, q1, _MM_SHUFFLE(2, 0, 2, 0));
      const __m256 a11 = _mm256_shuffle_ps(q0, q1, _MM_SHUFFLE(3, 1, 3, 1));
      const __m256 fi = _mm256_cvtepi32_ps(i), fj = _mm256_cvtepi32_ps(j);
      auto f_at = [&](__m256 s, __m256 z) {
        const __m256 u = clamp01_8(_mm256_sub_ps(_mm256_add_ps(vgx, _mm256_mul_ps(s, gdx)), fi));
        const __m256 v = clamp01_8(_mm256_sub_ps(_mm256_add_ps(vgy, _mm256_mul_ps(s, gdy)), fj));
        const __m256 a = _mm256_add_ps(a00, _mm256_mul_ps(_mm256_sub_ps(a10, a00), u));
        const __m256 b = _mm256_add_ps(a01, _mm256_mul_ps(_mm256_sub_ps(a11, a01), u));
        return _mm256_sub_ps(z, _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), v)));
      };
      const __m256 need_fa = _mm256_andnot_ps(have_fa, below);
      const __m256 fa_now =
          _mm256_movemask_ps(need_fa) == 0
              ? fa
              : sel(have_fa, fa, f_at(sa, _mm256_add_ps(voz, _mm256_mul_ps(sa, vdz))));
      const __m256 fb = f_at(sb, zsb);
      const __m256 fa_low = le(fa_now, zero);
      const __m256 hit = _mm256_and_ps(below, _mm256_or_ps(fa_low, le(fb, zero)));
      const int hit_bits = _mm256_movemask_ps(hit);
      if (hit_bits != 0) {
        const __m256 w = sel(fa_low, zero, _mm256_div_ps(fa_now, _mm256_sub_ps(fa_now, fb)));
        const __m256 t = _mm256_add_ps(sa, _mm256_mul_ps(_mm256_sub_ps(sb, sa), w));
        const __m256 hfx = clamp01_8(_mm256_sub_ps(_mm256_add_ps(vgx, _mm256_mul_ps(t, gdx)), fi));
        const __m256 hfy = clamp01_8(_mm256_sub_ps(_mm256_add_ps(vgy, _mm256_mul_ps(t, gdy)), fj));
        alignas(32) float hit_t[8], hit_fx[8], hit_fy[8];
        alignas(32) std::int32_t hit_i[8], hit_j[8];
        _mm256_store_ps(hit_t, t);
        _mm256_store_ps(hit_fx, hfx);
        _mm256_store_ps(hit_fy, hfy);
        storei(hit_i, i);
        storei(hit_j, j);
        for (int bits = hit_bits; bits != 0; bits &= bits - 1) {
          const int l = __builtin_ctz(static_cast<unsigned>(bits));
          const int k = ray[l];
          set_hit(&hits[k], hit_t[l], o[0], o[1], oz, dx[k], dy[k], dz[k], hit_i[l], hit_j[l],
                  hit_fx[l], hit_fy[l]);
          r->mode[k] = 3;
        }
        active = _mm256_andnot_ps(hit, active);
      }
      fa = sel(below, fb, fa);
      have_fa = below;
    } else {
      have_fa = zero;
    }
    const __m256 done = _mm256_and_ps(active, _mm256_cmp_ps(sb, t1, _CMP_GE_OS));
    active = _mm256_andnot_ps(done, active);
    const __m256 step_x = le(x_next, y_next);
    const __m256i sx = _mm256_castps_si256(step_x);
    const __m256i ia = _mm256_castps_si256(active);
    const __m256i di = _mm256_and_si256(ia, _mm256_and_si256(sx, x_step));
    const __m256i dj = _mm256_and_si256(ia, _mm256_andnot_si256(sx, y_step));
    i = _mm256_add_epi32(i, di);
    j = _mm256_add_epi32(j, dj);
    x_next = sel(active, _mm256_add_ps(x_next, _mm256_and_ps(step_x, x_delta)), x_next);
    y_next = sel(active, _mm256_add_ps(y_next, _mm256_andnot_ps(step_x, y_delta)), y_next);
    const __m256i out = _mm256_or_si256(
        _mm256_or_si256(_mm256_cmpgt_epi32(izero, i), _mm256_cmpgt_epi32(i, last_i)),
        _mm256_or_si256(_mm256_cmpgt_epi32(izero, j), _mm256_cmpgt_epi32(j, last_j)));
    const __m256 missed = _mm256_or_ps(done, _mm256_and_ps(active, _mm256_castsi256_ps(out)));
    active = _mm256_andnot_ps(missed, active);
    sa = sel(active, sb, sa);
    steps = _mm256_sub_epi32(steps, _mm256_castps_si256(active));
    const __m256 gave_up =
        _mm256_and_ps(active, _mm256_castsi256_ps(_mm256_cmpeq_epi32(steps, short_cells)));
    active = _mm256_andnot_ps(gave_up, active);
    const int missed_bits = _mm256_movemask_ps(missed), gave_up_bits = _mm256_movemask_ps(gave_up);
    for (int bits = missed_bits | gave_up_bits; bits != 0; bits &= bits - 1) {
      const int l = __builtin_ctz(static_cast<unsigned>(bits));
      r->mode[ray[l]] = ((gave_up_bits >> l) & 1) ? 5 : 4;
    }
  }
}

// setup_short4 for eight rays (AVX2): the same lane-wise operations.
void World::setup_short8(float gx, float gy, float oz, const float* dx, const float* dy,
                         const float* dz, const float* z_top, ShortRays* r, int k) const {
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f), inf = _mm256_set1_ps(kInf);
  auto sel = [](__m256 mask, __m256 a, __m256 b) {
    return _mm256_or_ps(_mm256_and_ps(mask, a), _mm256_andnot_ps(mask, b));
  };
  auto sel_i = [](__m256i mask, __m256i a, __m256i b) {
    return _mm256_or_si256(_mm256_and_si256(mask, a), _mm256_andnot_si256(mask, b));
  };
  auto floor_int8 = [](__m256 v) {  // floor_int4
    const __m256i i = _mm256_cvttps_epi32(v);
    return _mm256_add_epi32(
        i, _mm256_castps_si256(_mm256_cmp_ps(v, _mm256_cvtepi32_ps(i), _CMP_LT_OS)));
  };
  auto clamp8 = [&](__m256i v, int hi) {  // clamp4
    const __m256i vhi = _mm256_set1_epi32(hi);
    v = _mm256_andnot_si256(_mm256_srai_epi32(v, 31), v);
    return sel_i(_mm256_cmpgt_epi32(v, vhi), vhi, v);
  };
  auto axis_init8 = [&](float origin, __m256 dir, __m256 inv_dir, __m256 t, __m256i cell,
                        __m256i* step, __m256* t_next, __m256* t_delta) {  // axis_init4
    const __m256 pos = _mm256_cmp_ps(dir, zero, _CMP_GT_OS);
    const __m256 neg = _mm256_cmp_ps(dir, zero, _CMP_LT_OS);
    const __m256i boundary = _mm256_sub_epi32(cell, _mm256_castps_si256(pos));
    const __m256 tn =
        _mm256_mul_ps(_mm256_sub_ps(_mm256_cvtepi32_ps(boundary), _mm256_set1_ps(origin)), inv_dir);
    const __m256 moving = _mm256_or_ps(pos, neg);
    *t_delta = _mm256_andnot_ps(_mm256_set1_ps(-0.f), inv_dir);
    *step = _mm256_sub_epi32(_mm256_castps_si256(neg), _mm256_castps_si256(pos));
    *t_next = _mm256_max_ps(t, sel(moving, tn, inf));
  };
  const __m256 vdx = _mm256_loadu_ps(dx + k), vdy = _mm256_loadu_ps(dy + k);
  const __m256 vdz = _mm256_loadu_ps(dz + k), vtop = _mm256_loadu_ps(z_top + k);
  const __m256 ic = _mm256_set1_ps(inv_cell_);
  const __m256 gdx = _mm256_mul_ps(vdx, ic), gdy = _mm256_mul_ps(vdy, ic);
  const __m256 gdx_zero = _mm256_cmp_ps(gdx, zero, _CMP_EQ_OQ);
  const __m256 gdy_zero = _mm256_cmp_ps(gdy, zero, _CMP_EQ_OQ);
  const __m256 inv_gdx = sel(gdx_zero, inf, _mm256_div_ps(one, gdx));
  const __m256 inv_gdy = sel(gdy_zero, inf, _mm256_div_ps(one, gdy));
  const __m256 inv_dz = _mm256_div_ps(one, vdz);
  const __m256 voz = _mm256_set1_ps(oz);
  __m256 t0 = _mm256_mul_ps(
      _mm256_sub_ps(
          _mm256_add_ps(_mm256_min_ps(_mm256_set1_ps(zmax_), vtop), _mm256_set1_ps(1e-3f)), voz),
      inv_dz);
  t0 = _mm256_max_ps(t0, _mm256_set1_ps(1e-4f));
  __m256 t1 = _mm256_mul_ps(_mm256_sub_ps(_mm256_set1_ps(zmin_ - 1e-3f), voz), inv_dz);
  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  auto slab = [&](float o, __m256 d_zero, __m256 inv_d, float hi) {
    const __m256 ta = _mm256_mul_ps(_mm256_set1_ps(-o), inv_d);
    const __m256 tb = _mm256_mul_ps(_mm256_set1_ps(hi - o), inv_d);
    const __m256 lo = _mm256_min_ps(tb, ta), up = _mm256_max_ps(ta, tb);
    t0 = sel(d_zero, t0, _mm256_max_ps(lo, t0));
    t1 = sel(d_zero, t1, _mm256_min_ps(up, t1));
    const __m256 inside = (o >= 0.f && o <= hi) ? _mm256_castsi256_ps(_mm256_set1_epi32(-1)) : zero;
    return sel(d_zero, inside, _mm256_cmp_ps(t0, t1, _CMP_LE_OS));
  };
  const __m256 pass_x = slab(gx, gdx_zero, inv_gdx, static_cast<float>(ncx));
  const __m256 pass_y = slab(gy, gdy_zero, inv_gdy, static_cast<float>(ncy));
  const __m256 vgx = _mm256_set1_ps(gx), vgy = _mm256_set1_ps(gy);
  const __m256i i = clamp8(floor_int8(_mm256_add_ps(vgx, _mm256_mul_ps(t0, gdx))), ncx - 1);
  const __m256i j = clamp8(floor_int8(_mm256_add_ps(vgy, _mm256_mul_ps(t0, gdy))), ncy - 1);
  __m256i x_step, y_step;
  __m256 x_next, x_delta, y_next, y_delta;
  axis_init8(gx, gdx, inv_gdx, t0, i, &x_step, &x_next, &x_delta);
  axis_init8(gy, gdy, inv_gdy, t0, j, &y_step, &y_next, &y_delta);
  const __m256i miss = _mm256_castps_si256(_mm256_cmp_ps(vtop, _mm256_set1_ps(zmin_), _CMP_LT_OS));
  const __m256i descends = _mm256_castps_si256(_mm256_cmp_ps(vdz, zero, _CMP_LT_OS));
  const __m256i pass = _mm256_castps_si256(_mm256_and_ps(pass_x, pass_y));
  const __m256i mode = _mm256_andnot_si256(
      miss, sel_i(descends, _mm256_and_si256(pass, _mm256_set1_epi32(1)), _mm256_set1_epi32(2)));
  auto storei = [](std::int32_t* p, __m256i v) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
  };
  storei(r->mode + k, mode);
  _mm256_storeu_ps(r->gdx + k, gdx);
  _mm256_storeu_ps(r->gdy + k, gdy);
  _mm256_storeu_ps(r->t0 + k, t0);
  _mm256_storeu_ps(r->t1 + k, t1);
  storei(r->i + k, i);
  storei(r->j + k, j);
  storei(r->x_step + k, x_step);
  storei(r->y_step + k, y_step);
  _mm256_storeu_ps(r->x_next + k, x_next);
  _mm256_storeu_ps(r->x_delta + k, x_delta);
  _mm256_storeu_ps(r->y_next + k, y_next);
  _mm256_storeu_ps(r->y_delta + k, y_delta);
  _mm256_storeu_ps(r->fa + k, zero);
  storei(r->have_fa + k, _mm256_setzero_si256());
  storei(r->steps + k, _mm256_setzero_si256());
}

#pragma GCC diagnostic pop
#pragma GCC pop_options

namespace {
std::atomic<int> g_march_width{0};  // 0: widest the CPU has, 4: SSE2 only
}  // namespace

bool World::use_avx2() {
  static const bool has_avx2 = __builtin_cpu_supports("avx2") != 0;
  return has_avx2 && g_march_width.load(std::memory_order_relaxed) != 4;
}
void World::set_march_width(int lanes) {
  g_march_width.store(lanes == 4 ? 4 : 0, std::memory_order_relaxed);
}
#else
bool World::use_avx2() {
  return false;
}
void World::set_march_width(int) {}
#endif

void World::cast_packet(const float o[3], const float* dx, const float* dy, const float* dz,
                        const float* z_top, int n, Hit* hits, std::uint8_t* is_hit) const {
  const float ox = o[0], oy = o[1], oz = o[2];
  const float gx = (ox - x0f_) * inv_cell_, gy = (oy - y0f_) * inv_cell_;
  ShortRays r;
  int k = 0;
#if ALIGHT_SIM_AVX2
  const bool avx2 = use_avx2();
  if (avx2)
    for (; k + 8 <= n; k += 8) setup_short8(gx, gy, oz, dx, dy, dz, z_top, &r, k);
#endif
  for (; k + 4 <= n; k += 4) setup_short4(gx, gy, oz, dx, dy, dz, z_top, &r, k);
  for (; k < n; ++k) setup_short(gx, gy, oz, dx[k], dy[k], dz[k], z_top[k], &r, k);
#if defined(__SSE2__)
  // The descending rays march four at a time, each lane taking the next ray when its own ends.
  std::int32_t queue[kPacket];
  int queued = 0;
  for (k = 0; k < n; ++k)
    if (r.mode[k] == 1) queue[queued++] = k;
#if ALIGHT_SIM_AVX2
  if (avx2)
    march_stream8(o, gx, gy, dx, dy, dz, &r, queue, queued, hits);
  else
#endif
    march_stream(o, gx, gy, dx, dy, dz, &r, queue, queued, hits);
#endif
  for (k = 0; k < n; ++k) {
    int result = r.mode[k] == 3 ? 1 : 0;
    if (r.mode[k] == 1)
      result = march_short(ox, oy, oz, gx, gy, dx[k], dy[k], dz[k], r, k, &hits[k]);
    if (r.mode[k] == 2 || r.mode[k] == 5 || result < 0)
      result = cast_hierarchical(ox, oy, oz, dx[k], dy[k], dz[k], z_top[k], &hits[k]) ? 1 : 0;
    is_hit[k] = static_cast<std::uint8_t>(result);
  }
}

bool World::cast_hierarchical(float ox, float oy, float oz, float dx, float dy, float dz,
                              float z_top, Hit* hit) const {
  const float gx = (ox - x0f_) * inv_cell_, gy = (oy - y0f_) * inv_cell_;
  const float gdx = dx * inv_cell_, gdy = dy * inv_cell_;
  const float inv_gdx = gdx != 0.f ? 1.f / gdx : kInf;
  const float inv_gdy = gdy != 0.f ? 1.f / gdy : kInf;
  const float inv_dz = dz != 0.f ? 1.f / dz : kInf;
  float t0 = 1e-4f, t1 = kInf;
  auto slab = [&](float o, float d, float inv_d, float lo, float hi) {
    if (d == 0.f) return o >= lo && o <= hi;
    float ta = (lo - o) * inv_d, tb = (hi - o) * inv_d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    return t0 <= t1;
  };
  const float gmax_x = static_cast<float>(nx_ - 1), gmax_y = static_cast<float>(ny_ - 1);
  if (!slab(gx, gdx, inv_gdx, 0.f, gmax_x) || !slab(gy, gdy, inv_gdy, 0.f, gmax_y) ||
      !slab(oz, dz, inv_dz, zmin_ - 1e-3f,
            std::min(z_top, zmax_) + 1e-3f))  // margins absorb rounding
    return false;

  const int ncx = nx_ - 1, ncy = ny_ - 1;  // cells
  constexpr float kInvBlock = 1.0f / kBlock;
  const float bgx = gx * kInvBlock, bgy = gy * kInvBlock;
  const float bdx = gdx * kInvBlock, bdy = gdy * kInvBlock;
  // Level 2: super-blocks of kSuper x kSuper blocks, for long, grazing rays.
  constexpr float kInvSuper = 1.0f / (kBlock * kSuper);
  const float sgx = gx * kInvSuper, sgy = gy * kInvSuper;
  const float sdx = gdx * kInvSuper, sdy = gdy * kInvSuper;
  int si = std::clamp(floor_int(sgx + t0 * sdx), 0, snx_ - 1);
  int sj = std::clamp(floor_int(sgy + t0 * sdy), 0, sny_ - 1);
  Axis sax, say;
  sax.init(sgx, sdx, inv_gdx * (kBlock * kSuper), t0, si);
  say.init(sgy, sdy, inv_gdy * (kBlock * kSuper), t0, sj);
  float sa_t = t0;
  while (sa_t < t1) {
    const float st_b = std::min(std::min(sax.t_next, say.t_next), t1);
    const float smax = super_max_[static_cast<std::size_t>(sj) * snx_ + si];
    const float sza = oz + sa_t * dz, szb = oz + st_b * dz;
    if (std::min(sza, szb) <= smax) {
      float ts0 = sa_t;
      if (dz < 0.f && sza > smax) ts0 = (smax - oz) * inv_dz;
      const int bi0 = si * kSuper, bi1 = std::min(bi0 + kSuper, bnx_) - 1;
      const int bj0 = sj * kSuper, bj1 = std::min(bj0 + kSuper, bny_) - 1;
      int bi = std::clamp(floor_int(bgx + ts0 * bdx), bi0, bi1);
      int bj = std::clamp(floor_int(bgy + ts0 * bdy), bj0, bj1);
      Axis bax, bay;
      bax.init(bgx, bdx, inv_gdx * kBlock, ts0, bi);
      bay.init(bgy, bdy, inv_gdy * kBlock, ts0, bj);
      float ta = ts0;
      while (ta < st_b) {
        const float tb = std::min(std::min(bax.t_next, bay.t_next), st_b);
        const float bmax = block_max_[static_cast<std::size_t>(bj) * bnx_ + bi];
        const float za = oz + ta * dz, zb = oz + tb * dz;
        if (std::min(za, zb) <= bmax) {
          float ts = ta;
          if (dz < 0.f && za > bmax) ts = (bmax - oz) * inv_dz;
          // Fine march through this block's cells from ts to tb.
          const int ci0 = bi * kBlock, ci1 = std::min(ci0 + kBlock, ncx) - 1;
          const int cj0 = bj * kBlock, cj1 = std::min(cj0 + kBlock, ncy) - 1;
          const float bmin = block_min_[static_cast<std::size_t>(bj) * bnx_ + bi];
          if (bmin == bmax && dz < 0.f && za >= bmax) {
            // A flat block (all heights equal): the hit is where the ray meets its plane.
            if (ts <= tb) {
              const float px = gx + ts * gdx, py = gy + ts * gdy;
              hit->t = ts;
              hit->x = ox + ts * dx;
              hit->y = oy + ts * dy;
              hit->z = oz + ts * dz;
              hit->i = std::clamp(floor_int(px), ci0, ci1);
              hit->j = std::clamp(floor_int(py), cj0, cj1);
              hit->fx = clamp01(px - static_cast<float>(hit->i));
              hit->fy = clamp01(py - static_cast<float>(hit->j));
              return true;
            }
          }
          int i = std::clamp(floor_int(gx + ts * gdx), ci0, ci1);
          int j = std::clamp(floor_int(gy + ts * gdy), cj0, cj1);
          Axis ax, ay;
          ax.init(gx, gdx, inv_gdx, ts, i);
          ay.init(gy, gdy, inv_gdy, ts, j);
          float sa = ts, fa = 0.f;
          bool have_fa = false;
          // The cell's index steps with i and j; the height at sa is the last cell's zsb
          // (the same expression of the same sb).
          const float* const cell_max = cell_max_.data();
          std::ptrdiff_t cell = static_cast<std::ptrdiff_t>(j) * ncx + i;
          const std::ptrdiff_t cmax_step_y = static_cast<std::ptrdiff_t>(ay.step) * ncx;
          float zsa = oz + sa * dz;
          for (;;) {
            const float sb = std::min(std::min(ax.t_next, ay.t_next), tb);
            const float cmax = cell_max[cell];
            const float zsb = oz + sb * dz;
            if (std::min(zsa, zsb) <= cmax) {
              const float* h0 = &h_[static_cast<std::size_t>(j) * nx_ + i];
              const float* h1 = h0 + nx_;
              const float h00 = h0[0], h10 = h0[1], h01 = h1[0], h11 = h1[1];
              const float fi = static_cast<float>(i), fj = static_cast<float>(j);
              auto f_at = [&](float s, float z, float* px, float* py) {
                const float u = clamp01(gx + s * gdx - fi), v = clamp01(gy + s * gdy - fj);
                *px = u;
                *py = v;
                const float a = h00 + (h10 - h00) * u, b = h01 + (h11 - h01) * u;
                return z - (a + (b - a) * v);
              };
              float ua, va, ub, vb;
              if (!have_fa) fa = f_at(sa, zsa, &ua, &va);
              const float fb = f_at(sb, zsb, &ub, &vb);
              if (fa <= 0.f || fb <= 0.f) {
                const float w = fa <= 0.f ? 0.f : fa / (fa - fb);
                const float t = sa + (sb - sa) * w;
                set_hit(hit, t, ox, oy, oz, dx, dy, dz, i, j, clamp01(gx + t * gdx - fi),
                        clamp01(gy + t * gdy - fj));
                return true;
              }
              fa = fb;
              have_fa = true;
            } else {
              have_fa = false;
            }
            if (sb >= tb) break;
            // Branch-free step: which axis crosses first is unpredictable.
            const bool step_x = ax.t_next <= ay.t_next;
            i += step_x ? ax.step : 0;
            j += step_x ? 0 : ay.step;
            cell += step_x ? static_cast<std::ptrdiff_t>(ax.step) : cmax_step_y;
            ax.t_next += step_x ? ax.t_delta : 0.f;
            ay.t_next += step_x ? 0.f : ay.t_delta;
            if (i < ci0 || i > ci1 || j < cj0 || j > cj1) break;
            sa = sb;
            zsa = zsb;
          }
        }
        if (tb >= st_b) break;
        // Branch-free step: which axis crosses first is unpredictable.
        const bool step_x = bax.t_next <= bay.t_next;
        bi += step_x ? bax.step : 0;
        bj += step_x ? 0 : bay.step;
        bax.t_next += step_x ? bax.t_delta : 0.f;
        bay.t_next += step_x ? 0.f : bay.t_delta;
        if (bi < bi0 || bi > bi1 || bj < bj0 || bj > bj1) break;
        ta = tb;
      }
    }
    if (st_b >= t1) break;
    if (sax.t_next <= say.t_next) {
      si += sax.step;
      sax.t_next += sax.t_delta;
      if (si < 0 || si >= snx_) break;
    } else {
      sj += say.step;
      say.t_next += say.t_delta;
      if (sj < 0 || sj >= sny_) break;
    }
    sa_t = st_b;
  }
  return false;
}

namespace {
// The vertex that labels a hit: on steep cells (a face of an obstacle) the highest corner,
// elsewhere the nearest one.
inline int label_vertex(const float* h, int v00, int nx, float fx, float fy, float cell,
                        bool* steep) {
  const int v[4] = {v00, v00 + 1, v00 + nx, v00 + nx + 1};
  const float h0 = h[v[0]], h1 = h[v[1]], h2 = h[v[2]], h3 = h[v[3]];
  const float hmax = std::max(std::max(h0, h1), std::max(h2, h3));
  const float hmin = std::min(std::min(h0, h1), std::min(h2, h3));
  *steep = hmax - hmin > cell;
  if (*steep) return v[h0 == hmax ? 0 : (h1 == hmax ? 1 : (h2 == hmax ? 2 : 3))];  // the first
  return v[(fx >= 0.5f ? 1 : 0) + (fy >= 0.5f ? 2 : 0)];
}
}  // namespace

inline void World::shade_grey_inline(Hit* hit) const {
  const int v00 = hit->j * nx_ + hit->i;
  hit->vertex = label_vertex(h_.data(), v00, nx_, hit->fx, hit->fy, cell_, &hit->steep);
  if (hit->steep) {
    hit->grey = colour_[4 * static_cast<std::size_t>(hit->vertex) + 3];
    return;
  }
  const float fx = hit->fx, fy = hit->fy;
  const std::uint8_t* g0 = &colour_[4 * static_cast<std::size_t>(v00) + 3];
  const std::uint8_t* g1 = g0 + 4 * static_cast<std::size_t>(nx_);
  const float a = g0[0] + (static_cast<float>(g0[4]) - g0[0]) * fx;
  const float b = g1[0] + (static_cast<float>(g1[4]) - g1[0]) * fx;
  hit->grey = a + (b - a) * fy;
}

inline void World::shade_rgb_inline(Hit* hit) const {
  const int v00 = hit->j * nx_ + hit->i;
  hit->vertex = label_vertex(h_.data(), v00, nx_, hit->fx, hit->fy, cell_, &hit->steep);
  if (hit->steep) {
    const std::uint8_t* p = &colour_[4 * static_cast<std::size_t>(hit->vertex)];
    hit->r = p[0];
    hit->g = p[1];
    hit->b = p[2];
    return;
  }
  const float fx = hit->fx, fy = hit->fy;
  const std::uint8_t* p0 = &colour_[4 * static_cast<std::size_t>(v00)];
  const std::uint8_t* p1 = p0 + 4 * static_cast<std::size_t>(nx_);
  alignas(16) float out[4];
#if defined(__SSE2__)
  // The three channels at once (lane 3, the grey, is computed and dropped); the same operations
  // as the loop below.
  auto load3 = [](const std::uint8_t* p) {
    std::uint32_t word = 0;
    std::memcpy(&word, p, 4);
    const __m128i z = _mm_setzero_si128();
    const __m128i v = _mm_cvtsi32_si128(static_cast<int>(word));
    return _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(v, z), z));
  };
  const __m128 vfx = _mm_set1_ps(fx), vfy = _mm_set1_ps(fy);
  const __m128 a00 = load3(p0), a10 = load3(p0 + 4), a01 = load3(p1), a11 = load3(p1 + 4);
  const __m128 a = _mm_add_ps(a00, _mm_mul_ps(_mm_sub_ps(a10, a00), vfx));
  const __m128 b = _mm_add_ps(a01, _mm_mul_ps(_mm_sub_ps(a11, a01), vfx));
  _mm_store_ps(out, _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), vfy)));
#else
  for (int c = 0; c < 3; ++c) {
    const float a = p0[c] + (static_cast<float>(p0[4 + c]) - p0[c]) * fx;
    const float b = p1[c] + (static_cast<float>(p1[4 + c]) - p1[c]) * fx;
    out[c] = a + (b - a) * fy;
  }
#endif
  hit->r = out[0];
  hit->g = out[1];
  hit->b = out[2];
}

void World::shade_grey(Hit* hit) const {
  shade_grey_inline(hit);
}

void World::shade_rgb(Hit* hit) const {
  shade_rgb_inline(hit);
}

void World::shade_packet(Hit* hits, const std::uint8_t* is_hit, int n, bool rgb) const {
  if (rgb) {
    for (int k = 0; k < n; ++k)
      if (is_hit[k]) shade_rgb_inline(&hits[k]);
  } else {
    for (int k = 0; k < n; ++k)
      if (is_hit[k]) shade_grey_inline(&hits[k]);
  }
}

}  // namespace alight::drivers::sim
