# A crow flies across the field of view from right to left, 45 m ahead of the ego's start point, 1.5 m above the
# ego's altitude (120 m above ground). Waypoints are world positions (x forward of the ego's start heading, y left,
# z up). Camera: 60 deg HFOV, tilted 16 deg up (about 14 deg above the horizon at 3 m/s).
schema_version: 1
name: bird_crossing
description: A crow crossing right to left 15-45 m ahead of a slow-flying ego (3 m/s, 120 m AGL), 1.5 m above its altitude.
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
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
