# The ego yaws back and forth at 25 deg/s (about 6.6 px of background motion per frame at 640x480, 70 deg
# HFOV, 30 Hz) while a UAV crosses ahead: the case where ego-motion compensation matters most.
schema_version: 1
name: yaw_sweep_crossing
description: Ego sweeps its yaw +-20 deg at 25 deg/s while flying 8 m/s; a UAV crosses from the left at 110 deg.
duration_s: 10.0
seed: 7
ego:
  path:
    - {t_s: 0.0, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: 0.0}
    - {t_s: 1.0, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: -25.0}
    - {t_s: 1.8, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: 25.0}
    - {t_s: 3.4, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: -25.0}
    - {t_s: 5.0, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: 25.0}
    - {t_s: 6.6, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: -25.0}
    - {t_s: 7.4, velocity_mps: [8.0, 0.0, 0.0], yaw_rate_dps: 0.0}
intruders:
  - kind: uav
    name: quad_crossing
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 3.0, t_cpa_s: 8.5, miss_distance_m: 5.0, vertical_offset_m: 1.5,
                  angle_deg: -110.0}
