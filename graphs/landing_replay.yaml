# The landing pipeline of graphs/landing.yaml, fed from a recorded dataset (EuRoC/ASL layout,
# see include/alight/drivers/dataset.hpp) instead of the simulator.
#   alight sim graphs/scenarios/hall_high_density_low.yaml --out /tmp/hall --frames 60
#   alight run graphs/landing_replay.yaml --set driver.dataset=/tmp/hall --deterministic
# Threads: the driver, the network and the stereo matcher each have a core-pinned thread;
# the point-cloud chain shares one; the map stages share one (assess and map_report read the
# grid's map in place, so they must).
name: landing_replay
clock: replay
nodes:
  - {name: driver, stage: replay_source, rate_hz: 8, thread: driver, core: 0,
     params: {dataset: out/dataset}}
  - {name: segment, stage: segment, params: {mode: model, safe_logit_bias: 1.0},
     deadline_ms: 150, on_miss: continue, core: 1}
  # SGBM with 1/49 of OpenCV's suggested smoothness (P1 = 8·bs², P2 = 32·bs²): at 4-7 m its
  # smoothing moves ground points off their plane and obstacle points onto the grass around
  # them. The setting was picked among three on two random worlds, not on the scored scenarios
  # (docs/benchmarks.md, "Stereo smoothing").
  - {name: disparity, stage: disparity,
     params: {num_disparities: 64, block_size: 7, p1: 8, p2: 32},
     deadline_ms: 150, core: 0}
  # The usable range follows from each point's depth sigma (z^2 sigma_d / (f B)) rather than
  # from a fixed distance: about 5.5 m for a 5 cm baseline, 8.6 m for 12 cm (docs/landing-map.md).
  - {name: cloud, stage: cloud, params: {pixel_stride: 2}, deadline_ms: 10, thread: geometry}
  # The terrain veto: raw heights, before any smoothing, for the grid's slope/step test.
  - {name: veto, stage: veto, params: {cell_size_m: 0.1}, deadline_ms: 10, thread: geometry}
  - {name: voxel, stage: voxel, params: {leaf_size_m: 0.1}, deadline_ms: 10, thread: geometry}
  - {name: outliers, stage: outliers, params: {mean_k: 10, stddev_mul: 1.0}, deadline_ms: 10,
     thread: geometry}
  - {name: mls, stage: mls, params: {search_radius_m: 0.25, polynomial_order: 2},
     deadline_ms: 20, on_miss: degrade, thread: geometry}
  # A point on no plane is left to the grid's terrain test (off_plane_unsafe: false).
  - {name: planes, stage: planes,
     params: {max_slope_deg: 15, distance_threshold_m: 0.05, off_plane_unsafe: false},
     deadline_ms: 20, thread: geometry}
  - {name: grid, stage: grid, params: {cell_size_m: 0.1}, deadline_ms: 10, thread: map}
  - {name: assess, stage: assess, params: {drone_diameter_m: 0.27, alpha: 0.65, beta: 0.35},
     deadline_ms: 10, thread: map}
  - {name: map_report, stage: map_report, params: {out_dir: out/landing_replay, overflown_radius_m: 1.0},
     thread: map}
  - {name: plan, stage: plan, thread: map}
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
  - {from: grid.update, to: map_report.update, capacity: 4, overflow: block}
  - {from: assess.site, to: map_report.site, capacity: 4, overflow: drop_oldest}
  - {from: assess.site, to: plan.site, capacity: 4, overflow: drop_oldest}
