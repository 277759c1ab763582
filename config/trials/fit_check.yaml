# pf_localizer's fit check and its recovery (issue 13, part 3; config/pf_localizer.yaml's
# "Contradiction" keys), off by default until the worlds sweep has judged them. The filter alone
# changes, so a finished sweep (which recorded the filter's inputs) judges them in minutes:
#   PYTHONPATH=src python3 -m satloc.worlds.replay --sweep results/bench/worlds/1 \
#       --config config/trials/fit_check.yaml --out results/bench/fit_check_1
# (with a baseline replayed beside it), on two seeds (WORLDS_SEED), one not the one developed on;
# or as a whole sweep: WORLDS_CONFIG=config/trials/fit_check.yaml WORLDS_RESULTS=... make bench BENCH=worlds
pf_localizer:
  fit_check: true
  fit_recover_share: 0.5
