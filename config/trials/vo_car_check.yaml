# visual_odometry's car check and its widened covariance (issue 13), off by default until the
# worlds sweep has judged them. Judge them with
#   WORLDS_CONFIG=config/trials/vo_car_check.yaml WORLDS_RESULTS=results/bench/car_check make bench BENCH=worlds
# against the default sweep, on two seeds (WORLDS_SEED), one of them not the one developed on.
visual_odometry:
  car_check: true
  agreement_chi2: 22.46
