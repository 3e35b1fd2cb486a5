# An outdoor field: grass with a pond, a gravel road, a slope, rough ground, trees, bushes,
# people and parked cars; camera tilted 45 degrees.
name: outdoor_field
seed: 5
world: {size_m: [40, 30], cell_m: 0.02, indoor: false, walls: false, floor_palette: grass}
lighting: {azimuth_deg: 135, elevation_deg: 45, ambient: 0.35, brightness: 1.1, tint: [1.05, 1.0, 0.92]}
regions:
  - {class: water, center: [30, 20], size: [7, 5], yaw_deg: 25}
  - {class: safe_landing_site, center: [20, 6], size: [38, 3], palette: asphalt}
ramps:
  - {center: [10, 22], size: [5, 4], yaw_deg: 90, angle_deg: 20, plateau_m: 2}
rough:
  - {center: [25, 12], radius_m: 3, amplitude_m: 0.12, scale_m: 0.2}
obstacles:
  - {type: vehicle, center: [8, 6], yaw_deg: 0}
  - {type: vehicle, center: [14, 6], yaw_deg: 3}
# Trees stay 1 m below the 4 m survey (they were drawn up to 6 m tall, and the flight passed
# through two crowns; test ScenarioYaml.ShippedFlightsClearTheWorld).
generate:
  - {density_per_m2: 0.01, height_range_m: [2.5, 3.0], types: [tree], min_gap_m: 1.0}
  - {density_per_m2: 0.02, height_range_m: [0.3, 1.0], types: [bush], min_gap_m: 0.5}
  - {count: 6, height_range_m: [1.6, 1.9], types: [person], min_gap_m: 1.0}
# A 12 cm stereo baseline (ZED 2 class): at 4 m altitude and 45 degrees a 5 cm one gives
# ~0.3 m depth noise, far above the 0.05 m roughness limit.
rig: {mount: tilted45, stereo: {fx: 430, fy: 430, cx: 319.5, cy: 239.5, baseline_m: 0.12}}
# Nose first (yaw: follow): the 45-degree camera sees 1.2-5.7 m ahead of the drone, so with a
# fixed yaw the return legs look back over ground already passed and each leg's western end is
# never seen at all (9 % of the overflown cells stayed unknown).
path: {type: lawnmower, center: [20, 15], size: [34, 24], spacing_m: 4.0, altitude_m: 4.0,
       speed_mps: 2.0, yaw: follow}
