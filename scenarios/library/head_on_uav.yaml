# A small quadrotor flies straight at the ego, offset 6 m to the side and 2 m up at closest approach.
schema_version: 1
name: head_on_uav
description: Head-on small UAV, 7 m/s each way, passing 6 m to the side and 2 m above at t = 7 s.
duration_s: 9.0
seed: 1
ego:
  start_position_m: [0.0, 0.0, 30.0]
  path:
    - {t_s: 0.0, velocity_mps: [7.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 7.0, t_cpa_s: 7.0, miss_distance_m: 6.0, vertical_offset_m: 2.0}
