#!/usr/bin/env bash
# make bench: runs each module's benchmark script bench/<name>.sh (DESIGN §9), which writes
# results/bench/<name>.json, then prints every JSON file. `tools/bench.sh stereo vo` runs
# only those. Generated datasets go to data/ (made once, reused), results to results/.
# QUICK=1 skips paper_2km in every benchmark that uses it (sim, stereo, vo, mapping, e2e);
# SATLOC_DATA=DIR makes the benchmarks that honour it (e2e) read their drives from DIR/<preset>.
# At the end, one table of every results/bench/*.json (tools/bench_table.py), with the bounds
# the issues set. Exits non-zero if a benchmark fails; the others still run.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo" || exit 1
set +u
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
export SATLOC_SHARED_DATA=${SATLOC_SHARED_DATA:-$(cd "$repo/.." && pwd)/shared/data}
mkdir -p results/bench data
if [ -n "${QUICK:-}" ]; then
  export QUICK=1 SIM_BENCH_QUICK=1
  echo "satloc bench: QUICK: paper_2km is skipped"
fi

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
echo "satloc bench: $(date -u +%Y-%m-%dT%H:%MZ) on $(nproc) cores, $(uname -n), load $(cut -d' ' -f1-3 /proc/loadavg)" \
  > results/bench/machine.txt
echo
/usr/bin/python3 tools/bench_table.py results/bench || failed+=("(table)")
[ ${#failed[@]} -eq 0 ] || { echo "satloc bench: FAILED: ${failed[*]}" >&2; exit 1; }
