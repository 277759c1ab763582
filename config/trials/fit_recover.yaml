# fit_check.yaml with the recovery: half the particles move to a contradicting offset when it is
# unambiguous (fit_recover_margin_nats). Judge it as fit_check.yaml says.
pf_localizer:
  fit_check: true
  fit_radius_m: 25.0
  fit_step_m: 1.5
  fit_region_nats: 3.0
  fit_points: 100
  fit_recover_share: 0.5
