# A whole landing mission, closed loop: the simulated quadrotor takes off, flies the
# scenario's survey path, and the mission stage picks the site, flies the min-snap approach,
# descends while re-assessing at 1.5 m and 0.7 m, and touches down (or aborts and re-plans,
# or gives up and holds). The mission's commands reach the vehicle over a delayed edge.
#   alight mission graphs/scenarios/hall_high_density_low.yaml     (or: alight run this file)
# Threads as in graphs/landing.yaml; the mission reads the grid's map in place, so it shares
# the map thread.
name: mission
clock: realtime
nodes:
  # 10 Hz: a descent at 0.4 m/s moves 4 cm per map update.
  - {name: driver, stage: sim_flight, rate_hz: 10, thread: driver, core: 0,
     params: {scenario: graphs/scenarios/hall_high_density_low.yaml, camera_rate_hz: 10}}
  - {name: segment, stage: segment, params: {mode: model, safe_logit_bias: 1.0},
     deadline_ms: 150, on_miss: continue, core: 1}
  - {name: disparity, stage: disparity,
     params: {num_disparities: 64, block_size: 7, p1: 8, p2: 32},
     deadline_ms: 150, core: 0}
  - {name: cloud, stage: cloud, params: {pixel_stride: 2}, deadline_ms: 10, thread: geometry}
  - {name: veto, stage: veto, params: {cell_size_m: 0.1}, deadline_ms: 10, thread: geometry}
  - {name: voxel, stage: voxel, params: {leaf_size_m: 0.1}, deadline_ms: 10, thread: geometry}
  - {name: outliers, stage: outliers, params: {mean_k: 10, stddev_mul: 1.0}, deadline_ms: 10,
     thread: geometry}
  - {name: mls, stage: mls, params: {search_radius_m: 0.25, polynomial_order: 2},
     deadline_ms: 20, on_miss: degrade, thread: geometry}
  - {name: planes, stage: planes,
     params: {max_slope_deg: 15, distance_threshold_m: 0.05, off_plane_unsafe: false},
     deadline_ms: 20, thread: geometry}
  - {name: grid, stage: grid, params: {cell_size_m: 0.1}, deadline_ms: 10, thread: map}
  - {name: assess, stage: assess, params: {drone_diameter_m: 0.27, alpha: 0.65, beta: 0.35},
     deadline_ms: 10, thread: map}
  - {name: mission, stage: mission, deadline_ms: 10, thread: map}
  - {name: map_report, stage: map_report, params: {out_dir: out/mission, overflown_radius_m: 1.0},
     thread: map}
edges:
  - {from: driver.frame, to: segment.frame, capacity: 2, overflow: drop_oldest}
  - {from: driver.frame, to: disparity.frame, capacity: 2, overflow: drop_oldest}
  - {from: segment.labels, to: cloud.labels, capacity: 4, overflow: drop_oldest}
  - {from: disparity.disparity, to: cloud.disparity, capacity: 4, overflow: drop_oldest}
  - {from: cloud. 4, overflow: block}
  - {from: driver.status, to: mission.status, capacity: 16, overflow: drop_oldest}
  - {from: assess.site, to: mission.site, capacity: 4, overflow: drop_oldest}
  - {from: assess.site, to: map_report.site, capacity: 4, overfloo: drop_oldest}
  # The loop: frame N flies the newest command of a frame <= N - 1.
  - {from: mission.command, to: driver.command, capacity: 4, overflow: drop_oldest, delay: 1}
