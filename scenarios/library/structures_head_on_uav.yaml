# A small UAV flies head-on at the ego, 4 m below it, in a low flight (18 m above ground) among trees, buildings
# and poles: seen against farmland and the structures standing on it (README "Scenarios", textured backgrounds).
# The structures are placed from the world seed in a 300 m square around the ego's path, never within 25 m of it
# (sim/world.py STRUCTURE_CLEARANCE_M), so the ego cannot hit one; the head-on intruder flies inside that clear
# corridor. Camera: 60 deg HFOV, tilted 5 deg down on the body, about 8.4 deg below the horizon at the ~3.4 deg
# nose-down pitch of 4 m/s cruise: the horizon near row 160 of 480, buildings and tree crowns around it.
# Parallax: trees (6-16 m) and buildings (4-18 m) stand off the ground plane; the ego's translation moves each at
# its own rate, which no image shift nor any single homography removes (`uavtb parallax`, README "Scenarios").
schema_version: 1
name: structures_head_on_uav
description: Head-on small UAV, 4 m/s each way, 4 m below a low ego (18 m AGL) flying among trees and buildings, passing 4 m aside at t = 7 s.
duration_s: 10.0
seed: 22
ego:
  start_position_m: [0.0, 0.0, 18.0]
  camera: {hfov_deg: 60.0, tilt_deg: -5.0}
  path:
    - {t_s: 0.0, velocity_mps: [4.0, 0.0, 0.0]}
intruders:
  - kind: uav
    name: quad_head_on_low
    size_m: 1.2
    trajectory:
      type: encounter
      encounter: {kind: head_on, speed_mps: 4.0, t_cpa_s: 7.0, miss_distance_m: 4.0, vertical_offset_m: -4.0}
world:
  clouds: false  # clear sky above the tree line
  structures: {trees: 300, buildings: 60, poles: 30, area_m: 300.0}
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
