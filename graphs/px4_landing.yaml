# The closed-loop landing mission of graphs/mission.yaml with the vehicle behind a MAVLink
# link, as on the drone. The perception pipeline and the mission are mission.yaml's, node for
# node; what differs are the sources and the sinks:
#   odometry  (mavlink_odometry) puts the autopilot's pose on each camera frame and gives the
#             mission the vehicle's state (landed state, survey done, link lost);
#   landing   (mavlink_landing) sends the mission's site as LANDING_TARGET and, in offboard
#             mode, its legs as SET_POSITION_TARGET_LOCAL_NED, then MAV_CMD_NAV_LAND;
#   driver + autopilot stand for the drone here: the simulated quadrotor and its camera
#             (sim_flight), flown by a simulated PX4 on its own link (sim_autopilot: its
#             survey mission, then OFFBOARD / PRECLAND / LAND as PX4 does).
# On the drone, replace `driver` with the camera (v4l2_source or libcamera_source), drop
# `autopilot`, and point the two link urls at the flight controller: docs/autopilot.md.
#   alight mission graphs/scenarios/hall_high_density_low.yaml --graph graphs/px4_landing.yaml
# The link is PX4 SITL's onboard one (udp 14540 on localhost); live only (clock: realtime).
name: px4_landing
clock: realtime
nodes:
  # The drone, simulated: camera and vehicle (on the drone: the camera driver) ...
  - {name: driver, stage: sim_flight, rate_hz: 10, thread: driver, core: 0,
     params: {scenario: graphs/scenarios/hall_high_density_low.yaml, camera_rate_hz: 10}}
  # ... and its autopilot, at PX4 SITL's end of the link (on the drone: PX4 itself).
  - {name: autopilot, stage: sim_autopilot, thread: autopilot,
     params: {url: 'udpout://127.0.0.1:14540'}}
  # The companion's end of the link. The simulator stamps frames and odometry with its own
  # clock, so no TIMESYNC mapping here (on the drone: timesync: true, the default).
  - {name: odometry, stage: mavlink_odometry, thread: driver,
     params: {url: 'udpin://127.0.0.1:14540', timesync: false, link_timeout_s: 1.5}}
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
  - {name: assess, stage: assess,
     params: {drone_diameter_m: 0.27, alpha: 0.65, beta: 0.35, min_clearance_m: 0.6},
     deadline_ms: 10, thread: map}
  - {name: mission, stage: mission, deadline_ms: 10, thread: map}
  - {name: map_report, stage: map_report, params: {out_dir: out/px4_landing, overflown_radius_m: 1.0},
     thread: map}
  # The mission's site and legs to the autopilot (precland: LANDING_TARGET only, PX4 lands).
  - {name: landing, stage: mavlink_landing, thread: map,
     params: {url: 'udpin://127.0.0.1:14540', mode: offboard, autopilot: px4, rate_hz: 20,
              link_timeout_s: 1.5}}
edges:
  # The drone: frames to the companion, its state to the autopilot, the autopilot's
  # commands to the vehicle (frame N flies the newest command of a frame <= N - 1).
  - {from: driver.frame, to: odometry.frame, capacity: 2, overflow: drop_oldest}
  - {from: driver.status, to: autopilot.status, capacity: 4, overflow: drop_oldest}
  - {from: autopilot.command, to: driver.command, capacity: 4, overflow: drop_oldest, delay: 1}
  # mission.yaml's pipeline, fed from the posed frames.
  - {from: odometry.frame, to: segment.frame, capacity: 2, overflow: drop_oldest}
  - {from: odometry.frame, to: disparity.frame, capacity: 2, overflow: drop_oldest}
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
  - {from: odometry.status, to: mission.status, capacity: 16, overflow: drop_oldest}
  - {from: assess.site, to: mission.site, capacity: 4, overflow: drop_oldest}
  - {from: assess.site, to: map_report.site, capacity: 4, overflow: drop_oldest}
  - {from: mission.command, to: landing.command, capacity: 4, overflow: drop_oldest}
