#!/usr/bin/env bash
# Simulator benchmarks (DESIGN §9): results/bench/sim.json {"pairs_per_s_1024x768",
# "paper_2km_generate_s"} with the conditions of the run in results/bench/sim_detail.json,
# and the image-quality figures of issue 3 in results/bench/sim_quality.json.
# Run from the repository root with build/env.sh sourced:
#   bench/sim.sh            # 3 rendering runs, 1 paper_2km generation (about 5 min)
#   SIM_BENCH_GENERATE_RUNS=3 bench/sim.sh   # median of 3 generations
#   SIM_BENCH_QUICK=1 bench/sim.sh           # no paper_2km generation
# The last paper_2km dataset is left in data/paper_2km (git-ignored) unless
# SIM_BENCH_KEEP is set to another folder or to "" (delete it).
set -euo pipefail
[ -f build/env.sh ] || { echo "bench/sim.sh: run it from the repository root (no build/env.sh here)" >&2; exit 2; }
command -v rosrun >/dev/null || { echo "bench/sim.sh: source build/env.sh first" >&2; exit 2; }
mkdir -p results/bench
args=(--bench --out results/bench/sim.json --quiet
      --bench-runs "${SIM_BENCH_RUNS:-3}" --bench-generate-runs "${SIM_BENCH_GENERATE_RUNS:-1}")
[ -n "${SIM_BENCH_QUICK:-}" ] && args+=(--bench-quick)
keep=${SIM_BENCH_KEEP-data/paper_2km}
[ -n "$keep" ] && args+=(--bench-keep "$keep")
rosrun satloc simulate "${args[@]}"
python3 bench/sim_quality.py --out results/bench/sim_quality.json --frames "${SIM_QUALITY_FRAMES:-8}"
