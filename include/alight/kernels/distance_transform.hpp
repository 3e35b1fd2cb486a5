// Exact squared Euclidean distance transform (Felzenszwalb & Huttenlocher, "Distance
// Transforms of Sampled Functions", 2012): the 1D lower envelope of parabolas, applied along
// rows and then along columns.
//
// Datasheet
//   Input   a w × h row-major mask; cells with mask != 0 are sources (distance 0).
//   Output  w × h squared distances in cells, from each cell centre to the nearest source
//           centre. Without any source in a line the value stays kEdtInfinity (≥ 1e20).
//   Memory  EdtWorkspace holds max(w, h) floats and ints × 3, sized once by reserve().
//   Cost    O(w·h); no allocation once reserved; thread-compatible (one workspace per thread).
#pragma once

#include <cstdint>
#include <vector>

namespace alight::kernels {

inline constexpr float kEdtInfinity = 1e20f;

struct EdtWorkspace {
  std::vector<float> f, d, z;
  std::vector<int> v;
  void reserve(int max_line);  // allocates; call before the hot path
  int capacity() const { return static_cast<int>(v.size()); }
};

// 1D transform of f[0..n): d[q] = min_p (q − p)² + f[p]. Needs v[n], z[n + 1].
void edt_1d(const float* f, int n, float* d, int* v, float* z);

// 2D transform of `mask` into `out_sq` (both w × h, row-major, row stride w). Returns false
// (doing nothing) when the workspace is smaller than max(w, h).
bool edt_2d_squared(const std::uint8_t* mask, int w, int h, float* out_sq, EdtWorkspace* ws);

}  // namespace alight::kernels
