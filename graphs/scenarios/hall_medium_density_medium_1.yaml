# Paper experiment (3): medium density, medium-height obstacles, layout 1, "8" pattern.
name: hall_medium_density_medium_1
seed: 3
world: {size_m: [26, 10], indoor: true, ceiling_m: 4.0, walls: true, floor_palette: concrete}
lighting: {azimuth_deg: 200, elevation_deg: 60, ambient: 0.45, brightness: 1.05}
generate:
  - {density_per_m2: 0.08, heights: medium, types: [box, box, sphere], min_gap_m: 0.6}
  - {count: 2, height_range_m: [1.6, 1.85], types: [person], min_gap_m: 1.0}
rig: {mount: down}
path: {type: figure8, center: [13, 5], size: [20, 7], altitude_m: 2.5, speed_mps: 1.0, yaw: follow}
