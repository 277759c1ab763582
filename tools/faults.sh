#!/usr/bin/env bash
# make faults (issue 11): the whole fault suite (src/satloc/faults/catalog.py) on data/ci_small
# (and data/demo for the cases that need a longer drive), each drive made first when absent.
# Results go to results/faults/ (faults.json, and one folder per case with its run's files
# and nodes.log). FAULTS="name ..." runs only those; QUICK=1 runs make test's subset.
# Exits non-zero when any case fails.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
set +u
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
data=${SATLOC_DATA:-$repo/data}
out=$repo/results/faults
cases=(${FAULTS:-})
args=()
[ -n "${QUICK:-}" ] && args+=(--quick)
[ ${#cases[@]} -gt 0 ] && args+=(--only "${cases[@]}")
datasets=$(cd "$repo/src" && /usr/bin/python3 -m satloc.faults.runner "${args[@]}" --datasets)
for preset in $datasets; do
  "$repo/tools/dataset.sh" "$preset" "$data/$preset" --quiet
done
rm -rf "$out"
cd "$repo"
exec /usr/bin/python3 -m satloc.faults.runner "${args[@]}" --data "$data" --out "$out"
