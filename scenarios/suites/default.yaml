# The collision-course regression suite (docs/batch.md): every cc_* scenario with the software detector (sw-carry,
# rendered at 640x480) and with oracle boxes (physics-only), both with the baseline policy. Slow: about 16 runs of
# 10-13 s, rendered ones at about 0.5x real time per core. `uavtb regress default --workers 2`.
schema_version: 1
name: default
description: Every collision-course scenario (cc_*) with sw-carry (rendered) and oracle boxes (physics-only), baseline policy, videos.
defaults: {policy: baseline}
runs:
  - scenarios: &cc [cc_converging_uav, cc_crossing_uav, cc_crossing_uav_clouds, cc_crow_converging, cc_goose_head_on,
                    cc_head_on_uav, cc_two_intruders, cc_yaw_crossing]
    detector: sw-carry
  - scenarios: *cc
    detector: oracle
    render: false
criteria:
  - outcome in [clear, avoided, loss_of_well_clear]
  - min_separation_m >= 15
  - first_alert_time_to_cpa_s >= 3
tolerances:
  outcome: {}
  min_separation_m: {abs: 2.0}
  first_alert_time_to_cpa_s: {abs: 0.5}
  false_alerts: {abs: 1}
report: {plots: true, video: true}
