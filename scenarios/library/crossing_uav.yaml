# A UAV crosses the ego's path from the left at 90 degrees (course -90 deg relative to the ego's, i.e. flying
# towards the ego's right), passing 5 m ahead of it; slow enough (4 against 8 m/s) that its bearing (about
# 25 degrees left) stays inside the 70-degree field of view until close in.
schema_version: 1
name: crossing_uav
description: Small UAV crossing from the left at 90 deg, 4 m/s against the ego's 8 m/s, passing 5 m ahead at t = 8 s.
duration_s: 10.0
seed: 2
ego:
  path:
    - {t_s: 0.0, velocity_mps: [8.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_crossing
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 4.0, t_cpa_s: 8.0, miss_distance_m: 5.0, vertical_offset_m: 1.5,
                  angle_deg: -90.0}
