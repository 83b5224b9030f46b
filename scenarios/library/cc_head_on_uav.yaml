# Collision course (README "Closed loop"): Head-on small UAV on a collision course, 4 m/s against the ego's 5 m/s, passing 1 m aside and 0.5 m above at t = 8 s.
# Flown unequipped (uavtb run --policy none) it ends in an NMAC or a collision; the equipped ego must avoid it.
schema_version: 1
name: cc_head_on_uav
description: Head-on small UAV on a collision course, 4 m/s against the ego's 5 m/s, passing 1 m aside and 0.5 m above at t = 8 s.
duration_s: 11.0
seed: 21
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 18}
  path:
    - {t_s: 0.0, velocity_mps: [5.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 8.0, miss_distance_m: 1.0, vertical_offset_m: 0.5}
world:
  clouds: false
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
