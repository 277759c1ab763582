#!/usr/bin/env bash
# Where the chain's CPU goes, node by node (issue 27's profile): writes
# results/bench/chain_profile${PROFILE_TAG:+_$PROFILE_TAG}.json,
#   {"dataset", "config", "nodelets": CPU, "processes": CPU},
#   CPU = {"total_ms_per_frame", "frames", "ms_per_frame": {process: ms}}
# from the timing.json "cpu" block of one `localize --init known --lockstep` run:
#   nodelets   the chain as users run it (stereo_depth, visual_odometry, topview_builder and
#              cloud_mapper in one nodelet manager, whose CPU is their sum);
#   processes  the same drive with --no-nodelets: each node in a process of its own, so each
#              has its own figure (images and clouds then cross TCP, which adds their copies and
#              (de)serialization to the senders and receivers: the sum is higher than above).
# Run it from the repository root with build/env.sh sourced:  bench/chain_profile.sh
#   PROFILE_DATASET=DIR     the drive (default data/paper_2km, or data/demo with QUICK=1; made
#                           with simulate when missing)
#   PROFILE_CONFIG=F.yaml   localize --config overrides, e.g. {stereo_depth: {mode: tsgm}}
#   PROFILE_TAG=NAME        suffix of the JSON and of the runs' folders (to keep several)
# The runs are kept in results/bench/chain_profile_runs/. A finer split of the nodelet manager's
# CPU needs perf: perf record -e cpu-clock -p PID_OF_THE_MANAGER while it runs.
set -euo pipefail
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  echo "bench/chain_profile.sh: satloc is not on the ROS package path: run 'make build' and source build/env.sh" >&2
  exit 2
fi
[ -f package.xml ] && grep -q '<name>satloc</name>' package.xml || {
  echo "bench/chain_profile.sh: run it from the repository root" >&2
  exit 2
}
default=data/paper_2km
[ -n "${QUICK:-}" ] && default=data/demo
dataset=${PROFILE_DATASET:-$default}
config=${PROFILE_CONFIG:-}
tag=${PROFILE_TAG:+_$PROFILE_TAG}
if [ ! -f "$dataset/drive.bag" ]; then
  [ "$dataset" = "$default" ] || { echo "bench/chain_profile.sh: no $dataset/drive.bag" >&2; exit 2; }
  tools/dataset.sh "${default#data/}" "$default" --quiet
fi
[ -z "$config" ] || [ -f "$config" ] || { echo "bench/chain_profile.sh: no config file $config" >&2; exit 2; }
runs=results/bench/chain_profile_runs
mkdir -p "$runs"
for kind in nodelets processes; do
  out=$runs/$kind$tag
  args=(--dataset "$dataset" --out "$out" --init known --lockstep --quiet)
  [ -n "$config" ] && args+=(--config "$config")
  [ "$kind" = processes ] && args+=(--no-nodelets)
  rm -rf "$out"
  echo "bench/chain_profile.sh: $kind: localize ${args[*]}"
  nice -n 10 rosrun satloc localize "${args[@]}" >"$out.log" 2>&1 || {
    echo "bench/chain_profile.sh: the $kind run FAILED; the end of $out.log:" >&2
    tail -15 "$out.log" >&2
    exit 1
  }
done
/usr/bin/python3 - "$runs" "$tag" "$dataset" "$config" <<'PY'
import json
import sys
runs, tag, dataset, config = sys.argv[1:]
result = {'dataset': dataset, 'config': config or None}
for kind in ('nodelets', 'processes'):
    with open('%s/%s%s/timing.json' % (runs, kind, tag)) as f:
        cpu = json.load(f).get('cpu')
    if cpu is None:
        sys.exit('bench/chain_profile.sh: the %s run has no CPU figures in its timing.json' % kind)
    result[kind] = {'total_ms_per_frame': cpu['total_ms_per_frame'], 'frames': cpu['frames'],
                    'ms_per_frame': {k: v['ms_per_frame'] for k, v in cpu['processes'].items()}}
out = 'results/bench/chain_profile%s.json' % tag
with open(out, 'w') as f:
    json.dump(result, f, indent=1)
for kind in ('nodelets', 'processes'):
    rows = sorted(result[kind]['ms_per_frame'].items(), key=lambda kv: -kv[1])
    print('%-9s %6.1f ms of CPU a frame: %s' % (kind, result[kind]['total_ms_per_frame'],
          ', '.join('%s %.1f' % kv for kv in rows if kv[1] >= 0.5)))
print('bench/chain_profile.sh: wrote %s' % out)
PY
