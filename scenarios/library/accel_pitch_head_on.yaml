# The ego accelerates (3 -> 7 m/s at 1 m/s^2), cruises, then brakes (7 -> 3 m/s at 1.5 m/s^2): a quadrotor pitches
# nose-down to accelerate and nose-up to brake, so the background moves vertically in the image. The velocity
# set-points are a staircase of small steps (0.25 s apart), i.e. a ramp, as a pilot or planner would command it:
# one large step would saturate the attitude loop (the ego would tilt to its limit and the camera lose the horizon).
# Camera: 120 m above ground, 60 deg HFOV, tilted 26 deg up: measured 12 deg (end of the acceleration, 7 m/s) to
# 32 deg (braking) above the horizon, 24 deg at 3 m/s. The intruder comes in 5 m above the ego's altitude so that
# it stays in view while the braking pitch-up lifts the camera.
schema_version: 1
name: accel_pitch_head_on
description: Ego accelerates 3->7 m/s, cruises, then brakes to 3 m/s (pitching) while a UAV comes head-on, 5 m above.
duration_s: 10.0
seed: 8
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 26.0}
  path:
    - {t_s: 0.00, velocity_mps: [3.00, 0.0, 0.0]}
    - {t_s: 1.00, velocity_mps: [3.25, 0.0, 0.0]}
    - {t_s: 1.25, velocity_mps: [3.50, 0.0, 0.0]}
    - {t_s: 1.50, velocity_mps: [3.75, 0.0, 0.0]}
    - {t_s: 1.75, velocity_mps: [4.00, 0.0, 0.0]}
    - {t_s: 2.00, velocity_mps: [4.25, 0.0, 0.0]}
    - {t_s: 2.25, velocity_mps: [4.50, 0.0, 0.0]}
    - {t_s: 2.50, velocity_mps: [4.75, 0.0, 0.0]}
    - {t_s: 2.75, velocity_mps: [5.00, 0.0, 0.0]}
    - {t_s: 3.00, velocity_mps: [5.25, 0.0, 0.0]}
    - {t_s: 3.25, velocity_mps: [5.50, 0.0, 0.0]}
    - {t_s: 3.50, velocity_mps: [5.75, 0.0, 0.0]}
    - {t_s: 3.75, velocity_mps: [6.00, 0.0, 0.0]}
    - {t_s: 4.00, velocity_mps: [6.25, 0.0, 0.0]}
    - {t_s: 4.25, velocity_mps: [6.50, 0.0, 0.0]}
    - {t_s: 4.50, velocity_mps: [6.75, 0.0, 0.0]}
    - {t_s: 4.75, velocity_mps: [7.00, 0.0, 0.0]}
    - {t_s: 5.50, velocity_mps: [6.625, 0.0, 0.0]}
    - {t_s: 5.75, velocity_mps: [6.25, 0.0, 0.0]}
    - {t_s: 6.00, velocity_mps: [5.875, 0.0, 0.0]}
    - {t_s: 6.25, velocity_mps: [5.50, 0.0, 0.0]}
    - {t_s: 6.50, velocity_mps: [5.125, 0.0, 0.0]}
    - {t_s: 6.75, velocity_mps: [4.75, 0.0, 0.0]}
    - {t_s: 7.00, velocity_mps: [4.375, 0.0, 0.0]}
    - {t_s: 7.25, velocity_mps: [4.00, 0.0, 0.0]}
    - {t_s: 7.50, velocity_mps: [3.625, 0.0, 0.0]}
    - {t_s: 7.75, velocity_mps: [3.25, 0.0, 0.0]}
    - {t_s: 8.00, velocity_mps: [3.00, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 9.0, miss_distance_m: 4.0, vertical_offset_m: 5.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
