# A UAV converges from ahead-right (heading 135 degrees from the ego's) and passes 5 m above the ego.
# Camera: 120 m above ground, 60 deg HFOV, tilted 20 deg up (about 14 deg above the horizon at 6 m/s cruise).
schema_version: 1
name: converging_above_uav
description: UAV converging from ahead-right at 135 deg relative heading, 4 m/s, passing 5 m above at t = 6 s.
duration_s: 9.0
seed: 4
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 20.0}
  path:
    - {t_s: 0.0, velocity_mps: [6.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_converging
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: converging, speed_mps: 4.0, t_cpa_s: 6.0, miss_distance_m: 2.0, vertical_offset_m: 5.0,
                  angle_deg: 135.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
