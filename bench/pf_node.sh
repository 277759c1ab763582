#!/usr/bin/env bash
# pf_node.json: the pf_localizer node on the ci_small map in the scenario of its rostest
# (VO = ground truth with a 3 % scale error and a 0.5 deg/s yaw drift; top views cut from
# the map's own satellite features; initialpose = the true start, 5 m / 5 deg), with the
# chamfer factor on and off, over PF_NODE_SEEDS seeds. Medians over the seeds of the final
# and RMS position error and of the node's median ms per frame (from pf/info).
set -euo pipefail
fixtures=${SATLOC_FIXTURES:-build/ws/build/satloc_fixtures}
seeds=${PF_NODE_SEEDS:-1 2 3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for weight in 1.0 0.0; do
  for seed in $seeds; do
    # With the chamfer factor off the rostest's 3 m assertion may fail; the figures still count.
    rostest satloc pf_localizer.test fixtures:="$(cd "$fixtures" && pwd)" seed:="$seed" \
      chamfer_weight:="$weight" result_json:="$tmp/run_${weight}_${seed}.json" >"$tmp/log_${weight}_${seed}" 2>&1 || true
    [ -s "$tmp/run_${weight}_${seed}.json" ] || { echo "pf_node bench: run chamfer_weight=$weight seed=$seed gave no result" >&2; tail -20 "$tmp/log_${weight}_${seed}" >&2; exit 1; }
  done
done
mkdir -p results/bench
python3 - "$tmp" results/bench/pf_node.json <<'PY'
import glob, json, os, statistics, sys
runs = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(sys.argv[1], 'run_*.json')))]
out = {'scenario': 'ci_small, VO scale +3 %, yaw drift 0.5 deg/s, exact top views, 2000 particles', 'configs': {}}
for weight in sorted({r['params']['chamfer_weight'] for r in runs}, reverse=True):
    group = [r for r in runs if r['params']['chamfer_weight'] == weight]
    out['configs']['chamfer_weight_%g' % weight] = {
        'runs': len(group), 'seeds': [r['params']['seed'] for r in group],
        **{k + '_median': statistics.median(r[k] for r in group)
           for k in ('pf_final_error_m', 'pf_rmse_m', 'pf_max_error_m', 'ms_per_frame_median')},
        'vo_final_error_m': group[0]['vo_final_error_m']}
json.dump(out, open(sys.argv[2], 'w'), indent=1)
print(json.dumps(out, indent=1))
PY
