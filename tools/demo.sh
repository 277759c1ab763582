#!/usr/bin/env bash
# make demo (DESIGN §8), after `make build`: the demo drive in data/demo (made by
# `simulate --preset demo` when absent; SATLOC_DEMO_DATASET=DIR uses another dataset folder),
# `localize --lockstep` into results/demo/, and a summary table with the time of each step.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
set +u
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
dataset=${SATLOC_DEMO_DATASET:-$repo/data/demo}
out=$repo/results/demo
steps=()

step_time() {  # name start_s
  steps+=("$(printf '%-34s %7d s' "$1" $(( $(date +%s) - $2 )))")
}

t=$(date +%s)
if [ -f "$dataset/drive.bag" ] && [ -f "$dataset/map/map.yaml" ]; then
  echo "make demo: using the demo drive in $dataset"
  steps+=("$(printf '%-34s %9s' "simulate --preset demo" "cached")")
else
  echo "make demo: making the demo drive (simulate --preset demo) in $dataset"
  # into a side folder first, so that an interrupted run is never taken for a cached drive
  rm -rf "$dataset.partial"
  mkdir -p "$(dirname "$dataset")"
  nice -n 10 "$repo/scripts/simulate" --preset demo --out "$dataset.partial"
  mv "$dataset.partial" "$dataset"
  step_time "simulate --preset demo" "$t"
fi

t=$(date +%s)
rm -rf "$out"
nice -n 10 "$repo/scripts/localize" --dataset "$dataset" --out "$out" --init known --lockstep
step_time "localize --lockstep" "$t"

echo
echo "make demo: summary"
"$repo/tools/demo_summary.py" "$out" "${steps[@]}"
