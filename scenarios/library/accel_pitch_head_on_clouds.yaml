# accel_pitch_head_on (same ego, intruders, seed and turbulence) under a cloudy sky: cloud texture across most of the
# frame, so every rotation of the camera moves visible background texture. The paper's single image shift
# cannot follow that non-uniform flow (sw scores low here); the per-pixel compensation of sw-carry can.
schema_version: 1
name: accel_pitch_head_on_clouds
description: Ego accelerates 3->7 m/s, cruises, then brakes to 3 m/s (pitching) while a UAV comes head-on, 5 m above, under a cloudy sky.
duration_s: 10.0
seed: 8
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 26.0}
  path:
    - {t_s: 0.00, velocity_mps: [3.00, 0.0, 0.0]}
    - {t_s: 1.00, velocity_mps: [3.25, 0.0, 0.0]}
    - {t_s: 1.25, velocity_mps: [3.50, 0.0, 0.0]}
    - {t_s: 1.50, velocity_mps: [3.75, 0.0, 0.0]}
    - {t_s: 1.75, velocity_mps: [4.00, 0.0, 0.0]}
    - {t_s: 2.00, velocity_mps: [4.25, 0.0, 0.0]}
    - {t_s: 2.25, velocity_mps: [4.50, 0.0, 0.0]}
    - {t_s: 2.50, velocity_mps: [4.75, 0.0, 0.0]}
    - {t_s: 2.75, velocity_mps: [5.00, 0.0, 0.0]}
    - {t_s: 3.00, velocity_mps: [5.25, 0.0, 0.0]}
    - {t_s: 3.25, velocity_mps: [5.50, 0.0, 0.0]}
    - {t_s: 3.50, velocity_mps: [5.75, 0.0, 0.0]}
    - {t_s: 3.75, velocity_mps: [6.00, 0.0, 0.0]}
    - {t_s: 4.00, velocity_mps: [6.25, 0.0, 0.0]}
    - {t_s: 4.25, velocity_mps: [6.50, 0.0, 0.0]}
    - {t_s: 4.50, velocity_mps: [6.75, 0.0, 0.0]}
    - {t_s: 4.75, velocity_mps: [7.00, 0.0, 0.0]}
    - {t_s: 5.50, velocity_mps: [6.625, 0.0, 0.0]}
    - {t_s: 5.75, velocity_mps: [6.25, 0.0, 0.0]}
    - {t_s: 6.00, velocity_mps: [5.875, 0.0, 0.0]}
    - {t_s: 6.25, velocity_mps: [5.50, 0.0, 0.0]}
    - {t_s: 6.50, velocity_mps: [5.125, 0.0, 0.0]}
    - {t_s: 6.75, velocity_mps: [4.75, 0.0, 0.0]}
    - {t_s: 7.00, velocity_mps: [4.375, 0.0, 0.0]}
    - {t_s: 7.25, velocity_mps: [4.00, 0.0, 0.0]}
    - {t_s: 7.50, velocity_mps: [3.625, 0.0, 0.0]}
    - {t_s: 7.75, velocity_mps: [3.25, 0.0, 0.0]}
    - {t_s: 8.00, velocity_mps: [3.00, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 9.0, miss_distance_m: 4.0, vertical_offset_m: 5.0}
world:
  clouds: true  # the textured sky of README "Scenarios": ego-motion visible across the frame
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
