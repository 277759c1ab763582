#!/usr/bin/env bash
# The visual odometry benchmark (DESIGN §9): writes results/bench/vo.json,
#   {"paper_2km": V, "urban": V, "traffic_ratio"}
#   V = {"kitti_t_err_pct", "kitti_r_err_deg_per_m", "lost_frames", "ms_median"}
# Run it from the repository root with build/env.sh sourced:  bench/vo.sh
#
# Each dataset of DATASETS is made once with simulate (data/<name>, kept for later runs), then
# localized in lockstep RUNS times (default 3). Every figure is the median over the runs;
# ms_median is, per run, the median of visual_odometry's own per-frame time (vo/info "ms",
# frames after the first), so it is measured on the machine that runs this, under its load.
# traffic_ratio is kitti_t_err_pct on the drive of bench/worlds/traffic_on.yaml over the
# same drive without cars (bench/worlds/traffic_off.yaml). QUICK=1 leaves paper_2km out.
set -euo pipefail
RUNS=${RUNS:-3}
if [ -n "${QUICK:-}" ]; then
  DATASETS=${DATASETS:-"urban traffic_on traffic_off"}
else
  DATASETS=${DATASETS:-"paper_2km urban traffic_on traffic_off"}
fi
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  echo "bench/vo.sh: satloc is not on the ROS package path: run 'make build' and source build/env.sh" >&2
  exit 2
fi
[ -f package.xml ] && grep -q '<name>satloc</name>' package.xml || {
  echo "bench/vo.sh: run it from the repository root" >&2
  exit 2
}
out=results/bench
mkdir -p "$out" data

make_dataset() {  # name -> data/<name>, made only when missing
  local name=$1 folder=data/$1
  [ -f "$folder/drive.bag" ] && return 0
  case $name in
    traffic_on|traffic_off) rosrun satloc simulate --world "bench/worlds/$name.yaml" --out "$folder" ;;
    *) rosrun satloc simulate --preset "$name" --out "$folder" ;;
  esac
}

for name in $DATASETS; do
  make_dataset "$name"
  rm -rf "$out/vo_runs/$name"
  for run in $(seq 1 "$RUNS"); do
    dir=$out/vo_runs/$name/$run
    echo "bench/vo.sh: $name, run $run of $RUNS"
    rosrun satloc localize --dataset "data/$name" --out "$dir" --lockstep --quiet >/dev/null
  done
done

# vo.json gathers every dataset with runs under vo_runs/ (DATASETS=... reruns only some).
/usr/bin/python3 - "$out" <<'PY'
import glob, json, os, statistics, sys
out = sys.argv[1]
names = sorted(os.listdir(os.path.join(out, 'vo_runs')))

def runs(name):
    found = []
    for d in sorted(glob.glob(os.path.join(out, 'vo_runs', name, '*'))):
        m = json.load(open(os.path.join(d, 'metrics.json')))['vo']
        t = json.load(open(os.path.join(d, 'timing.json')))['nodes']['visual_odometry']
        found.append(dict(m, ms_median=t['ms_median']))
    if not found:
        raise SystemExit('bench/vo.sh: no runs of %s under %s/vo_runs' % (name, out))
    return found

def median(rows, key):
    values = [r[key] for r in rows if r[key] is not None]
    return statistics.median(values) if values else None

result = {}
for name in names:
    rows = runs(name)
    result[name] = {k: median(rows, k) for k in ('kitti_t_err_pct', 'kitti_r_err_deg_per_m', 'lost_frames', 'ms_median')}
    result[name + '_runs'] = len(rows)
on, off = result.get('traffic_on'), result.get('traffic_off')
vo = {k: result.get(k) for k in ('paper_2km', 'urban')}
vo['traffic_ratio'] = (on['kitti_t_err_pct'] / off['kitti_t_err_pct']
                       if on and off and on['kitti_t_err_pct'] and off['kitti_t_err_pct'] else None)
with open(os.path.join(out, 'vo.json'), 'w') as f:  # exactly the keys of DESIGN §9
    json.dump(vo, f, indent=1)
with open(os.path.join(out, 'vo_details.json'), 'w') as f:  # every dataset, with its run count
    json.dump(result, f, indent=1)
print(json.dumps(result, indent=1))
PY
echo "bench/vo.sh: wrote $out/vo.json"
