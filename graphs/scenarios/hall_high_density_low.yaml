# Paper experiment (1): high density of low obstacles in the 26 x 10 x 4 m hall, "8" pattern.
name: hall_high_density_low
seed: 1
world: {size_m: [26, 10], indoor: true, ceiling_m: 4.0, walls: true, floor_palette: concrete}
lighting: {azimuth_deg: 40, elevation_deg: 70, ambient: 0.5, brightness: 1.0}
regions:
  - {class: safe_landing_site, center: [6, 5], size: [4, 3], palette: tiles}
generate:
  - {density_per_m2: 0.2, heights: low, types: [box], min_gap_m: 0.3}
  - {count: 3, height_range_m: [1.6, 1.85], types: [person], min_gap_m: 1.0}
rig: {mount: down}
path: {type: figure8, center: [13, 5], size: [20, 7], altitude_m: 2.0, speed_mps: 1.0,
       camera_rate_hz: 20, pose_rate_hz: 100, yaw: follow}
