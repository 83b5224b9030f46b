# The ego (6 m/s) catches up with a slower UAV (3 m/s) flying the same heading ahead of it.
# Camera: 120 m above ground, 60 deg HFOV, tilted 20 deg up (about 14 deg above the horizon at 6 m/s cruise);
# the intruder, 1 m below the ego's altitude, is seen against the horizon haze and the far terrain.
schema_version: 1
name: overtaking_uav
description: Ego overtakes a slower UAV on the same heading (6 vs 3 m/s), passing 5 m beside and 1 m below it at t = 9 s.
duration_s: 10.0
seed: 3
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 20.0}
  path:
    - {t_s: 0.0, velocity_mps: [6.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_slow_ahead
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: overtaking, speed_mps: 3.0, t_cpa_s: 9.0, miss_distance_m: 5.0, vertical_offset_m: -1.0,
                  angle_deg: 0.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
