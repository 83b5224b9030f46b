# Collision course (README "Closed loop"): A goose head-on on a collision course, 8 m/s against the ego's 4 m/s, passing 1 m aside and 3 m above at t = 7 s.
# Flown unequipped (uavtb run --policy none) it ends in an NMAC or a collision; the equipped ego must avoid it.
schema_version: 1
name: cc_goose_head_on
description: A goose head-on on a collision course, 8 m/s against the ego's 4 m/s, passing 1 m aside and 3 m above at t = 7 s.
duration_s: 10.0
seed: 25
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 17}
  path:
    - {t_s: 0.0, velocity_mps: [4.0, 0.0, 0.0]}
intruders:
  - kind: bird
    name: goose
    species: goose
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 8.0, t_cpa_s: 7.0, miss_distance_m: 1.0, vertical_offset_m: 3.0}
world:
  clouds: false
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
