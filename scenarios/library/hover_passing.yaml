# Control case: the ego hovers (static camera, no ego-motion to compensate) while a UAV passes 20 m ahead
# from right to left. A detector with and without compensation should score alike here.
# Same camera as the rest of the library: 120 m above ground, 60 deg HFOV, 14 deg above the horizon (no pitch
# in a hover).
schema_version: 1
name: hover_passing
description: Ego hovers at 120 m AGL (static camera, the control case) while a UAV passes right to left 20 m ahead at 2.2 m/s.
duration_s: 10.0
seed: 10
ego:
  start_position_m: [0.0, 0.0, 120.0]
  camera: {hfov_deg: 60.0, tilt_deg: 14.0}
  path:
    - {t_s: 0.0, velocity_mps: [0.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_passing
    size_m: 1.2
    trajectory:
      type: waypoints
      waypoints:
        - {t_s: 0.0, position_m: [20.0, -11.0, 121.0]}
        - {t_s: 10.0, position_m: [20.0, 11.0, 121.0]}
world:
  clouds: false  # clear sky: see README "Scenarios" (clouds under ego rotation and a single image shift)
