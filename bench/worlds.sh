#!/usr/bin/env bash
# The world sweep (DESIGN §9 worlds.json, issue 12): draws WORLDS_COUNT worlds (default 16)
# from WORLDS_SEED (default 1) with `worlds draw`, simulates each into data/worlds/<seed>/<name>,
# localizes it with --init known --lockstep (and every third world with --init global too),
# and writes results/bench/worlds.json and results/bench/worlds.png (satloc.worlds.sweep).
#   WORLDS_WORKERS=K            K worker processes of a local Dask cluster (default 1)
#   WORLDS_SCHEDULER=tcp://H:P  a running Dask scheduler instead (its workers must see this
#                               repository, data/ and results/ at the same paths)
#   WORLDS_SMALL=1              the --small worlds (12-18 s drives, 320 px cameras): a check in minutes
#   WORLDS_CONFIG=FILE          localize --config FILE for every run (judging a change of defaults;
#                               the drives are shared with a plain sweep that kept its bags)
#   WORLDS_RESULTS=DIR          where worlds.json and worlds/ go (default results/bench)
#   WORLDS_KEEP_BAGS=1          keep each drive.bag (by default removed once its world is judged: a
#                               full-size drive is 4.7 MB a frame, a 5 km one at 20 Hz tens of GB)
# Each world is one task; its result is results/bench/worlds/<seed>/<name>.json, written when
# it is finished, so an interrupted sweep keeps its finished worlds and a re-run skips them
# (those made from the same world YAML by the same commit; after a commit they all run again).
# The runs and their logs are in results/bench/worlds/<seed>/runs/<name>/.
set -euo pipefail
if ! command -v rospack >/dev/null || ! rospack find satloc >/dev/null 2>&1; then
  echo "bench/worlds.sh: satloc is not on the ROS package path: run 'make build' and source build/env.sh" >&2
  exit 2
fi
[ -f package.xml ] && grep -q '<name>satloc</name>' package.xml || {
  echo "bench/worlds.sh: run it from the repository root" >&2
  exit 2
}
export SATLOC_SHARED_DATA=${SATLOC_SHARED_DATA:-$(cd .. && pwd)/shared/data}
args=(--seed "${WORLDS_SEED:-1}" --count "${WORLDS_COUNT:-16}" --workers "${WORLDS_WORKERS:-1}"
      --data data/worlds --results "${WORLDS_RESULTS:-results/bench}")
[ -n "${WORLDS_SCHEDULER:-}" ] && args+=(--scheduler "$WORLDS_SCHEDULER")
[ -n "${WORLDS_SMALL:-}" ] && args+=(--small)
[ -n "${WORLDS_KEEP_BAGS:-}" ] && args+=(--keep-bags)
[ -n "${WORLDS_CONFIG:-}" ] && args+=(--config "$WORLDS_CONFIG")
echo "bench/worlds.sh: satloc.worlds.sweep ${args[*]}"
PYTHONPATH=$PWD/src${PYTHONPATH:+:$PYTHONPATH} exec nice -n 10 /usr/bin/python3 -m satloc.worlds.sweep "${args[@]}"
