#include "alight/kernels/distance_transform.hpp"

namespace alight::kernels {

void EdtWorkspace::reserve(int max_line) {
  if (max_line < 1) max_line = 1;
  if (capacity() >= max_line) return;
  f.assign(max_line, 0.0f);
  d.assign(max_line, 0.0f);
  z.assign(max_line + 1, 0.0f);
  v.assign(max_line, 0);
}

void edt_1d(const float* f, int n, float* d, int* v, float* z) {
  // Skip leading infinite samples: a parabola rooted at +inf never forms the envelope, and
  // the intersection formula would lose all precision on it.
  int first = 0;
  while (first < n && f[first] >= kEdtInfinity) ++first;
  if (first == n) {
    for (int q = 0; q < n; ++q) d[q] = kEdtInfinity;
    return;
  }
  int k = 0;
  v[0] = first;
  z[0] = -kEdtInfinity;
  z[1] = kEdtInfinity;
  for (int q = first + 1; q < n; ++q) {
    if (f[q] >= kEdtInfinity) continue;
    const float fq = f[q] + static_cast<float>(q) * q;
    float s;
    for (;;) {
      const int p = v[k];
      s = (fq - (f[p] + static_cast<float>(p) * p)) / (2.0f * (q - p));
      if (s <= z[k] && k > 0) {
        --k;
        continue;
      }
      break;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kEdtInfinity;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const float dq = static_cast<float>(q - v[k]);
    d[q] = dq * dq + f[v[k]];
  }
}

bool edt_2d_squared(const std::uint8_t* mask, int w, int h, float* out_sq, EdtWorkspace* ws) {
  if (w <= 0 || h <= 0) return true;
  if (ws->capacity() < (w > h ? w : h)) return false;
  float* f = ws->f.data();
  float* d = ws->d.data();
  // Rows.
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* mr = mask + static_cast<std::int64_t>(y) * w;
    for (int x = 0; x < w; ++x) f[x] = mr[x] ? 0.0f : kEdtInfinity;
    edt_1d(f, w, out_sq + static_cast<std::int64_t>(y) * w, ws->v.data(), ws->z.data());
  }
  // Columns.
  for (int x = 0; x < w; ++x) {
    for (int y = 0; y < h; ++y) f[y] = out_sq[static_cast<std::int64_t>(y) * w + x];
    edt_1d(f, h, d, ws->v.data(), ws->z.data());
    for (int y = 0; y < h; ++y) out_sq[static_cast<std::int64_t>(y) * w + x] = d[y];
  }
  return true;
}

}  // namespace alight::kernels
