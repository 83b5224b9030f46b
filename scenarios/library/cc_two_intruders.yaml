# Collision course (README "Closed loop"): Two UAVs on collision courses - head-on 4 m/s passing 1.5 m aside and 0.5 m up at 7 s, then a 2.5 m/s crosser from the right passing 1 m ahead and 1 m below at 10 s.
# Flown unequipped (uavtb run --policy none) it ends in an NMAC or a collision; the equipped ego must avoid it.
schema_version: 1
name: cc_two_intruders
description: Two UAVs on collision courses - head-on 4 m/s passing 1.5 m aside and 0.5 m up at 7 s, then a 2.5 m/s crosser from the right passing 1 m ahead and 1 m below at 10 s.
duration_s: 13.0
seed: 29
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 19}
  path:
    - {t_s: 0.0, velocity_mps: [5.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 7.0, miss_distance_m: 1.5, vertical_offset_m: 0.5}
  - kind: uav
    name: quad_crossing
    size_m: 1.0
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 2.5, t_cpa_s: 10.0, miss_distance_m: 1.0, vertical_offset_m: -1.0,
                  angle_deg: 100.0}
world:
  clouds: false
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
