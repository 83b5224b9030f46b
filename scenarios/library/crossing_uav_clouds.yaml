# crossing_uav (same ego, intruders, seed and turbulence) under a cloudy sky: cloud texture across most of the
# frame, so every rotation of the camera moves visible background texture. The paper's single image shift
# cannot follow that non-uniform flow (sw scores low here); the per-pixel compensation of sw-carry can.
schema_version: 1
name: crossing_uav_clouds
description: Small UAV crossing from the left at 90 deg, 2.5 m/s against the ego's 6 m/s, passing 5 m ahead at t = 8 s, under a cloudy sky.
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
  clouds: true  # the textured sky of README "Scenarios": ego-motion visible across the frame
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
