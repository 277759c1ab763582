#!/usr/bin/env bash
# make bench: runs each module's benchmark script bench/<name>.sh (DESIGN §9), which writes
# results/bench/<name>.json, then prints every JSON file. `tools/bench.sh stereo vo` runs
# only those. Generated datasets go to data/ (made once, reused), results to results/.
# Exits non-zero if a benchmark fails; the others still run.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo" || exit 1
set +u
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
export SATLOC_SHARED_DATA=${SATLOC_SHARED_DATA:-$(cd "$repo/.." && pwd)/shared/data}
mkdir -p results/bench data

names=("$@")
if [ ${#names[@]} -eq 0 ]; then
  for f in bench/*.sh; do names+=("$(basename "${f%.sh}")"); done
fi
failed=()
for name in "${names[@]}"; do
  script=bench/$name.sh
  if [ ! -x "$script" ]; then
    echo "satloc bench: no benchmark '$name' (known: $(cd bench && ls ./*.sh | sed 's|./||; s|.sh||' | tr '\n' ' '))" >&2
    failed+=("$name"); continue
  fi
  echo "satloc bench: $name (log: results/bench/$name.log)"
  start=$(date +%s)
  if "$script" >"results/bench/$name.log" 2>&1 && [ -s "results/bench/$name.json" ]; then
    echo "satloc bench: $name done in $(( $(date +%s) - start )) s"
  else
    echo "satloc bench: $name FAILED; the end of its log:" >&2
    tail -15 "results/bench/$name.log" >&2
    failed+=("$name")
  fi
done
echo "satloc bench: $(date -u +%Y-%m-%dT%H:%MZ) on $(nproc) cores, $(uname -n)" > results/bench/machine.txt
for name in "${names[@]}"; do
  [ -s "results/bench/$name.json" ] && { echo "== results/bench/$name.json"; cat "results/bench/$name.json"; echo; }
done
[ ${#failed[@]} -eq 0 ] || { echo "satloc bench: FAILED: ${failed[*]}" >&2; exit 1; }
