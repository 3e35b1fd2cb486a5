// Saving and loading a GridMap in ROS map_server's PGM + YAML convention, plus a lossless
// sidecar.
//
// Files (for save_map(grid, "DIR/NAME.yaml")):
//   NAME.yaml     image: NAME.pgm, resolution, origin: [x, y, 0.0], negate: 0,
//                 occupied_thresh: 0.5, free_thresh: 0.05, mode: scale, logodds: NAME.logodds
//                 (map_server ignores the extra key).
//   NAME.pgm      binary P5, 8 bit, covering every allocated tile; first row = highest y.
//                 map_server reads occupancy = (255 − v) / 255 (negate 0), and stores
//                 occupancy, so we write p(unsafe) = 1 − p(safe):
//                     known cell:   v = round(255 · p(safe)), 205 moved to 204 or 206
//                     unknown cell: v = 205 (map_server's "unknown" grey)
//                 With these thresholds map_server's "free" (occupancy < 0.05) is exactly
//                 v ≥ 243, i.e. p(safe) ≳ 0.95 (landable); "occupied" is p(safe) < 0.5.
//   NAME.logodds  little-endian binary: "ALGTLOD1", u32 version 1, i32 width, i32 height,
//                 i32 min cell x, i32 min cell y, f64 cell size [m], f32 log-odds scale, then
//                 width·height int16 log-odds (row 0 = lowest y; −32768 = unknown), then as
//                 many int16 heights [cm] (−32768 = none). Loading it is exact.
// Terrain: with the grid's terrain test on, the files hold the effective verdict (a hazard cell
// at p_clamp_min, a semantically safe cell of undecided terrain just below the safe
// threshold), and a loaded grid judges by its log-odds alone (terrain off).
// Loading: the YAML keys image, resolution, origin, negate, occupied_thresh and free_thresh
// are required (mode defaults to trinary). With a `logodds` sidecar the map is restored
// exactly; without one the PGM is interpreted as map_server would: trinary → free cells at
// p_clamp_max, occupied at p_clamp_min, the rest unknown; scale → p(safe) = 1 − occupancy
// (clamped to the grid's clamp range), 205 = unknown. Errors name the file and line or key.
// load_map() replaces the grid's content (it reconfigures the grid with its own config);
// an Assessor bound to the grid rebuilds itself on its next call (see assess.hpp). Not for the hot
// path: these allocate.
#pragma once

#include <string>

#include "alight/kernels/grid_map.hpp"
#include "alight/status.hpp"

namespace alight::kernels {

inline constexpr int kPgmUnknown = 205;

// PGM grey value for a cell's quantised log-odds (kUnknownLogOdds → 205).
int pgm_value_of(std::int16_t q);

Status save_map(const GridMap& grid, const std::string& yaml_path);
Status load_map(const std::string& yaml_path, GridMap* grid);

}  // namespace alight::kernels
