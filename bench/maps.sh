#!/usr/bin/env bash
# maps.json (DESIGN §9): stitch errors on patches cut from the real Vegas tile and on a
# simulated world's Static Maps patches, then the cached load of a 2 km x 2 km map.
set -euo pipefail
out=results/bench/maps.json
world=data/bench/maps_world
fixtures=${SATLOC_FIXTURES:-build/ws/build/satloc_fixtures}
rm -f "$out"
if [ ! -f "$world/satellite_patches/truth.yaml" ]; then
  mkdir -p data/bench
  cat > data/bench/maps_world.yaml <<'YAML'
# A village world whose satellite image is cut into overlapping 640x640 patches.
seed: 3
roads: {source: procedural, procedural: {style: village, extent_m: [1500, 1500]}}
route: {length_m: 1000}
satellite: {patches: true}
YAML
  rosrun satloc simulate --world data/bench/maps_world.yaml --out "$world" --max-frames 2 --quiet
fi
/usr/bin/python3 bench/maps_bench.py "$out" --runs 5 --sim-patches "$world/satellite_patches"
[ -f "$fixtures/vegas/map.yaml" ] || { echo "maps bench: no Vegas fixture in $fixtures (make test builds it)" >&2; exit 1; }
/usr/bin/python3 bench/maps_load.py "$out" --bundle "$fixtures/vegas" --side-m 2000 --runs 3 --work data/bench/maps_load
