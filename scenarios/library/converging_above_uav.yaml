# A UAV converges from ahead-right (heading 135 degrees from the ego's) and passes 5 m above the ego.
schema_version: 1
name: converging_above_uav
description: UAV converging from ahead-right at 135 deg relative heading, 6 m/s, passing 5 m above at t = 7 s.
duration_s: 9.0
seed: 4
ego:
  path:
    - {t_s: 0.0, velocity_mps: [8.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_converging
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: converging, speed_mps: 6.0, t_cpa_s: 7.0, miss_distance_m: 2.0, vertical_offset_m: 5.0,
                  angle_deg: 135.0}
