# Collision course (README "Closed loop"): Small UAV converging from ahead-right (135 deg relative heading) on a collision course, 4 m/s against 6 m/s, passing 1.5 m aside and 1 m below at t = 7 s.
# Flown unequipped (uavtb run --policy none) it ends in an NMAC or a collision; the equipped ego must avoid it.
schema_version: 1
name: cc_converging_uav
description: Small UAV converging from ahead-right (135 deg relative heading) on a collision course, 4 m/s against 6 m/s, passing 1.5 m aside and 1 m below at t = 7 s.
duration_s: 10.0
seed: 23
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 20}
  path:
    - {t_s: 0.0, velocity_mps: [6.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_converging
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: converging, speed_mps: 4.0, t_cpa_s: 7.0, miss_distance_m: 1.5, vertical_offset_m: -1.0,
                  angle_deg: 135.0}
world:
  clouds: false
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
