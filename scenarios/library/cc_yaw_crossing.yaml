# Collision course (README "Closed loop"): Ego sweeping its yaw +-16 deg at 20 deg/s while flying 5 m/s; a UAV crosses from the left at 110 deg on a collision course, passing 1 m ahead and 0.5 m above at t = 8.5 s.
# Flown unequipped (uavtb run --policy none) it ends in an NMAC or a collision; the equipped ego must avoid it.
schema_version: 1
name: cc_yaw_crossing
description: Ego sweeping its yaw +-16 deg at 20 deg/s while flying 5 m/s; a UAV crosses from the left at 110 deg on a collision course, passing 1 m ahead and 0.5 m above at t = 8.5 s.
duration_s: 11.5
seed: 27
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 19}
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
      encounter: {kind: crossing, speed_mps: 2.5, t_cpa_s: 8.5, miss_distance_m: 1.0, vertical_offset_m: 0.5,
                  angle_deg: -110.0}
world:
  clouds: false
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
