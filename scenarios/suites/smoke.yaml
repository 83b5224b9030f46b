# The fast suite CI runs (docs/batch.md): four collision courses, oracle boxes (physics-only: no rendering) and
# the baseline policy. `uavtb regress smoke --workers 2`.
schema_version: 1
name: smoke
description: Four collision courses (crossing, head-on, converging UAV, head-on goose) with oracle boxes and the baseline policy, physics-only.
defaults: {detector: oracle, policy: baseline, render: false}
runs:
  - scenarios: [cc_crossing_uav, cc_head_on_uav, cc_converging_uav, cc_goose_head_on]  # four: two workers can halve it
criteria:
  - outcome in [clear, avoided, loss_of_well_clear]
  - min_separation_m >= 15
  - first_alert_time_to_cpa_s >= 3
tolerances:
  outcome: {}
  min_separation_m: {abs: 2.0}
  first_alert_time_to_cpa_s: {abs: 0.5}
  false_alerts: {abs: 0}
report: {plots: true, video: false}
