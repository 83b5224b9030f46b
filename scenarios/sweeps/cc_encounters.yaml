# Monte Carlo encounters around the collision-course scenarios (docs/batch.md, "Sweeps"): `uavtb sweep cc_encounters --n 300`.
# One intruder, UAV or bird, on a collision course from the front hemisphere: its course relative to the ego's is
# uniform in 90..270 deg (180: head-on), so it always closes from ahead of the ego's beam.
schema_version: 1
name: cc_encounters
description: One UAV or bird on a collision course from the front hemisphere, 2-15 m/s against an ego at 4-8 m/s, missing by 0-8 m horizontally and 0-3 m vertically (unequipped, nearly every one is an NMAC).
base_scenario: cc_crossing_uav
seed: 20261218
overrides:
  # The detector camera of the sweep (docs/batch.md, "The camera of the sweep"): 120 deg wide, so that intruders
  # closing from up to 60 deg off the nose stay in view (the collision-course scenarios' 60 deg camera sees 30 deg
  # either side), 320x112 px (62 deg high), tilted 26 deg up so that its lower edge is 5 deg below the horizon as in
  # the collision-course scenarios (more ground in view brings terrain clutter and false alerts), and small enough
  # that 300 rendered encounters are affordable on two cores.
  ego.camera.hfov_deg: 120.0
  ego.camera.width_px: 320
  ego.camera.height_px: 112
  ego.camera.tilt_deg: 26.0
after_cpa_s: 2.0
alert_in_time_s: 3.0
parameters:
  angle_deg: {uniform: [90.0, 270.0]}
  intruder_speed_mps: {uniform: [2.0, 15.0]}
  miss_distance_m: {uniform: [0.0, 8.0]}
  vertical_offset_m: {uniform: [-3.0, 3.0]}
  t_cpa_s: {uniform: [7.0, 9.0]}
  ego_speed_mps: {uniform: [4.0, 8.0]}
  intruder_kind: {choice: [uav, bird]}
  uav_size_m: {uniform: [0.5, 1.5]}
  bird_species: {choice: [pigeon, crow, gull, goose]}
