# A flock of gulls (1.2 m wingspan; gulls flock around airfields and coasts) wanders around a point ahead
# of the ego's path, a few metres above its altitude (120 m above ground); the ego flies towards it slowly.
# Camera: 60 deg HFOV, tilted 16 deg up (about 14.5 deg above the horizon at 2 m/s).
schema_version: 1
name: bird_flock
description: Eight gulls wandering (seeded) 10 m around a point 35 m ahead, 3 m up, while the ego approaches at 2 m/s.
duration_s: 10.0
seed: 6
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 16.0}
  path:
    - {t_s: 0.0, velocity_mps: [2.0, 0.0, 0.0]}
intruders:
  - kind: bird
    name: gulls
    species: gull
    count: 8
    spread_m: 4.0
    trajectory:
      type: wander
      wander: {center_m: [35.0, 0.0, 123.0], radius_m: 10.0, speed_mps: 8.0}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
