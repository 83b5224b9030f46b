# Control case: the ego hovers (static camera, no ego-motion to compensate) while a UAV passes 20 m ahead
# from right to left. A detector with and without compensation should score alike here.
schema_version: 1
name: hover_passing
description: Ego hovers (static camera, the control case) while a UAV passes right to left 20 m ahead at 2.8 m/s.
duration_s: 10.0
seed: 10
ego:
  path:
    - {t_s: 0.0, velocity_mps: [0.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_passing
    size_m: 1.2
    trajectory:
      type: waypoints
      waypoints:
        - {t_s: 0.0, position_m: [20.0, -13.0, 31.0]}
        - {t_s: 10.0, position_m: [20.0, 15.0, 31.0]}
