# localize --config for the kidnapping fault (issue 11, part 3): the filter notices the jump
# (lost_drop, on by default) and, instead of waiting, localizes globally again; the global
# phase keeps each hypothesis alive (global_hypotheses), so the right stretch of a self-similar
# road survives until the map tells it apart.
#   python3 -m satloc.faults.kidnap make --dataset data/demo --out data/kidnap_demo --cut 10 --resume 40
#   rosrun satloc localize --dataset data/kidnap_demo --out OUT --init known --lockstep --config config/faults/kidnap.yaml
#   python3 -m satloc.faults.kidnap evaluate --dataset data/kidnap_demo --results OUT   (recovered_after_s <= 60)
# Measured on the demo splice above (a 265 m jump along the road, 65 s of drive after it), seeds 1, 2, 3:
# lost reported 0.4 s after the jump (the likelihood fell 9.1 nats; at most 3.6 on the normal demo);
# recovered (error under 5 m for good) 8.1, 8.3, 8.8 s after the jump, then at most 1.98, 2.04, 1.41 m
# and 1.45, 1.43, 1.62 deg off, final 0.57, 0.55, 0.54 m. pf/info clears "lost" only 48 s after the
# jump, when the hypotheses' global phase ends. That phase keeps 50k particles: pf_localizer's median
# is 245-305 ms per frame over the run (load 5-9 on 2 cores), too slow for rate 1.
# On the normal demo (--init known) this file changes nothing: the same trajectory as the defaults.
# Without lost_relocalize the filter never recovers (defaults: 253 m off at the end; augmented MCL, alpha_slow 0.001,
# alpha_fast 0.1: 890 m off at the end), and with lost_relocalize but the default global phase it
# locks 84 m behind the car. These global-phase values are not the defaults: they change the
# --init global runs of issue 8 (see the urban aids in config/pf_localizer.yaml).
pf_localizer:
  lost_relocalize: true           # lost: global localization again (particles_global)
  global_hypotheses: true         # resample each hypothesis with its own weight during the global phase
  global_chamfer_background: 1.0  # crosswalks and stop lines do not attract every view
  global_s_I: 1.0                 # a softer chamfer while the hypotheses are told apart
  global_sigma_theta_rad: 0.01    # rad; heading noise of the global phase
  global_until_frames: 100        # the global phase ends after 100 converged frames in a row
  road_heading_share: 0.8         # most global poses take the road's direction (either way)
