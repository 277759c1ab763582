#!/usr/bin/env bash
# stereo.json (DESIGN §9): SGBM against MR-SGBM on the ground-truth disparity frames of the
# demo and paper_2km drives (every 10th frame of their first FRAMES frames), on the real
# Middlebury Aloe pair, and a plausibility check on the real KITTI 06 pair.
# QUICK=1: the demo drive's frames alone (no paper_2km).
set -euo pipefail
frames=${STEREO_BENCH_FRAMES:-300}
sims=()
presets="demo paper_2km"
[ -n "${QUICK:-}" ] && presets=demo
for preset in $presets; do
  dataset=data/bench/stereo_$preset
  if [ ! -f "$dataset/drive.bag" ]; then
    rosrun satloc simulate --preset "$preset" --out "$dataset" --max-frames "$frames" --quiet
  fi
  /usr/bin/python3 bench/stereo_sim_frames.py --dataset "$dataset" --out "$dataset/frames"
  sims+=(--sim "$dataset/frames")
done
rosrun satloc satloc_bench_stereo --shared "$SATLOC_SHARED_DATA" "${sims[@]}" --runs 3 \
  --out results/bench/stereo.json
