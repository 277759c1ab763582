#!/usr/bin/env bash
# The end-to-end benchmark (DESIGN §9, issue 10): writes results/bench/e2e.json,
#   {"demo": METRICS, "paper_2km_lockstep": METRICS, "paper_2km_rate1": METRICS, "global_demo": METRICS}
# where METRICS is the metrics.json of that localize run (DESIGN §4), its runtime block
# completed from the run's timing.json when metrics.json lacks a figure.
#   demo                 localize --init known  --lockstep  on the demo drive
#   paper_2km_lockstep   localize --init known  --lockstep  on paper_2km
#   paper_2km_rate1      localize --init known  --rate 1    on paper_2km (real time: dropped frames count)
#   global_demo          localize --init global --lockstep  on the demo drive
# Run it from the repository root with build/env.sh sourced:  bench/e2e.sh
#   QUICK=1 bench/e2e.sh          no paper_2km runs (their keys are null)
#   SATLOC_DATA=DIR bench/e2e.sh  the drives are DIR/demo and DIR/paper_2km, used as they are
#                                 (never made there); without it data/<preset>, made once with
#                                 simulate when missing (into a .partial folder, then renamed)
#   E2E_DEMO_PRESET=ci_small      the "demo" runs on another drive (a smoke test of this script in
#                                 minutes; each entry's "dataset" says which drive it was)
# The runs are kept in results/bench/e2e_runs/<key>/ (trajectories, plots, timing.json).
set -euo pipefail
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  echo "bench/e2e.sh: satloc is not on the ROS package path: run 'make build' and source build/env.sh" >&2
  exit 2
fi
[ -f package.xml ] && grep -q '<name>satloc</name>' package.xml || {
  echo "bench/e2e.sh: run it from the repository root" >&2
  exit 2
}
out=results/bench
runs=$out/e2e_runs
mkdir -p "$runs"

dataset() {  # preset -> the folder of its drive (made in data/ when missing and SATLOC_DATA is unset)
  local preset=$1
  if [ -n "${SATLOC_DATA:-}" ]; then
    [ -f "$SATLOC_DATA/$preset/drive.bag" ] || {
      echo "bench/e2e.sh: SATLOC_DATA=$SATLOC_DATA has no $preset/drive.bag (it is used as it is, never made there)" >&2
      return 2
    }
    echo "$SATLOC_DATA/$preset"
    return 0
  fi
  if [ ! -f "data/$preset/drive.bag" ]; then
    tools/dataset.sh "$preset" "data/$preset" >&2
  fi
  echo "data/$preset"
}

run() {  # key preset localize-options...
  local key=$1 preset=$2 folder
  shift 2
  folder=$(dataset "$preset")
  rm -rf "${runs:?}/$key"
  echo "bench/e2e.sh: $key: localize --dataset $folder $*"
  local start
  start=$(date +%s)
  nice -n 10 rosrun satloc localize --dataset "$folder" --out "$runs/$key" --quiet "$@" >"$runs/$key.log" 2>&1 || {
    echo "bench/e2e.sh: $key FAILED; the end of $runs/$key.log:" >&2
    tail -15 "$runs/$key.log" >&2
    return 1
  }
  echo "bench/e2e.sh: $key done in $(( $(date +%s) - start )) s (load: $(cut -d' ' -f1-3 /proc/loadavg))"
}

keys=(demo global_demo)
demo=${E2E_DEMO_PRESET:-demo}
run demo "$demo" --init known --lockstep
run global_demo "$demo" --init global --lockstep
if [ -z "${QUICK:-}" ]; then
  keys+=(paper_2km_lockstep paper_2km_rate1)
  run paper_2km_lockstep paper_2km --init known --lockstep
  run paper_2km_rate1 paper_2km --init known --rate 1
else
  echo "bench/e2e.sh: QUICK: paper_2km skipped"
fi
/usr/bin/python3 bench/e2e_collect.py --runs "$runs" --out "$out/e2e.json" "${keys[@]}"
echo "bench/e2e.sh: wrote $out/e2e.json"
