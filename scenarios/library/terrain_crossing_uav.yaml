# A UAV crosses the ego's path from the left at 90 degrees, 6 m below the ego, seen against farmland: a lower
# flight (35 m above ground) with the camera looking down, so textured terrain fills most of the frame and every
# ego-motion moves background texture under the intruder (README "Scenarios", textured backgrounds).
# Camera: 60 deg HFOV, tilted 10 deg down on the body, i.e. about 15 deg below the horizon at the ~5 deg nose-down
# pitch of 5 m/s cruise: the horizon line sits near row cy - f*tan(15 deg) ~ 92 of 480, below it the ground.
# Parallax: the ground is a plane 35 m below the camera; the ego's translation (0.17 m per frame) moves it by about
# 1-1.5 px per frame in the bottom quarter of the frame, which no single image shift and no rotation homography
# remove (the plane's homography does): measured by `uavtb parallax`, README "Scenarios", textured backgrounds.
schema_version: 1
name: terrain_crossing_uav
description: Small UAV crossing from the left at 90 deg, 6 m below a low ego (5 m/s, 35 m AGL, camera 15 deg below the horizon), seen against farmland.
duration_s: 10.0
seed: 21
ego:
  start_position_m: [0.0, 0.0, 35.0]
  camera: {hfov_deg: 60.0, tilt_deg: -10.0}
  path:
    - {t_s: 0.0, velocity_mps: [5.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_crossing_low
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: crossing, speed_mps: 2.0, t_cpa_s: 8.0, miss_distance_m: 5.0, vertical_offset_m: -6.0,
                  angle_deg: -90.0}
world:
  clouds: false  # the sky is a thin band at the top of the frame; the texture is the ground's
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
