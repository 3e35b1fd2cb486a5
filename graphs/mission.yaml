# A whole landing mission, closed loop: the simulated quadrotor takes off, flies the
# scenario's survey path, and the mission stage picks the site, flies the min-snap approach,
# descends while re-assessing at 2 m and 0.7 m, and touches down (or aborts and re-plans,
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
  # A site keeps 0.6 m from anything unsafe or unseen: a person beside the patch stays 0.5 m
  # from the drone (half a cell and the touchdown error to spare).
  - {name: assess, stage: assess,
     params: {drone_diameter_m: 0.27, alpha: 0.65, beta: 0.35, min_clearance_m: 0.6},
     deadline_ms: 10, thread: map}
  - {name: mission, stage: mission, deadline_ms: 10, thread: map}
  - {name: map_report, stage: map_report, params: {out_dir: out/mission, overflown_radius_m: 1.0},
     thread: map}
edges:
  - {from: driver.frame, to: segment.frame, capacity: 2, overflow: drop_oldest}
  - {from: driver.frame, to: disparity.frame, capacity: 2, overflow: drop_oldest}
  - {from: segment.labels, to: cloud.labels, capacity: 4, overflow: drop_oldest}
  - {from: disparity.disparity, to: cloud.disparity, capacity: 4, overflow: drop_oldest}
  - {from: cloud.safe, to: voxel.in, capacity: 2, overflow: block}
  - {from: cloud.unsafe, to: planes.unsafe, capacity: 8, overflow: block}
  - {from: cloud.raw, to: veto.raw, capacity: 2, overflow: block}
  - {from: veto.heights, to: grid.heights, capacity: 8, overflow: block}
  - {from: voxel.out, to: outliers.in, capacity: 2, overflow: block}
  - {from: outliers.out, to: mls.in, capacity: 2, overflow: block}
  - {from: mls.out, to: planes.safe, capacity: 2, overflow: block}
  - {from: planes.evidence, to: grid.evidence, capacity: 2, overflow: block}
  - {from: grid.update, to: assess.update, capacity: 4, overflow: block}
  - {from: grid.update, to: mission.update, capacity: 4, overflow: block}
  - {from: grid.update, to: map_report.update, capacity: 4, overflow: block}
  - {from: driver.status, to: mission.status, capacity: 16, overflow: drop_oldest}
  - {from: assess.site, to: mission.site, capacity: 4, overflow: drop_oldest}
  - {from: assess.site, to: map_report.site, capacity: 4, overflow: drop_oldest}
  # The loop: frame N flies the newest command of a frame <= N - 1.
  - {from: mission.command, to: driver.command, capacity: 4, overflow: drop_oldest, delay: 1}
