#!/usr/bin/env bash
# pf.json (DESIGN §9): the time of one particle filter frame on a 2 km x 2 km synthetic map
# at 0.25 m/px with a top view of about 2000 feature cells: 2000 particles while tracking,
# 50k during global localization; medians over every frame of every run.
set -euo pipefail
rosrun satloc satloc_bench_pf --runs "${PF_BENCH_RUNS:-3}" --frames "${PF_BENCH_FRAMES:-30}" \
  --particles 2000 --particles-global 50000 --out results/bench/pf.json
