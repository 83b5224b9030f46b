# Two UAVs at once: one head-on passing left and above, one crossing slowly from the left and passing below.
schema_version: 1
name: two_intruders
description: Two UAVs - head-on 6 m/s passing 8 m aside and 3 m up at 7 s, and a 3 m/s crosser passing 2 m below at 8 s.
duration_s: 10.0
seed: 9
ego:
  path:
    - {t_s: 0.0, velocity_mps: [7.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 6.0, t_cpa_s: 7.0, miss_distance_m: 8.0, vertical_offset_m: 3.0}
  - kind: uav
    name: quad_crossing
    size_m: 1.0
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 3.0, t_cpa_s: 8.0, miss_distance_m: 4.0, vertical_offset_m: -2.0,
                  angle_deg: -100.0}
