# yaw_sweep_crossing (same ego, intruders, seed and turbulence) under a cloudy sky: cloud texture across most of the
# frame, so every rotation of the camera moves visible background texture. The paper's single image shift
# cannot follow that non-uniform flow (sw scores low here); the per-pixel compensation of sw-carry can.
schema_version: 1
name: yaw_sweep_crossing_clouds
description: Ego sweeps its yaw +-16 deg at 20 deg/s while flying 5 m/s at 120 m AGL; a UAV crosses from the left at 110 deg, under a cloudy sky.
duration_s: 10.0
seed: 7
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 19.0}
  path:
    - {t_s: 0.0, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: 0.0}
    - {t_s: 1.0, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 1.8, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: 20.0}
    - {t_s: 3.4, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 5.0, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: 20.0}
    - {t_s: 6.6, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 7.4, velocity_mps: [5.0, 0.0, 0.0], yaw_rate_dps: 0.0}
intruders:
  - kind: uav
    name: quad_crossing
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 2.0, t_cpa_s: 8.5, miss_distance_m: 5.0, vertical_offset_m: 1.5,
                  angle_deg: -110.0}
world:
  clouds: true  # the textured sky of README "Scenarios": ego-motion visible across the frame
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
