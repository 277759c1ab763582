#!/usr/bin/env bash
# Top-view benchmark: writes results/bench/topview.json (DESIGN §9 and issue 7's figures).
# Run from the repository root with build/env.sh sourced:
#   bench/topview.sh [--frames N] [--repeat R]
# For each world (bench/topview_flat.yaml, bench/topview_hilly.yaml) it renders N simulator
# frames and their orthographic truth into data/bench/topview/<world> (kept, and remade only
# when the world file or the simulator changed), builds the point-cloud and homography top
# views with the core (satloc_bench_topview, the top-view work timed R times per frame), and
# scores them (bench/topview_score.py).
set -euo pipefail
frames=100
repeat=5
while [ $# -gt 0 ]; do
  case "$1" in
    --frames) frames=$2; shift 2 ;;
    --repeat) repeat=$2; shift 2 ;;
    *) echo "usage: bench/topview.sh [--frames N] [--repeat R]" >&2; exit 2 ;;
  esac
done
if [ ! -f bench/topview_flat.yaml ] || [ -z "${SATLOC_REPO:-}" ]; then
  echo "bench/topview.sh: run it from the repository root with build/env.sh sourced" >&2
  exit 2
fi
cases=()
for world in flat hilly; do
  dir=data/bench/topview/$world
  stamp=$dir/.made_from
  source_id="$(md5sum bench/topview_$world.yaml src/satloc/sim/*.py bench/topview_sim_frames.py | md5sum) $frames"
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$source_id" ]; then
    rm -rf "$dir"
    nice -n 10 bench/topview_sim_frames.py --world bench/topview_$world.yaml --out "$dir" --frames "$frames"
    echo "$source_id" > "$stamp"
  fi
  nice -n 10 rosrun satloc satloc_bench_topview --frames "$dir" --config config/topview_builder.yaml \
    --features config/features.yaml --repeat "$repeat"
  cases+=(--case "$world=$dir")
done
bench/topview_score.py "${cases[@]}" --config config/topview_builder.yaml --out results/bench/topview.json
echo "bench/topview.sh: results/bench/topview.json (load average: $(cut -d' ' -f1-3 /proc/loadavg))"
