# Paper experiment (2): long waypoints across the hall, mixed low and medium obstacles.
name: hall_long_waypoints
seed: 2
world: {size_m: [26, 10], indoor: true, ceiling_m: 4.0, walls: true, floor_palette: concrete}
lighting: {azimuth_deg: 120, elevation_deg: 65, ambient: 0.45, brightness: 0.95}
generate:
  - {density_per_m2: 0.08, heights: low, types: [box]}
  - {density_per_m2: 0.03, heights: medium, types: [box, sphere]}
rig: {mount: down}
path:
  type: waypoints
  speed_mps: 1.5
  yaw: fixed
  points: [[2, 2, 2.2], [24, 2, 2.2], [24, 5, 2.2], [2, 5, 2.2], [2, 8, 2.2], [24, 8, 2.2]]
