# bird_crossing (same ego, intruders, seed and turbulence) under a cloudy sky: cloud texture across most of the
# frame, so every rotation of the camera moves visible background texture. The paper's single image shift
# cannot follow that non-uniform flow (sw scores low here); the per-pixel compensation of sw-carry can.
schema_version: 1
name: bird_crossing_clouds
description: A crow crossing right to left 15-45 m ahead of a slow-flying ego (3 m/s, 120 m AGL), 1.5 m above its altitude, under a cloudy sky.
duration_s: 10.0
seed: 5
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 16.0}
  path:
    - {t_s: 0.0, velocity_mps: [3.0, 0.0, 0.0]}
intruders:
  - kind: bird
    name: crow
    species: crow
    trajectory:
      type: waypoints
      waypoints:
        - {t_s: 0.0, position_m: [45.0, -15.0, 121.5]}
        - {t_s: 10.0, position_m: [45.0, 15.0, 121.5]}
world:
  clouds: true  # the textured sky of README "Scenarios": ego-motion visible across the frame
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
