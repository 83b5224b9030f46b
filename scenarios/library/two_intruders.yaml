# Two UAVs at once: one head-on passing left and above, one crossing slowly from the left and passing below.
# Camera: 120 m above ground, 60 deg HFOV, tilted 19 deg up (about 14 deg above the horizon at 5 m/s cruise).
schema_version: 1
name: two_intruders
description: Two UAVs - head-on 4 m/s passing 6 m aside and 2 m up at 7 s, and a 2 m/s crosser passing 1.5 m below at 8 s.
duration_s: 10.0
seed: 9
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 19.0}
  path:
    - {t_s: 0.0, velocity_mps: [5.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 7.0, miss_distance_m: 6.0, vertical_offset_m: 2.0}
  - kind: uav
    name: quad_crossing
    size_m: 1.0
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 2.0, t_cpa_s: 8.0, miss_distance_m: 4.0, vertical_offset_m: -1.5,
                  angle_deg: -100.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
