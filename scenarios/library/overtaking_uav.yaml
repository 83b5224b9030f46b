# The ego (8 m/s) catches up with a slower UAV (4 m/s) flying the same heading ahead of it.
schema_version: 1
name: overtaking_uav
description: Ego overtakes a slower UAV on the same heading (8 vs 4 m/s), passing 6 m beside and 2 m below it at t = 9 s.
duration_s: 10.0
seed: 3
ego:
  path:
    - {t_s: 0.0, velocity_mps: [8.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_slow_ahead
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: overtaking, speed_mps: 4.0, t_cpa_s: 9.0, miss_distance_m: 6.0, vertical_offset_m: 2.0,
                  angle_deg: 0.0}
