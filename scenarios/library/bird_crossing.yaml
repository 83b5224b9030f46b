# A crow flies across the field of view from right to left, 45 m ahead of the ego's start point.
# Waypoints are world positions (x forward of the ego's start heading, y left, z up).
schema_version: 1
name: bird_crossing
description: A crow crossing right to left 20-50 m ahead of a slow-flying ego (3 m/s), 2.5 m above its altitude.
duration_s: 10.0
seed: 5
ego:
  path:
    - {t_s: 0.0, velocity_mps: [3.0, 0.0, 0.0]}
intruders:
  - kind: bird
    name: crow
    species: crow
    trajectory:
      type: waypoints
      waypoints:
        - {t_s: 0.0, position_m: [45.0, -25.0, 32.5]}
        - {t_s: 10.0, position_m: [45.0, 25.0, 32.5]}
