# A flock of gulls (1.2 m wingspan; gulls flock around airfields and coasts) wanders around a point ahead
# of the ego's path; the ego flies towards it slowly.
schema_version: 1
name: bird_flock
description: Eight gulls wandering (seeded) 12 m around a point 60 m ahead while the ego approaches at 3 m/s.
duration_s: 10.0
seed: 6
ego:
  path:
    - {t_s: 0.0, velocity_mps: [3.0, 0.0, 0.0]}
intruders:
  - kind: bird
    name: gulls
    species: gull
    count: 8
    spread_m: 4.0
    trajectory:
      type: wander
      wander: {center_m: [60.0, 0.0, 34.0], radius_m: 12.0, speed_mps: 8.0}
