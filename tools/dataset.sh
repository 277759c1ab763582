#!/usr/bin/env bash
# make dataset PRESET=name [OUT=folder] (DESIGN §8): simulate --preset name into data/<name>
# (or OUT), atomically: the drive is written into OUT.partial and renamed to OUT only when
# simulate has finished, so an interrupted run is never taken for a finished drive. A folder
# that already holds a drive is kept (remove it to make it again). Further arguments go to
# simulate (e.g. --max-frames 5 --quiet).
#   tools/dataset.sh PRESET [OUT] [simulate options...]
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
# the simulator's own list (satloc.sim.config.PRESETS), so that the two never disagree
presets=$(cd "$repo/src" && /usr/bin/python3 -c 'from satloc.sim.config import PRESETS; print(" ".join(PRESETS))')
preset=${1:-}
if [ -z "$preset" ]; then
  echo "make dataset: PRESET is required: make dataset PRESET=name (presets: $presets)" >&2
  exit 2
fi
if ! [[ " $presets " == *" $preset "* ]]; then
  echo "make dataset: unknown preset '$preset' (presets: $presets)" >&2
  exit 2
fi
out=${2:-$repo/data/$preset}
shift $(( $# < 2 ? $# : 2 ))
if [ -f "$out/drive.bag" ] && [ -f "$out/map/map.yaml" ]; then
  echo "make dataset: $out already holds a drive; remove it to make it again"
  exit 0
fi
if [ -e "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null)" ]; then
  echo "make dataset: $out exists but holds no complete drive (no drive.bag or map/map.yaml); remove it first" >&2
  exit 2
fi
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  set +u
  # shellcheck disable=SC1091
  [ -f "$repo/build/env.sh" ] && source "$repo/build/env.sh"
  set -u
fi
partial=$out.partial
rm -rf "$partial"
mkdir -p "$(dirname "$out")"
echo "make dataset: simulate --preset $preset into $out (via $partial)"
start=$(date +%s)
nice -n 10 "$repo/scripts/simulate" --preset "$preset" --out "$partial" "$@"
[ -f "$partial/drive.bag" ] || { echo "make dataset: simulate wrote no $partial/drive.bag" >&2; exit 1; }
rmdir "$out" 2>/dev/null || true
mv "$partial" "$out"
echo "make dataset: $out ($(du -sh "$out" | cut -f1), $(( $(date +%s) - start )) s)"
