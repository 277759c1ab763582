#!/usr/bin/env bash
# The mapping benchmark (DESIGN §9): writes results/bench/mapping.json,
#   {"size_ratio_pct", "occupied_kept_pct", "ground_rms_m", "overlay_dynamic_pct", "peak_rss_mb", "ms_median"}
# and results/bench/mapping_detail.json. Run it from the repository root with build/env.sh
# sourced:  bench/mapping.sh
#
# build_map rebuilds the cloud and the overlay of MAPPING_DATASET (default data/paper_2km,
# made with simulate when missing) with its ground-truth poses (MAPPING_TRAJECTORY to use
# another, e.g. a localize run's trajectory_pf_smoothed.tum), then bench/mapping_score.py
# scores the road surface against the simulator's terrain. ms_median is the median over
# the drive's frames of the merge + overlay time of one frame (what cloud_mapper does per
# cloud; the stereo is stereo_depth's); peak_rss_mb is build_map's own peak, stereo included.
# MAPPING_MAX_FRAMES limits the drive to its first N frames (default: all). QUICK=1 maps the
# demo drive instead of paper_2km (data/demo, made by make demo or make dataset PRESET=demo).
# MAPPING_BLOCK=NAME puts the figures under that key of mapping.json, beside the others (e.g.
# pf_smoothed with MAPPING_TRAJECTORY=OUT/trajectory_pf_smoothed.tum after the ground truth's run).
# MAPPING_STEREO_MODE=tsgm maps with another matcher (stereo_depth's mode; default 3way).
set -euo pipefail
if [ -n "${QUICK:-}" ]; then
  DATASET=${MAPPING_DATASET:-data/demo}
else
  DATASET=${MAPPING_DATASET:-data/paper_2km}
fi
TRAJECTORY=${MAPPING_TRAJECTORY:-$DATASET/ground_truth.tum}
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  echo "bench/mapping.sh: satloc is not on the ROS package path: run 'make build' and source build/env.sh" >&2
  exit 2
fi
out=results/bench
mkdir -p "$out" data
if [ ! -f "$DATASET/drive.bag" ]; then
  case $DATASET in
    data/paper_2km|data/demo) tools/dataset.sh "${DATASET#data/}" "$DATASET" ;;
    *) echo "bench/mapping.sh: no $DATASET/drive.bag" >&2; exit 2 ;;
  esac
fi
run=$out/mapping_run${MAPPING_BLOCK:+_$MAPPING_BLOCK}
rm -rf "$run"
args=(--dataset "$DATASET" --trajectory "$TRAJECTORY" --out "$run" --labels)
[ -n "${MAPPING_MAX_FRAMES:-}" ] && args+=(--max-frames "$MAPPING_MAX_FRAMES")
[ -n "${MAPPING_STEREO_MODE:-}" ] && args+=(--stereo-mode "$MAPPING_STEREO_MODE")
nice -n 10 rosrun satloc build_map "${args[@]}"
score=(--dataset "$DATASET" --run "$run" --out "$out/mapping.json")
[ -n "${MAPPING_BLOCK:-}" ] && score+=(--block "$MAPPING_BLOCK")
/usr/bin/python3 bench/mapping_score.py "${score[@]}"
