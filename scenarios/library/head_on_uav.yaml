# A small quadrotor flies straight at the ego, offset 4 m to the side and 1.5 m up at closest approach.
# Geometry of a forward-looking sense-and-avoid camera (see README "Scenarios"): 120 m above ground, 60 deg HFOV,
# camera tilted 17 deg up on the body, i.e. about 14 deg above the horizon once the quadrotor leans ~3.4 deg
# nose-down into the drag of 4 m/s cruise. Most of the frame is sky, horizon haze and far terrain; the intruder,
# slightly above the ego's altitude, is seen against the sky and haze from ~55 m in.
schema_version: 1
name: head_on_uav
description: Head-on small UAV, 4 m/s each way at 120 m AGL, passing 4 m to the side and 1.5 m above at t = 7 s.
duration_s: 9.0
seed: 1
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 17.0}
  path:
    - {t_s: 0.0, velocity_mps: [4.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 7.0, miss_distance_m: 4.0, vertical_offset_m: 1.5}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
