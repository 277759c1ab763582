# pf_localizer's fit check (issue 13, part 3; config/pf_localizer.yaml's "Contradiction" keys),
# off by default until the worlds sweep has judged it; fit_recover.yaml adds the recovery. The
# filter alone changes, so a finished sweep (which recorded the filter's inputs) judges it in
# minutes:
#   PYTHONPATH=src python3 -m satloc.worlds.replay --sweep results/bench/worlds/1 \
#       --config config/trials/fit_check.yaml --out results/bench/fit_check_1
# on two seeds (WORLDS_SEED), one not the one developed on (seed 1 was).
# The probes reach 25 m: a wrong lock on a drawn world lay beyond the default 12 m, along the
# road. The protection region (fit_region_nats) widens radius95 to every place the observations
# cannot tell from the best. 100 points a probe cost a quarter of the filter's 400 (the figures
# of both are in the issue 13 notes).
pf_localizer:
  fit_check: true
  fit_radius_m: 25.0
  fit_step_m: 1.5
  fit_region_nats: 3.0
  fit_points: 100
