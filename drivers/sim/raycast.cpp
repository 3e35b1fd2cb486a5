// The height-map ray caster: a coarse DDA over 16 x 16-cell blocks that skips blocks the ray
// passes above, then a fine DDA over cells with a sign test of (ray z - bilinear height) at
// each cell boundary. The crossing is found by linear interpolation, which is exact on
// planes. Float arithmetic only (+ - * /), so results are bit-identical across x86-64.
// The march starts where the ray comes down to z_top, a bound on the heights under the ray's
// pixel tile (tile_top): for most rays that is just above the surface they hit, so a plain
// cell march (cast_short) finds the hit in a few cells; rays that need more than kShortCells
// cells go through the hierarchy. Both find the first crossing after the start: the hierarchy
// only skips cells whose maximum lies below the ray.
#include <algorithm>

#include "world.hpp"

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
  if ((qi1 - qi0 + 1) * (qj1 - qj0 + 1) <= 64) {
    for (int j = qj0; j <= qj1; ++j) {
      const float* row = &quad_max_[static_cast<std::size_t>(j) * qnx_];
      for (int i = qi0; i <= qi1; ++i) m = std::max(m, row[i]);
    }
    return m;
  }
  for (int j = j0 / kBlock; j <= j1 / kBlock; ++j) {
    const float* row = &block_max_[static_cast<std::size_t>(j) * bnx_];
    for (int i = i0 / kBlock; i <= i1 / kBlock; ++i) m = std::max(m, row[i]);
  }
  return m;
}

float World::tile_top(const float o[3], const float corner_dirs[4][3]) const {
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
  while (z_b > zlo) {
    const float z_a = std::max(zlo, z_b - slice_m);
    float bx0 = kInf, by0 = kInf, bx1 = -kInf, by1 = -kInf;
    for (int k = 0; k < 4; ++k) {
      const float* d = corner_dirs[k];
      for (const float z : {z_a, z_b}) {
        const float t = std::max(0.f, (z - o[2]) * inv_dz[k]);
        const float gx = (o[0] + t * d[0] - x0f_) * inv_cell_;
        const float gy = (o[1] + t * d[1] - y0f_) * inv_cell_;
        bx0 = std::min(bx0, gx);
        bx1 = std::max(bx1, gx);
        by0 = std::min(by0, gy);
        by1 = std::max(by1, gy);
      }
    }
    // One cell of margin covers the rounding of the corner rays against the pixels' own.
    const float h = max_height_in_box(bx0 - 1.f, by0 - 1.f, bx1 + 1.f, by1 + 1.f);
    if (h >= z_a) return std::min(h, z_b);  // the first slice where a ray may meet the map
    z_b = z_a;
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
      !slab(gy, gdy, inv_gdy, static_cast<float>(ncy)))
    return 0;
  int i = std::clamp(floor_int(gx + t0 * gdx), 0, ncx - 1);
  int j = std::clamp(floor_int(gy + t0 * gdy), 0, ncy - 1);
  Axis ax, ay;
  ax.init(gx, gdx, inv_gdx, t0, i);
  ay.init(gy, gdy, inv_gdy, t0, j);
  float sa = t0, fa = 0.f;
  bool have_fa = false;
  for (int step = 0; step < kShortCells; ++step) {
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
          for (;;) {
            const float sb = std::min(std::min(ax.t_next, ay.t_next), tb);
            const float cmax = cell_max_[static_cast<std::size_t>(j) * ncx + i];
            const float zsa = oz + sa * dz, zsb = oz + sb * dz;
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
            ax.t_next += step_x ? ax.t_delta : 0.f;
            ay.t_next += step_x ? 0.f : ay.t_delta;
            if (i < ci0 || i > ci1 || j < cj0 || j > cj1) break;
            sa = sb;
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
  float hmax = h[v[0]], hmin = h[v[0]];
  int kmax = 0;
  for (int k = 1; k < 4; ++k) {
    if (h[v[k]] > hmax) {
      hmax = h[v[k]];
      kmax = k;
    }
    hmin = std::min(hmin, h[v[k]]);
  }
  *steep = hmax - hmin > cell;
  if (*steep) return v[kmax];
  return v[(fx >= 0.5f ? 1 : 0) + (fy >= 0.5f ? 2 : 0)];
}
}  // namespace

void World::shade_grey(Hit* hit) const {
  const int v00 = hit->j * nx_ + hit->i;
  hit->vertex = label_vertex(h_.data(), v00, nx_, hit->fx, hit->fy, cell_, &hit->steep);
  if (hit->steep) {
    hit->grey = grey_[hit->vertex];
    return;
  }
  const float fx = hit->fx, fy = hit->fy;
  const std::uint8_t* g0 = &grey_[v00];
  const std::uint8_t* g1 = g0 + nx_;
  const float a = g0[0] + (static_cast<float>(g0[1]) - g0[0]) * fx;
  const float b = g1[0] + (static_cast<float>(g1[1]) - g1[0]) * fx;
  hit->grey = a + (b - a) * fy;
}

void World::shade_rgb(Hit* hit) const {
  const int v00 = hit->j * nx_ + hit->i;
  hit->vertex = label_vertex(h_.data(), v00, nx_, hit->fx, hit->fy, cell_, &hit->steep);
  if (hit->steep) {
    const std::uint8_t* p = &rgb_[3 * static_cast<std::size_t>(hit->vertex)];
    hit->r = p[0];
    hit->g = p[1];
    hit->b = p[2];
    return;
  }
  const float fx = hit->fx, fy = hit->fy;
  const std::uint8_t* p0 = &rgb_[3 * static_cast<std::size_t>(v00)];
  const std::uint8_t* p1 = p0 + 3 * static_cast<std::size_t>(nx_);
  float out[3];
  for (int c = 0; c < 3; ++c) {
    const float a = p0[c] + (static_cast<float>(p0[3 + c]) - p0[c]) * fx;
    const float b = p1[c] + (static_cast<float>(p1[3 + c]) - p1[c]) * fx;
    out[c] = a + (b - a) * fy;
  }
  hit->r = out[0];
  hit->g = out[1];
  hit->b = out[2];
}

}  // namespace alight::drivers::sim
