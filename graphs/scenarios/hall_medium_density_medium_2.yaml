# Paper experiment (4): medium density, medium-height obstacles, layout 2 (hand-placed
# furniture-like blocks plus generated clutter), lawnmower sweep.
name: hall_medium_density_medium_2
seed: 4
world: {size_m: [26, 10], indoor: true, ceiling_m: 4.0, walls: true, floor_palette: concrete}
lighting: {azimuth_deg: 300, elevation_deg: 55, ambient: 0.4, brightness: 1.0}
regions:
  - {class: water, center: [20, 7.5], size: [2.0, 1.5], yaw_deg: 15}
ramps:
  - {center: [8, 8], size: [2.5, 1.5], yaw_deg: 0, angle_deg: 12, plateau_m: 1.0}
obstacles:
  - {type: box, center: [5, 3], size: [1.2, 0.6, 0.75], yaw_deg: 10}
  - {type: box, center: [12, 6], size: [2.0, 0.8, 0.9], yaw_deg: -20}
  - {type: box, center: [17, 3], size: [0.8, 0.8, 0.5]}
  - {type: wall, from: [14, 8.5], to: [14, 9.8], thickness_m: 0.15, height_m: 2.0}
generate:
  - {density_per_m2: 0.06, heights: medium, types: [box, sphere], min_gap_m: 0.6}
rig: {mount: down}
path: {type: lawnmower, center: [13, 5], size: [22, 7], spacing_m: 2.0, altitude_m: 2.5,
       speed_mps: 1.2, yaw: fixed}
