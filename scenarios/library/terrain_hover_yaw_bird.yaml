# The ego hovers 40 m above farmland and sweeps its yaw +-16 deg at 20 deg/s, the camera looking 25 deg down so the
# ground fills the whole frame, while a crow crosses right to left 30 m ahead and 7 m below (README "Scenarios",
# textured backgrounds). The image motion is almost all rotation: the camera sits 0.1 m from the yaw axis and the
# turbulence drifts the hover by millimetres per frame, so the parallax is a few hundredths of a pixel per frame
# (`uavtb parallax`, README "Scenarios"). The case where a compensation from the gyro alone (a rotation homography
# K R K^-1) can match a feature homography.
schema_version: 1
name: terrain_hover_yaw_bird
description: Ego hovers at 40 m AGL looking 25 deg down at farmland and sweeps its yaw +-16 deg at 20 deg/s; a crow crosses right to left 30 m ahead, 7 m below.
duration_s: 10.0
seed: 23
ego:
  start_position_m: [0.0, 0.0, 40.0]
  camera: {hfov_deg: 60.0, tilt_deg: -25.0}
  path:
    - {t_s: 0.0, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: 0.0}
    - {t_s: 1.0, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 1.8, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: 20.0}
    - {t_s: 3.4, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 5.0, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: 20.0}
    - {t_s: 6.6, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: -20.0}
    - {t_s: 7.4, velocity_mps: [0.0, 0.0, 0.0], yaw_rate_dps: 0.0}
intruders:
  - kind: bird
    name: crow
    species: crow
    trajectory:
      type: waypoints
      waypoints:
        - {t_s: 0.0, position_m: [30.0, -12.0, 33.0]}
        - {t_s: 10.0, position_m: [30.0, 12.0, 33.0]}
world:
  clouds: false  # no sky in the frame
  # light turbulence (README "Scenarios"): the attitude jitter of a real small quadrotor, 2-3 deg/s RMS
  wind: {gust_std_mps: 0.8, torque_std_nm: 0.01}
