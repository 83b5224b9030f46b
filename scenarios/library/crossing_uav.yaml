# A UAV crosses the ego's path from the left at 90 degrees (course -90 deg relative to the ego's, i.e. flying
# towards the ego's right), passing 5 m ahead of it; slow enough (2.5 against 6 m/s) that its bearing (about
# 23 degrees left) stays inside the 60-degree field of view until close in.
# Camera: 120 m above ground, 60 deg HFOV, tilted 20 deg up on the body (about 14 deg above the horizon at the
# ~6.5 deg nose-down pitch of 6 m/s cruise): mostly sky, horizon haze and far terrain.
schema_version: 1
name: crossing_uav
description: Small UAV crossing from the left at 90 deg, 2.5 m/s against the ego's 6 m/s, passing 5 m ahead at t = 8 s.
duration_s: 10.0
seed: 2
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 20.0}
  path:
    - {t_s: 0.0, velocity_mps: [6.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_crossing
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 2.5, t_cpa_s: 8.0, miss_distance_m: 5.0, vertical_offset_m: 1.5,
                  angle_deg: -90.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
